# 7-Scenes with the accuracy mapping schedule: 100 iterations per keyframe instead of
# redkitchen.yaml's 10, and none of its refinement of frozen submaps or at the end (the
# reference bench/quality_speed.py measures the real-time setting against).
inherit_from: redkitchen.yaml
mapping:
  iterations: 100
  freeze_iterations: 0
  final_iterations: 0
