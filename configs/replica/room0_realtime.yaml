# Replica room0 at 1200x680 at real-time speed: room0.yaml with fewer mapping iterations per
# keyframe (20 instead of 100) run beside tracking (mapping.concurrent, applied two frames
# later), fewer render-loss tracking steps on every 2nd pixel, and every submap refined over
# all its keyframes at the end (System.finish(), timed apart from the on-line frames).
# room0.yaml stays the accuracy setting; bench/quality_speed.py measures the two side by side
# (BENCHMARKS.md, map quality).
inherit_from: room0.yaml
tracking:
  gauss_newton:
    refine_iterations: 10
    refine_scale: 2  # the refinement on every 2nd pixel: ATE, PSNR unchanged (BENCHMARKS.md)
mapping:
  iterations: 20
  first_iterations: 150
  final_iterations: 500
  concurrent: true
