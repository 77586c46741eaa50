# 7-Scenes (Kinect v1, 640x480, depth in mm). The shared clip is frames 150-199 of
# redkitchen seq-01; pass --data to point at a sequence folder.
inherit_from: ../base.yaml
data:
  kind: 7scenes
  path: ../shared/data/7scenes_redkitchen_150-199
  width: 160
  height: 120
tracking:
  gauss_newton:
    # Colour and depth come from two unregistered cameras: a lower photometric weight than
    # the default 0.3 (per-frame translation error 0.29 -> 0.24 cm median at 640x480, ATE
    # 1.17 cm both; BENCHMARKS.md, tracking).
    photometric_weight: 0.1
  render:  # with tracking.method: render
    rotation_lr: 0.003
mapping:
  # A light schedule per keyframe for real time, each submap refined over all its keyframes
  # when it is frozen and at the end (System.finish()): at 640x480 on the shared clip as
  # good a map at keyframes as redkitchen_accuracy.yaml's 100 iterations per keyframe
  # (BENCHMARKS.md, map quality).
  iterations: 10
  first_iterations: 40
  freeze_iterations: 50
  final_iterations: 300
seeding:
  first_points: 8000
  points_per_keyframe: 3000
  radius: 0.02
