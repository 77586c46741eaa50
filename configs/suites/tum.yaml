# TUM RGB-D, the paper's three sequences (the camera, fr1/fr2/fr3, follows the folder's name):
# glc-slam bench suites/tum.yaml --data-root DATA --out OUT
name: tum
download: the TUM RGB-D sequences (cvg.cit.tum.de, the .tgz files) unpacked to DATA/TUM_RGBD/rgbd_dataset_*
runs:
  - {scene: fr1_desk, setting: realtime, config: tum/realtime.yaml,
     data: TUM_RGBD/rgbd_dataset_freiburg1_desk}
  - {scene: fr1_desk, setting: accuracy, config: tum/fr1_desk.yaml,
     data: TUM_RGBD/rgbd_dataset_freiburg1_desk}
  - {scene: fr2_xyz, setting: realtime, config: tum/realtime.yaml,
     data: TUM_RGBD/rgbd_dataset_freiburg2_xyz}
  - {scene: fr2_xyz, setting: accuracy, config: tum/fr1_desk.yaml,
     data: TUM_RGBD/rgbd_dataset_freiburg2_xyz}
  - {scene: fr3_office, setting: realtime, config: tum/realtime.yaml,
     data: TUM_RGBD/rgbd_dataset_freiburg3_long_office_household}
  - {scene: fr3_office, setting: accuracy, config: tum/fr1_desk.yaml,
     data: TUM_RGBD/rgbd_dataset_freiburg3_long_office_household}
