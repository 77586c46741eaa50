# TUM RGB-D at real-time speed: fr1_desk.yaml with a light mapping schedule per keyframe
# (10 iterations instead of 100) and fewer new Gaussians per keyframe (5000 candidates instead
# of 20000: a quarter of the Gaussians, seeding 4x and mapping 2.4x cheaper per frame, PSNR at
# keyframes within 0.4 dB of the accuracy setting's), every submap refined over all its
# keyframes once at the end (System.finish(), timed apart from the on-line frames).
# fr1_desk.yaml stays the accuracy setting; bench/quality_speed.py measures the two side by
# side (BENCHMARKS.md, map quality).
inherit_from: fr1_desk.yaml
mapping:
  iterations: 10
  first_iterations: 40
  final_iterations: 200
seeding:
  first_points: 20000
  points_per_keyframe: 5000
