# TUM RGB-D fr1/desk. Gaussian-SLAM's TUM values: 200 tracking iterations, colour weight 0.6,
# steps 2e-3 / 1e-2, crop 50 px after undistortion, pruning 0.5.
inherit_from: ../base.yaml
data:
  kind: tum
  path: data/TUM_RGBD/rgbd_dataset_freiburg1_desk
  crop_edge: 50
tracking:
  iterations: 200
  color_weight: 0.6
  rotation_lr: 0.002
  translation_lr: 0.01
mapping:
  iterations: 100
  first_iterations: 100
  pruning_opacity: 0.5
