# Replica room0 (NICE-SLAM layout, 1200x680). Gaussian-SLAM's Replica values (its 60 tracking
# iterations and pruning 0.1 are the defaults): colour weight 0.95, steps 2e-4 / 2e-3.
inherit_from: ../base.yaml
data:
  kind: replica
  path: data/Replica/room0
tracking:
  gauss_newton:
    # Replica's frames are rendered (exact depth, registered colour): 20 render-loss steps
    # after Gauss-Newton take the shared frames from 0.28 to 0.11 cm ATE (the render tracker
    # alone: 0.04 cm at 3x the time; BENCHMARKS.md, tracking).
    refine_iterations: 20
  render:  # the refinement's steps and weights
    color_weight: 0.95
    rotation_lr: 0.0002
    translation_lr: 0.002
mapping:
  iterations: 100
  first_iterations: 1000
