"""Rendering metrics on (H, W, 3) images in [0, 1] and depth L1 on (H, W) maps. SSIM and
MS-SSIM come from torchmetrics; LPIPS needs backbone weights that cannot be downloaded here,
so it is reported as unavailable unless they are installed locally — never faked."""

from __future__ import annotations

import numpy as np
import torch


def _nchw(image) -> torch.Tensor:
    t = torch.as_tensor(np.asarray(image), dtype=torch.float32)
    if t.ndim != 3 or t.shape[-1] != 3:
        raise ValueError(f"images must be (H, W, 3), got {tuple(t.shape)}")
    return t.permute(2, 0, 1)[None]


def psnr(rendered, reference, mask=None) -> float:
    a, b = np.asarray(rendered, np.float64), np.asarray(reference, np.float64)
    if a.shape != b.shape:
        raise ValueError(f"shapes differ: {a.shape} vs {b.shape}")
    diff = (a - b) ** 2
    mse = diff[mask].mean() if mask is not None else diff.mean()
    return float("inf") if mse == 0 else float(10 * np.log10(1.0 / mse))


def ssim(rendered, reference) -> float:
    from torchmetrics.functional.image import structural_similarity_index_measure

    return float(
        structural_similarity_index_measure(_nchw(rendered), _nchw(reference), data_range=1.0)
    )


def ms_ssim(rendered, reference) -> float:
    """Needs images of at least ~160 px on the short side (five scales of an 11 px window)."""
    from torchmetrics.functional.image import multiscale_structural_similarity_index_measure

    return float(
        multiscale_structural_similarity_index_measure(
            _nchw(rendered), _nchw(reference), data_range=1.0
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
    return float(metric(_nchw(rendered), _nchw(reference)))


def depth_l1(rendered_depth, observed_depth) -> float:
    """Mean |rendered - observed| in metres over pixels with valid (> 0) observed depth."""
    r, o = np.asarray(rendered_depth, np.float64), np.asarray(observed_depth, np.float64)
    valid = o > 0
    if not valid.any():
        raise ValueError("observed depth has no valid pixel")
    return float(np.abs(r[valid] - o[valid]).mean())
