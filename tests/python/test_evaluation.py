"""Evaluation against evo on cases with a known answer, metrics, and the file formats."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from glc_slam.evaluation import (
    ate_rmse,
    depth_l1,
    lpips,
    mesh_metrics,
    ms_ssim,
    plot_trajectory,
    psnr,
    ssim,
    tsdf_mesh,
    tsdf_volume,
)
from glc_slam.io.ply import FIELDS, read_gaussians_ply, write_gaussians_ply
from glc_slam.io.tum import read_tum, write_tum
from glc_slam.ops.se3 import rigid_from_quat_xyzw


def _trajectory(n=60, seed=0):
    rng = np.random.default_rng(seed)
    poses = []
    for k in range(n):
        q = np.array([0.1 * np.sin(k / 7), 0.2 * np.cos(k / 9), 0.05 * k / n, 1.0])
        poses.append(
            rigid_from_quat_xyzw(
                q / np.linalg.norm(q), [np.cos(k / 10), 0.1 * k / n, np.sin(k / 10)]
            )
        )
    return np.stack(poses), rng


def test_ate_known_answers():
    gt, rng = _trajectory()
    offset = rigid_from_quat_xyzw([0.2, -0.1, 0.3, 0.9], [1.0, -2.0, 0.5])
    moved = offset @ gt
    assert ate_rmse(moved, gt, align=True) < 1e-9  # a rigid transform is aligned away
    shifted = gt.copy()
    shifted[:, :3, 3] += [0.03, 0.0, 0.04]
    assert ate_rmse(shifted, gt, align=False) == pytest.approx(0.05, abs=1e-12)
    noisy = gt.copy()
    noisy[:, :3, 3] += rng.normal(0, 0.01, size=(len(gt), 3))
    assert 0.012 < ate_rmse(noisy, gt) < 0.02  # ~sqrt(3) * 1 cm, a little less after alignment


def test_a_degenerate_alignment_says_why_and_what_works():
    """Positions on one line (a dolly shot) or static leave the alignment a free rotation:
    evo's GeometryException said only "Degenerate covariance rank"."""
    line = np.tile(np.eye(4), (10, 1, 1))
    line[:, 0, 3] = np.linspace(0.0, 0.9, 10)
    shifted = line.copy()
    shifted[:, 1, 3] += 0.02
    with pytest.raises(ValueError, match="degenerate .* on one line.*align=False"):
        ate_rmse(shifted, line)
    assert ate_rmse(shifted, line, align=False) == pytest.approx(0.02, abs=1e-12)


def test_ate_equals_evo_ape_command(tmp_path):
    evo_ape = shutil.which("evo_ape") or str(Path(sys.executable).parent / "evo_ape")
    if not Path(evo_ape).exists():
        pytest.skip("evo_ape (installed with evo) not found")
    gt, rng = _trajectory(80, 1)
    est = rigid_from_quat_xyzw([0, 0, 0.1, 1], [0.5, 0, 0]) @ gt
    est[:, :3, 3] += rng.normal(0, 0.02, size=(80, 3))
    stamps = np.arange(80, dtype=float)
    write_tum(tmp_path / "gt.txt", stamps, gt)
    write_tum(tmp_path / "est.txt", stamps, est)
    out = subprocess.run(
        [evo_ape, "tum", str(tmp_path / "gt.txt"), str(tmp_path / "est.txt"), "-a"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    rmse = float(
        next(line.split()[1] for line in out.splitlines() if line.strip().startswith("rmse"))
    )
    assert ate_rmse(est, gt) == pytest.approx(rmse, rel=1e-5)


def test_tum_files_as_evo_expects(tmp_path):
    gt, _ = _trajectory(5)
    write_tum(tmp_path / "t.txt", np.arange(5) * 0.1, gt)
    lines = (tmp_path / "t.txt").read_text().splitlines()
    assert all(len(line.split(" ")) == 8 and not line.endswith(" ") for line in lines)
    stamps, poses = read_tum(tmp_path / "t.txt")
    assert np.allclose(poses, gt, atol=1e-8) and np.allclose(stamps, np.arange(5) * 0.1)
    from evo.tools import file_interface

    traj = file_interface.read_tum_trajectory_file(str(tmp_path / "t.txt"))
    assert np.allclose(np.stack(traj.poses_se3), gt, atol=1e-8)


def test_trajectory_plot(tmp_path):
    gt, rng = _trajectory()
    est = gt.copy()
    est[:, :3, 3] += rng.normal(0, 0.02, size=(len(gt), 3))
    path = plot_trajectory(tmp_path / "traj.png", est, gt, loops=[(0, 50)])
    assert path.stat().st_size > 10_000


def test_rendering_metrics():
    rng = np.random.default_rng(0)
    image = rng.random((180, 200, 3)).astype(np.float32)
    assert psnr(np.clip(image + 0.1, 0, 2), image) == pytest.approx(20.0)
    assert ssim(image, image) == pytest.approx(1.0, abs=1e-6)
    mild = ssim(np.clip(image + rng.normal(0, 0.05, image.shape), 0, 1), image)
    strong = ssim(np.clip(image + rng.normal(0, 0.3, image.shape), 0, 1), image)
    assert 1.0 > mild > strong
    assert ms_ssim(image, image) == pytest.approx(1.0, abs=1e-5)
    value = lpips(image, image)
    assert value is None or value < 1e-3  # unavailable without local weights, never invented
    depth = np.full((10, 10), 2.0)
    observed = depth.copy()
    observed[0] = 0  # invalid pixels do not count
    assert depth_l1(depth + 0.05, observed) == pytest.approx(0.05)


def test_rendering_metrics_name_what_does_not_fit_instead_of_nan():
    image = np.full((12, 16, 3), 0.5)
    mask = np.zeros((12, 16), dtype=bool)
    mask[0, 0] = True
    assert psnr(image + 0.1, image, mask) == pytest.approx(20.0)
    with pytest.raises(ValueError, match="mask selects no pixel"):
        psnr(image + 0.1, image, np.zeros((12, 16), dtype=bool))  # was NaN and a RuntimeWarning
    with pytest.raises(ValueError, match=r"mask is \(12, 15\)"):
        psnr(image, image, np.ones((12, 15), dtype=bool))
    for metric in (psnr, ssim, ms_ssim):
        with pytest.raises(ValueError, match=r"rendered is \(12, 16, 3\) but reference is"):
            metric(image, image[:6])
    with pytest.raises(ValueError, match="rendered_depth is .* but observed_depth is"):
        depth_l1(np.ones((12, 16)), np.ones((6, 16)))


def test_binary_ply_meshes_as_replica_and_scannet_ship_them_are_read(tmp_path):
    """Binary little-endian, vertices with normals and colours, triangles (memory-mapped) or
    polygons (split into fans); ASCII as write_mesh_ply writes it."""
    from plyfile import PlyData, PlyElement

    from glc_slam.io.mesh import read_mesh_ply, write_mesh_ply

    rng = np.random.default_rng(0)
    xyz = rng.normal(size=(5, 3))
    vertex = np.zeros(5, dtype=[(n, "f4") for n in ("x", "y", "z", "nx", "ny", "nz")]
                      + [(n, "u1") for n in ("red", "green", "blue")])  # fmt: skip
    for axis, column in zip("xyz", xyz.T, strict=True):
        vertex[axis] = column
    triangles = np.zeros(2, dtype=[("vertex_indices", "i4", (3,))])
    triangles["vertex_indices"] = [[0, 1, 2], [2, 3, 4]]
    path = tmp_path / "room0_mesh.ply"
    PlyData([PlyElement.describe(vertex, "vertex"), PlyElement.describe(triangles, "face")]).write(
        str(path)
    )
    vertices, faces = read_mesh_ply(path)
    assert np.allclose(vertices, xyz.astype(np.float32)) and faces.tolist() == [
        [0, 1, 2],
        [2, 3, 4],
    ]
    polygons = np.empty(2, dtype=[("vertex_indices", object)])
    polygons["vertex_indices"] = [np.array([0, 1, 2, 3], "i4"), np.array([1, 2, 4], "i4")]
    PlyData([PlyElement.describe(vertex, "vertex"), PlyElement.describe(polygons, "face")]).write(
        str(path)
    )
    assert read_mesh_ply(path)[1].tolist() == [[0, 1, 2], [0, 2, 3], [1, 2, 4]]
    ascii_path = write_mesh_ply(tmp_path / "ascii.ply", xyz, [[0, 1, 2]])
    assert read_mesh_ply(ascii_path)[1].tolist() == [[0, 1, 2]]
    (tmp_path / "broken.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 9")
    with pytest.raises(ValueError, match="broken.ply: not a readable PLY mesh"):
        read_mesh_ply(tmp_path / "broken.ply")
    with pytest.raises(FileNotFoundError, match="missing.ply"):
        read_mesh_ply(tmp_path / "missing.ply")


def test_mesh_metrics_refuse_an_empty_or_flat_mesh_naming_it():
    from glc_slam.datasets.synthetic import _Scene

    vertices, faces = _Scene(0).mesh()
    with pytest.raises(ValueError, match="reconstructed mesh: the mesh has no surface"):
        mesh_metrics(vertices, faces[:0], vertices, faces, samples=100)
    flat = np.zeros((3, 3))  # one triangle of zero area
    with pytest.raises(ValueError, match="ground-truth mesh: the mesh has no surface"):
        mesh_metrics(vertices, faces, flat, [[0, 1, 2]], samples=100)
    with pytest.raises(ValueError, match="refers to a vertex outside"):
        mesh_metrics(vertices, faces + len(vertices), vertices, faces, samples=100)


def test_mesh_metrics_on_known_offsets():
    from glc_slam.datasets.synthetic import _Scene

    vertices, faces = _Scene(0).mesh()
    same = mesh_metrics(vertices, faces, vertices, faces, threshold=0.05, samples=100_000)
    assert same["f1"] > 0.95 and same["accuracy"] < 0.02
    moved = mesh_metrics(
        vertices + [0.1, 0, 0], faces, vertices, faces, threshold=0.01, samples=50_000
    )
    assert moved["f1"] < 0.3 and moved["accuracy"] > 0.02


def test_tsdf_mesh_of_the_synthetic_room_matches_its_ground_truth():
    from glc_slam import datasets

    seq = datasets.Synthetic(seed=0, width=160, height=120, num_frames=40)
    frames = [seq[i] for i in range(0, 40, 2)]
    vertices, faces = tsdf_mesh(frames, [f.world_from_cam for f in frames], voxel_size=0.02)
    gt_vertices, gt_faces = seq.mesh()
    # The frames see about a third of the room, so completion/recall are low by design; score
    # accuracy (reconstruction -> truth) and precision. Measured: 2.1 cm and 0.82 at 3 cm
    # (2 cm voxels, 160x120 depth, residual errors at object silhouettes).
    metrics = mesh_metrics(vertices, faces, gt_vertices, gt_faces, threshold=0.03, samples=100_000)
    assert metrics["accuracy"] < 0.03
    assert metrics["precision"] > 0.75
    with pytest.raises(ValueError, match="one pose per frame"):
        tsdf_mesh(frames, [])


def test_tsdf_fusion_names_a_bad_argument_instead_of_numpy_errors():
    import dataclasses

    from glc_slam import datasets

    sequence = datasets.Synthetic(width=32, height=24, num_frames=100, max_frames=2)
    frames, poses = list(sequence), sequence.ground_truth()
    for options, fault in (
        (dict(voxel_size=0), "voxel_size must be a positive number of metres, got 0"),
        (dict(voxel_size=float("nan")), "voxel_size must be a positive"),
        (dict(truncation=-1), "truncation must be a positive"),
    ):
        with pytest.raises(ValueError, match=fault):  # was "negative dimensions are not allowed"
            tsdf_mesh(frames, poses, **options)
    with pytest.raises(ValueError, match=r"world_from_cams must be \(N, 4, 4\) and finite"):
        tsdf_mesh(frames, poses * np.nan)
    empty = [dataclasses.replace(f, depth=np.zeros_like(f.depth)) for f in frames]
    with pytest.raises(ValueError, match="no frame has valid depth"):
        tsdf_mesh(empty, poses)


def test_tsdf_volume_equals_the_full_grid_fusion(monkeypatch):
    """The fusion visits only the sub-grid each frame can update (glc_slam.evaluation.mesh
    ._integrate); the plain fusion over every voxel (evaluation/tsdf_reference.py) must give
    the same volume: a bounding box cut too tight would leave voxels at their initial value."""
    from glc_slam import datasets
    from glc_slam.evaluation.tsdf_reference import reference_tsdf

    seq = datasets.Synthetic(seed=0, width=80, height=60, num_frames=40)
    frames = [seq[i] for i in range(0, 40, 5)]
    poses = [f.world_from_cam for f in frames]
    tsdf, weight, lo = tsdf_volume(frames, poses, voxel_size=0.04)
    ref_tsdf, ref_weight = reference_tsdf(frames, poses, 0.04, lo, tsdf.shape)
    observed = ref_weight > 0
    assert observed.mean() > 0.05  # the frames see a good part of the grid
    # The centres are transformed in another order (float32 rounding): a voxel whose
    # projection falls on a pixel boundary may pick the neighbouring pixel.
    differ = (weight != ref_weight) | (np.abs(tsdf - ref_tsdf) > 1e-4)
    assert differ.sum() <= 1e-3 * observed.sum()
    assert (weight > 0).sum() == pytest.approx(observed.sum(), rel=1e-3)
    # Fused in slabs of a few thousand voxels (as a large grid is) the volume is the same.
    import glc_slam.evaluation.mesh as mesh_module

    monkeypatch.setattr(mesh_module, "_SLAB_VOXELS", 5000)
    slab_tsdf, slab_weight, _ = tsdf_volume(frames, poses, voxel_size=0.04)
    assert np.array_equal(slab_weight, weight) and np.array_equal(slab_tsdf, tsdf)


def test_gaussian_ply_round_trip_and_header(tmp_path):
    rng = np.random.default_rng(0)
    n = 50
    arrays = dict(
        means=rng.normal(size=(n, 3)),
        quats_wxyz=rng.normal(size=(n, 4)),
        log_scales=rng.normal(size=(n, 3)),
        opacity_logits=rng.normal(size=(n, 1)),
        colors=rng.random((n, 3)),
    )
    path = write_gaussians_ply(tmp_path / "g.ply", **arrays)
    header = path.read_bytes().split(b"end_header\n")[0].decode().splitlines()
    assert header[:3] == ["ply", "format binary_little_endian 1.0", f"element vertex {n}"]
    assert [line.split()[-1] for line in header[3:]] == list(FIELDS)
    back = read_gaussians_ply(path)
    for key, value in arrays.items():
        assert np.allclose(back[key], value, atol=1e-6), key


def test_a_damaged_gaussian_ply_is_refused_naming_the_file_and_the_fault(tmp_path):
    n = 4
    path = write_gaussians_ply(
        tmp_path / "g.ply",
        means=np.zeros((n, 3)),
        quats_wxyz=np.tile([1.0, 0, 0, 0], (n, 1)),
        log_scales=np.zeros((n, 3)),
        opacity_logits=np.zeros((n, 1)),
        colors=np.zeros((n, 3)),
    )
    blob = path.read_bytes()
    header, body = blob.split(b"end_header\n")
    truncated = tmp_path / "truncated.ply"
    truncated.write_bytes(header + b"end_header\n" + body[:-4])
    with pytest.raises(ValueError, match=r"truncated.ply: the header announces 4 Gaussians"):
        read_gaussians_ply(truncated)
    for name, replacement, fault in (
        ("count", b"element vertex x4", "vertex count 'x4' is not a number"),
        ("negative", b"element vertex -4", "vertex count -4 is negative"),
        ("faces", b"element vertex 4\nelement face 0", "only a single 'element vertex N'"),
    ):
        bad = tmp_path / f"{name}.ply"
        bad.write_bytes(blob.replace(b"element vertex 4", replacement, 1))
        with pytest.raises(ValueError, match=rf"{name}.ply: {fault}"):
            read_gaussians_ply(bad)
    with pytest.raises(FileNotFoundError, match="missing.ply"):
        read_gaussians_ply(tmp_path / "missing.ply")


def test_a_mesh_header_promising_more_than_the_file_holds_is_refused_at_once(tmp_path):
    import time

    from glc_slam.io.mesh import read_mesh_ply

    liar = tmp_path / "liar.ply"
    liar.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement face 600000000\nproperty list uchar int vertex_indices\n"
        "end_header\n0 0 0\n1 0 0\n0 1 0\n0 1 2\n"
    )
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"liar.ply: its header promises .*600000000 face"):
        read_mesh_ply(liar)
    assert time.perf_counter() - start < 2  # was 150 s and 4.8 GB before "early end-of-file"
    not_ply = tmp_path / "mesh.obj"
    not_ply.write_text("v 0 0 0\n")
    with pytest.raises(ValueError, match="mesh.obj: not a readable PLY mesh .it does not start"):
        read_mesh_ply(not_ply)
