# The built-in default (`glc-slam run` with no arguments): the synthetic loop scene at a
# resolution and budget that run on a 2-core CPU in a few minutes.
inherit_from: base.yaml
data:
  width: 120
  height: 90
tracking:
  render:  # with tracking.method: render (the default tracker is Gauss-Newton)
    iterations: 30
    translation_lr: 0.02
    rotation_lr: 0.005
keyframes:
  overlap_threshold: 0.7
  max_interval: 5
mapping:
  iterations: 8
  first_iterations: 30
seeding:
  first_points: 5000
  points_per_keyframe: 2000
  radius: 0.02
