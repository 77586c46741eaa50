"""Operators: the rasterizer, losses, SSIM, the dense aligner, SE(3), the pose graph.
Thin wrappers of glc_slam._core with plain arguments; they import nothing above them."""
