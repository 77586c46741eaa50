# Replica room0 at 1200x680 with a mapping schedule light enough for real time on one GPU
# (issue 17's >= 5 fps: 8.4 fps on an H200, 11.3 with mapping.concurrent; BENCHMARKS.md,
# session 13):
# room0.yaml with fewer mapping iterations and render-loss tracking steps. room0.yaml stays
# the accuracy setting.
inherit_from: room0.yaml
tracking:
  refine_iterations: 10
mapping:
  iterations: 40
  first_iterations: 150
