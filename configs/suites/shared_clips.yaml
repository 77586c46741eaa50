# The shared real clips (../shared/data beside the checkout), every shipped setting: what
# bench/quality_speed.py measures, as a suite (glc-slam bench suites/shared_clips.yaml
# --data-root ../shared/data --out OUT). GPU settings; on a CPU these take hours.
name: shared_clips
download: the clips ship with the project's shared data (../shared/data/README.md)
warmup: 20  # frames of a throwaway run first: fps without the start-up
overrides: [outputs.mesh_voxel_size=0, outputs.renders=0]
runs:
  - {scene: tum_teddy_189, setting: realtime, config: tum/realtime.yaml,
     data: tum_fr3_teddy_0-199/rgbd_dataset_freiburg3_teddy}
  - {scene: tum_teddy_189, setting: accuracy, config: tum/fr1_desk.yaml,
     data: tum_fr3_teddy_0-199/rgbd_dataset_freiburg3_teddy}
  - {scene: 7scenes_redkitchen_50, setting: realtime, config: sevenscenes/redkitchen.yaml,
     data: 7scenes_redkitchen_150-199, overrides: [data.width=640, data.height=480]}
  - {scene: 7scenes_redkitchen_50, setting: accuracy,
     config: sevenscenes/redkitchen_accuracy.yaml, data: 7scenes_redkitchen_150-199,
     overrides: [data.width=640, data.height=480]}
  - {scene: replica_room0_20, setting: realtime, config: replica/room0_realtime.yaml,
     data: replica_room0_first20}
  - {scene: replica_room0_20, setting: accuracy, config: replica/room0.yaml,
     data: replica_room0_first20}
