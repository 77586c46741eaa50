"""Bad input is rejected before any kernel runs, with the argument named."""

import pytest
import torch

from glc_slam.ops.reference.renderer import render_reference
from glc_slam.ops.reference.scenes import random_scene
from glc_slam.ops.render import depth_uncertainty, gaussian_stats, rasterize


@pytest.fixture
def scene():
    return random_scene(10, 0, 32, 24)


@pytest.mark.parametrize(
    "name,value,error,match",
    [
        ("means", torch.zeros(10, 2), ValueError, r"means must have shape \(N, 3\)"),
        ("quats_wxyz", torch.zeros(9, 4), ValueError, r"quats_wxyz must have shape \(10, 4\)"),
        ("log_scales", torch.zeros(10, 3, dtype=torch.float64), TypeError, "log_scales is float64"),
        (
            "opacity_logits",
            torch.zeros(10),
            ValueError,
            r"opacity_logits must have shape \(10, 1\)",
        ),
        ("colors", torch.zeros(10, 3, dtype=torch.int32), TypeError, "colors must be float32"),
        ("colors", [[0.0] * 3] * 10, TypeError, "colors must be a torch.Tensor"),
        (
            "cam_from_world",
            torch.zeros(3, 4),
            ValueError,
            r"cam_from_world must have shape \(4, 4\)",
        ),
        ("background", torch.zeros(4), ValueError, r"background must have shape \(3\)"),
        ("K", torch.zeros(2, 3), ValueError, "K must be a 3x3"),
        ("width", 0, ValueError, "width must be a positive int"),
        ("height", 2.5, ValueError, "height must be a positive int"),
        ("backend", "metal", ValueError, "backend must be one of"),
    ],
)
def test_bad_argument_is_named(scene, name, value, error, match):
    with pytest.raises(error, match=match):
        rasterize(**{**scene, name: value})


def test_non_finite_values_are_named(scene):
    means = scene["means"].clone()
    means[3, 1] = float("nan")
    with pytest.raises(ValueError, match="means contains NaN"):
        rasterize(**{**scene, "means": means})
    pose = scene["cam_from_world"].clone()
    pose[0, 3] = float("inf")
    with pytest.raises(ValueError, match="cam_from_world contains NaN"):
        rasterize(**{**scene, "cam_from_world": pose})


def test_camera_problems_are_named(scene):
    K = scene["K"].clone()
    K[0, 0] = -5
    with pytest.raises(ValueError, match="focal lengths must be > 0"):
        rasterize(**{**scene, "K": K})
    K = scene["K"].clone()
    K[0, 1] = 0.5
    with pytest.raises(ValueError, match=r"K must be \[\[fx, 0, cx\]"):
        rasterize(**{**scene, "K": K})
    pose = scene["cam_from_world"].clone()
    pose[3, 0] = 1
    with pytest.raises(ValueError, match="last row must be 0 0 0 1"):
        rasterize(**{**scene, "cam_from_world": pose})


def test_a_pose_that_is_not_a_rigid_motion_is_refused(scene):
    """A scaled (similarity) or mirrored pose renders without complaint but wrongly; a pose
    composed in float32 over a run (tiny drift off orthonormal) still passes."""
    pose = scene["cam_from_world"].clone()
    scaled = pose.clone()
    scaled[:3, :3] *= 1.05
    with pytest.raises(ValueError, match="must be a rotation .orthonormal."):
        rasterize(**{**scene, "cam_from_world": scaled})
    mirrored = pose.clone()
    mirrored[:3, 0] *= -1
    with pytest.raises(ValueError, match="is a reflection"):
        rasterize(**{**scene, "cam_from_world": mirrored})
    drifted = pose.clone()
    drifted[:3, :3] *= 1 + 2e-5
    reference = rasterize(**scene)
    assert torch.allclose(
        rasterize(**{**scene, "cam_from_world": drifted}).alpha, reference.alpha, atol=1e-3
    )


def test_cuda_backend_needs_a_cuda_build_and_cuda_tensors(scene):
    import glc_slam

    if "cuda" in glc_slam.ops.render.available_backends():
        with pytest.raises(ValueError, match="backend='cuda' needs CUDA tensors"):
            rasterize(**scene, backend="cuda")
    else:
        with pytest.raises(RuntimeError, match="no CUDA rasterizer"):
            rasterize(**scene, backend="cuda")


def test_observed_depth_is_checked(scene):
    args = {
        k: scene[k]
        for k in (
            "means",
            "quats_wxyz",
            "log_scales",
            "opacity_logits",
            "cam_from_world",
            "K",
            "width",
            "height",
        )
    }
    with pytest.raises(ValueError, match=r"observed_depth must have shape \(24, 32\)"):
        gaussian_stats(**args, observed_depth=torch.zeros(32, 24))
    bad = torch.zeros(24, 32)
    bad[0, 0] = float("nan")
    with pytest.raises(ValueError, match="observed_depth contains NaN"):
        gaussian_stats(**args, observed_depth=bad)


def test_depth_uncertainty_is_eq4_over_the_reference_renderers_blend(scene):
    """Eq. 4, U = sum_i w_i (z_i - D)^2 over the Gaussians blended at a pixel, summed in float64
    from the reference renderer's own weights and depths: the one-pass form from the
    rasterizer's channels agrees."""
    out = rasterize(**scene)
    D = torch.rand(24, 32, generator=torch.Generator().manual_seed(0)) * 3
    U = depth_uncertainty(out, D)
    ref = render_reference(
        **{k: v.double() if isinstance(v, torch.Tensor) else v for k, v in scene.items()}
    )
    assert ref["alpha"].max() > 0.05, "the scene must cover part of the image"
    z = (scene["means"].double() @ scene["cam_from_world"][:3, :3].double().T)[:, 2]
    z = z + float(scene["cam_from_world"][2, 3])
    blended = ref["weights"] * (z[ref["order"]][:, None, None] - D.double()[None]) ** 2
    expected = blended.sum(0)
    assert (U.double() - expected).abs().max() <= 1e-4 * expected.abs().max().clamp_min(1.0)
    assert (U >= -1e-4).all()  # a sum of weighted squares, up to float rounding


def test_depth_uncertainty_names_a_depth_of_another_size(scene):
    out = rasterize(**scene)
    with pytest.raises(
        ValueError, match=r"observed_depth must have shape \(24, 32\), got \(23, 32\)"
    ):
        depth_uncertainty(out, torch.ones(23, 32))
    with pytest.raises(TypeError, match="observed_depth is float64"):
        depth_uncertainty(out, torch.ones(24, 32, dtype=torch.float64))


def test_the_core_bindings_check_their_tensors_themselves(scene):
    """Called directly (past the Python checks), every binding still refuses a wrong tensor
    with its name, through the one helper of csrc/bindings/tensor_arg.h, and nothing runs."""
    from glc_slam._ext import _core
    from glc_slam.ops._tensor_arg import tensor_arg as arg

    width, height = scene["width"], scene["height"]
    names = ("means", "quats_wxyz", "log_scales", "opacity_logits", "colors")
    gaussians = [scene[k].contiguous() for k in names]
    pose = scene["cam_from_world"].contiguous()
    K = scene["K"]
    intrinsics = (float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
    images = [torch.zeros(height, width, 3)] + [torch.zeros(height, width) for _ in range(3)]
    black = torch.zeros(3)

    def forward(gaussians=gaussians, pose=pose, background=black, images=images):
        return _core.raster_forward_cpu(
            [arg(t) for t in gaussians], arg(pose), intrinsics, width, height, arg(background),
            [arg(t) for t in images], 1,
        )  # fmt: skip

    assert forward().instances >= 0
    bad_scales = [*gaussians[:2], torch.zeros(len(gaussians[0]), 2), *gaussians[3:]]
    with pytest.raises(ValueError, match=r"log_scales must have shape \(10, 3\), got \(10, 2\)"):
        forward(gaussians=bad_scales)
    with pytest.raises(ValueError, match="cam_from_world must be float32, got float64"):
        forward(pose=pose.double())
    with pytest.raises(ValueError, match="colors is required"):
        forward(gaussians=[*gaussians[:4], None])
    with pytest.raises(ValueError, match=r"depth must have shape \(24, 32\), got \(32, 24\)"):
        forward(images=[images[0], torch.zeros(width, height), *images[2:]])
    with pytest.raises(ValueError, match="color must be contiguous"):
        forward(images=[torch.zeros(width, height, 3).transpose(0, 1), *images[1:]])
    with pytest.raises(ValueError, match="background must be float32, got int32"):
        forward(background=torch.zeros(3, dtype=torch.int32))
    # The CUDA binding's camera check now lives in the core: nothing to test here without a
    # device; the CPU one refuses a zero focal length the same way.
    with pytest.raises(ValueError, match="focal lengths"):
        _core.raster_forward_cpu(
            [arg(t) for t in gaussians], arg(pose), (0.0, 1.0, 1.0, 1.0), width, height,
            arg(torch.zeros(3)), [arg(t) for t in images], 1,
        )  # fmt: skip
    plane = torch.zeros(height, width)
    loss_inputs = [arg(images[0]), arg(plane), arg(plane), arg(images[0]), arg(plane[:, :-1])]
    with pytest.raises(ValueError, match=r"depth must have shape \(24, 32\), got \(24, 31\)"):
        _core.tracking_loss_cpu(
            loss_inputs, (0.5, 0.9, 20.0), arg(torch.zeros(())), arg(torch.zeros(())), 1
        )
