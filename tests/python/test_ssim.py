"""glc_slam.ops.ssim against torchmetrics' SSIM (the definition it follows): value and gradient."""

import pytest
import torch
from torchmetrics.functional.image import structural_similarity_index_measure

from glc_slam.ops.ssim import ssim


def _pair(height, width, seed):
    gen = torch.Generator().manual_seed(seed)
    y = torch.rand(height, width, 3, generator=gen)
    x = (y + 0.2 * torch.randn(height, width, 3, generator=gen)).clamp(0, 1)
    return x.requires_grad_(), y


@pytest.mark.parametrize("shape", [(12, 12), (90, 120), (77, 53)])
@pytest.mark.parametrize("seed", range(2))
def test_ssim_matches_torchmetrics(shape, seed):
    x, y = _pair(*shape, seed)
    value = ssim(x, y)
    (grad,) = torch.autograd.grad(value, [x])
    reference = structural_similarity_index_measure(
        x.permute(2, 0, 1)[None], y.permute(2, 0, 1)[None], data_range=1.0
    )
    (reference_grad,) = torch.autograd.grad(reference, [x])
    assert 0.0 < value.item() < 1.0
    torch.testing.assert_close(value, reference, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(grad, reference_grad, rtol=1e-4, atol=1e-8)


def test_ssim_of_an_image_with_itself_is_one():
    x, _ = _pair(40, 50, 3)
    assert ssim(x, x.detach()).item() == pytest.approx(1.0, abs=1e-6)


def test_ssim_rejects_bad_shapes():
    with pytest.raises(ValueError, match="x and y"):
        ssim(torch.rand(10, 10, 3), torch.rand(10, 11, 3))
    with pytest.raises(ValueError, match="larger than 5"):
        ssim(torch.rand(4, 10, 3), torch.rand(4, 10, 3))
