# TUM RGB-D at real-time speed: fr1_desk.yaml with a light mapping schedule per keyframe
# (10 iterations instead of 100), each submap refined over all its keyframes when it is
# frozen and once more at the end (System.finish(), timed apart from the on-line frames).
# fr1_desk.yaml stays the accuracy setting; bench/quality_speed.py measures the two.
inherit_from: fr1_desk.yaml
mapping:
  iterations: 10
  first_iterations: 40
  freeze_iterations: 50
  final_iterations: 200
