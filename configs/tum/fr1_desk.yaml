# TUM RGB-D fr1/desk. Gaussian-SLAM's TUM values (colour weight 0.6 and steps 2e-3 / 1e-2 are
# the defaults): 200 tracking iterations, crop 50 px after undistortion, pruning 0.5.
inherit_from: ../base.yaml
data:
  kind: tum
  path: data/TUM_RGBD/rgbd_dataset_freiburg1_desk
  crop_edge: 50
tracking:
  render:  # with tracking.method: render
    iterations: 200
mapping:
  iterations: 100
  pruning_opacity: 0.5
  # A depth L1 over every pixel beside Eq. 10's 1/U-weighted one: on the teddy clip's first 40
  # frames (160x120, configs/tum/realtime.yaml) depth L1 at keyframes 20.1 -> 2.8 cm, PSNR
  # 30.9 -> 30.4 dB, ATE 0.40 -> 0.33 cm (BENCHMARKS.md, map quality).
  depth_l1_weight: 1.0
