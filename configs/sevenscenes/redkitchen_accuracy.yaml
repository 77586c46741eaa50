# 7-Scenes with the accuracy mapping schedule: 100 iterations per keyframe instead of
# redkitchen.yaml's 10 (the reference bench/quality_speed.py measures the real-time setting
# against).
inherit_from: redkitchen.yaml
mapping:
  iterations: 100
