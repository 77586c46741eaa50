# ScanNet, the paper's six scenes (intrinsics from each scene's intrinsic/ folder).
name: scannet
download: ScanNet (scan-net.org, by request) exported with its SensReader to DATA/scannet/scans/<scene>/ (color/, depth/, pose/, intrinsic/)
runs:
  - {scene: scene0000, setting: realtime, config: scannet/realtime.yaml,
     data: scannet/scans/scene0000_00}
  - {scene: scene0000, setting: accuracy, config: scannet/scene0000.yaml,
     data: scannet/scans/scene0000_00}
  - {scene: scene0059, setting: realtime, config: scannet/realtime.yaml,
     data: scannet/scans/scene0059_00}
  - {scene: scene0059, setting: accuracy, config: scannet/scene0000.yaml,
     data: scannet/scans/scene0059_00}
  - {scene: scene0106, setting: realtime, config: scannet/realtime.yaml,
     data: scannet/scans/scene0106_00}
  - {scene: scene0106, setting: accuracy, config: scannet/scene0000.yaml,
     data: scannet/scans/scene0106_00}
  - {scene: scene0169, setting: realtime, config: scannet/realtime.yaml,
     data: scannet/scans/scene0169_00}
  - {scene: scene0169, setting: accuracy, config: scannet/scene0000.yaml,
     data: scannet/scans/scene0169_00}
  - {scene: scene0181, setting: realtime, config: scannet/realtime.yaml,
     data: scannet/scans/scene0181_00}
  - {scene: scene0181, setting: accuracy, config: scannet/scene0000.yaml,
     data: scannet/scans/scene0181_00}
  - {scene: scene0207, setting: realtime, config: scannet/realtime.yaml,
     data: scannet/scans/scene0207_00}
  - {scene: scene0207, setting: accuracy, config: scannet/scene0000.yaml,
     data: scannet/scans/scene0207_00}
