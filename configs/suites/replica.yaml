# Replica, the 8 scenes of NICE-SLAM's copy at 1200x680 (the paper's Table I and II):
# glc-slam bench suites/replica.yaml --data-root DATA --out OUT. All share room0's camera.
name: replica
download: NICE-SLAM's Replica (its scripts/download_replica.sh), unpacked to DATA/Replica/<scene>/results/ with DATA/Replica/cam_params.json
runs:
  - {scene: room0, setting: realtime, config: replica/room0_realtime.yaml, data: Replica/room0}
  - {scene: room0, setting: accuracy, config: replica/room0.yaml, data: Replica/room0}
  - {scene: room1, setting: realtime, config: replica/room0_realtime.yaml, data: Replica/room1}
  - {scene: room1, setting: accuracy, config: replica/room0.yaml, data: Replica/room1}
  - {scene: room2, setting: realtime, config: replica/room0_realtime.yaml, data: Replica/room2}
  - {scene: room2, setting: accuracy, config: replica/room0.yaml, data: Replica/room2}
  - {scene: office0, setting: realtime, config: replica/room0_realtime.yaml, data: Replica/office0}
  - {scene: office0, setting: accuracy, config: replica/room0.yaml, data: Replica/office0}
  - {scene: office1, setting: realtime, config: replica/room0_realtime.yaml, data: Replica/office1}
  - {scene: office1, setting: accuracy, config: replica/room0.yaml, data: Replica/office1}
  - {scene: office2, setting: realtime, config: replica/room0_realtime.yaml, data: Replica/office2}
  - {scene: office2, setting: accuracy, config: replica/room0.yaml, data: Replica/office2}
  - {scene: office3, setting: realtime, config: replica/room0_realtime.yaml, data: Replica/office3}
  - {scene: office3, setting: accuracy, config: replica/room0.yaml, data: Replica/office3}
  - {scene: office4, setting: realtime, config: replica/room0_realtime.yaml, data: Replica/office4}
  - {scene: office4, setting: accuracy, config: replica/room0.yaml, data: Replica/office4}
