"""Rendering metrics on (H, W, 3) images in [0, 1] and depth L1 on (H, W) maps. SSIM and
MS-SSIM come from torchmetrics; LPIPS needs backbone weights that cannot be downloaded here,
so it is reported as unavailable unless they are installed locally — never faked."""

from __future__ import annotations

import numpy as np
import torch


def _pair(rendered, reference, names=("rendered", "reference")) -> tuple[np.ndarray, np.ndarray]:
    """Both as float64 arrays of one shape, or a ValueError naming the two shapes."""
    a, b = np.asarray(rendered, np.float64), np.asarray(reference, np.float64)
    if a.shape != b.shape:
        raise ValueError(f"{names[0]} is {a.shape} but {names[1]} is {b.shape}: shapes differ")
    return a, b


def _nchw_pair(rendered, reference) -> tuple[torch.Tensor, torch.Tensor]:  # (1, 3, H, W) each
    a, b = _pair(rendered, reference)
    if a.ndim != 3 or a.shape[-1] != 3:
        raise ValueError(f"images must be (H, W, 3), got {a.shape}")
    return tuple(torch.from_numpy(t).float().permute(2, 0, 1)[None] for t in (a, b))


def psnr(rendered, reference, mask=None) -> float:
    """mask (H, W) bool: the pixels compared (all when None)."""
    a, b = _pair(rendered, reference)
    diff = (a - b) ** 2
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != a.shape[: mask.ndim] or mask.ndim < 2:
            raise ValueError(f"mask is {mask.shape} but the images are {a.shape}")
        if not mask.any():
            raise ValueError("mask selects no pixel: PSNR of nothing is undefined")
        diff = diff[mask]
    mse = diff.mean()
    return float("inf") if mse == 0 else float(10 * np.log10(1.0 / mse))


def ssim(rendered, reference) -> float:
    from torchmetrics.functional.image import structural_similarity_index_measure

    return float(
        structural_similarity_index_measure(*_nchw_pair(rendered, reference), data_range=1.0)
    )


def ms_ssim(rendered, reference) -> float:
    """Needs images of at least ~160 px on the short side (five scales of an 11 px window)."""
    from torchmetrics.functional.image import multiscale_structural_similarity_index_measure

    return float(
        multiscale_structural_similarity_index_measure(
            *_nchw_pair(rendered, reference), data_range=1.0
        )
    )


def lpips(rendered, reference) -> float | None:
    """LPIPS (AlexNet) when torchmetrics finds its weights locally; None (unavailable)
    otherwise — they cannot be downloaded on these machines."""
    try:
        from torchmetrics.image.lpip import LearnedPerceptualImagePatchSimilarity

        metric = LearnedPerceptualImagePatchSimilarity(net_type="alex", normalize=True)
    except Exception:  # noqa: BLE001 - missing package or weights: report unavailable
        return None
    return float(metric(*_nchw_pair(rendered, reference)))


def depth_l1(rendered_depth, observed_depth) -> float:
    """Mean |rendered - observed| in metres over pixels with valid (> 0) observed depth. A
    pixel the map does not cover (rendered depth 0) counts with its whole observed depth, as
    in the peers' evaluation: depth_errors() separates the two."""
    return depth_errors(rendered_depth, observed_depth)["l1"]


def depth_errors(rendered_depth, observed_depth) -> dict:
    """The depth L1 split by coverage, over pixels with valid (> 0) observed depth; rendered
    depth 0 means the map does not cover the pixel (run_folder.render_view: alpha < 0.5).
    -> {"l1": mean |rendered - observed| over all of them (uncovered ones count as their
    observed depth), "l1_covered": the same over the covered ones only (None when none is),
    "coverage": share of them covered}."""
    r, o = _pair(rendered_depth, observed_depth, ("rendered_depth", "observed_depth"))
    valid = o > 0
    if not valid.any():
        raise ValueError("observed depth has no valid pixel")
    error = np.abs(r[valid] - o[valid])
    covered = r[valid] > 0
    return {
        "l1": float(error.mean()),
        "l1_covered": float(error[covered].mean()) if covered.any() else None,
        "coverage": float(covered.mean()),
    }
