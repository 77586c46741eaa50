# Defaults for every dataset: the GLC-SLAM paper's values where it gives them (k = 5
# keyframes per mapping iteration, lambda = 0.2 in the colour loss, alpha_thre 0.6), and
# Gaussian-SLAM's otherwise (submap thresholds 0.5 m / 50 deg, tracking weights, learning
# rates). Radii and thresholds are in metres and degrees, never squared.
device: auto
seed: 0
output: out
tracking:
  # Gauss-Newton RGB-D alignment to the rendered map (DESIGN.md section 11); the photometric
  # weight 0.3 measured best of 0.1 / 0.3 / 1 / 3 on the 7-Scenes clip and the synthetic loop
  # (BENCHMARKS.md). `method: render` is the paper's tracker (the keys below `iterations`).
  method: gauss_newton
  align_levels: 3
  align_iterations: 10
  photometric_weight: 0.3
  rerender: true
  converged_step: 0.00001  # metres / radians
  use_previous_frame: true
  iterations: 60
  rotation_lr: 0.002
  translation_lr: 0.01
  color_weight: 0.6
  alpha_threshold: 0.95
  inlier_factor: 20.0
  failure_ratio: 5.0
  failure_extra_iterations: 2.0
keyframes:
  overlap_threshold: 0.8
  max_interval: 10
  observed_weight: 1.0
submaps:
  translation_threshold: 0.5
  rotation_threshold: 50.0
mapping:
  iterations: 30
  first_iterations: 100
  keyframes_per_iteration: 5
  selection: uncertainty
  include_current: true
  color_weight: 1.0
  depth_weight: 1.0
  reg_weight: 10.0
  ssim_weight: 0.2
  uncertainty_floor: 0.0001
  pruning_opacity: 0.1
seeding:
  alpha_threshold: 0.6
  depth_error_factor: 20.0
  points_per_keyframe: 20000
  first_points: 40000
  radius: 0.01
  neighbours: 8
  initial_opacity: 0.5
  # Depth cameras see the far background too (TUM teddy: 6-9 m behind the bear); left
  # unseeded, it renders black and kept keyframe PSNR at 16 dB (25 dB seeded, BENCHMARKS.md,
  # map quality). 15 m: beyond what indoor sensors measure.
  max_depth: 15.0
loop:
  enabled: true
  s_local: 0.8
  exclude_recent_submaps: 1
  temporal_gap: 5
  min_overlap: 0.2
  min_inliers: 15
  fit_keyframes: 5
  clusters: 16
  refine_iterations: 10
