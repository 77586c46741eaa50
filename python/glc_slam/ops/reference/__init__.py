"""Plain-torch (and NumPy) forms of what the core computes: the renderer, the tracking and
mapping losses, the aligner's pyramid, SE(3) and the pose optimiser's step. Slow and written
for reading; the tests compare the core's CPU and CUDA backends with them, and the benches
time the core against them. Nothing in the pipeline calls them."""
