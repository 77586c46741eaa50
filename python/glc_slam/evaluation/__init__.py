"""Evaluation: trajectory error (evo), rendering metrics, mesh reconstruction metrics, plots."""

from glc_slam.evaluation.heldout import heldout_frames
from glc_slam.evaluation.mesh import mesh_metrics, tsdf_mesh, tsdf_volume
from glc_slam.evaluation.mesh_depth import mesh_depth_l1
from glc_slam.evaluation.rendering import depth_errors, depth_l1, lpips, ms_ssim, psnr, ssim
from glc_slam.evaluation.trajectory import ate_rmse, ate_statistics, plot_trajectory

__all__ = [
    "ate_rmse",
    "ate_statistics",
    "depth_errors",
    "depth_l1",
    "heldout_frames",
    "lpips",
    "mesh_depth_l1",
    "mesh_metrics",
    "ms_ssim",
    "plot_trajectory",
    "psnr",
    "ssim",
    "tsdf_mesh",
    "tsdf_volume",
]
