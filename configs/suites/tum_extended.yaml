# TUM RGB-D, the extended set (fr1/desk2, fr1/room, fr2/desk) the peers also report.
name: tum_extended
download: the TUM RGB-D sequences (cvg.cit.tum.de, the .tgz files) unpacked to DATA/TUM_RGBD/rgbd_dataset_*
runs:
  - {scene: fr1_desk2, setting: realtime, config: tum/realtime.yaml,
     data: TUM_RGBD/rgbd_dataset_freiburg1_desk2}
  - {scene: fr1_desk2, setting: accuracy, config: tum/fr1_desk.yaml,
     data: TUM_RGBD/rgbd_dataset_freiburg1_desk2}
  - {scene: fr1_room, setting: realtime, config: tum/realtime.yaml,
     data: TUM_RGBD/rgbd_dataset_freiburg1_room}
  - {scene: fr1_room, setting: accuracy, config: tum/fr1_desk.yaml,
     data: TUM_RGBD/rgbd_dataset_freiburg1_room}
  - {scene: fr2_desk, setting: realtime, config: tum/realtime.yaml,
     data: TUM_RGBD/rgbd_dataset_freiburg2_desk}
  - {scene: fr2_desk, setting: accuracy, config: tum/fr1_desk.yaml,
     data: TUM_RGBD/rgbd_dataset_freiburg2_desk}
