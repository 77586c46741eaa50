# Replica room0 at 1200x680 with a mapping schedule light enough for real time on one GPU
# (issue 17's >= 5 fps; BENCHMARKS.md, session 9; its GPU speed is not measured yet):
# room0.yaml with fewer mapping iterations and render-loss tracking steps. room0.yaml stays
# the accuracy setting.
inherit_from: room0.yaml
tracking:
  refine_iterations: 10
mapping:
  iterations: 40
  first_iterations: 150
