"""Triangle meshes as PLY (ASCII), for ground-truth and reconstructed meshes."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_mesh_ply(path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """vertices (V, 3) float, faces (F, 3) int."""
    path = Path(path)
    vertices, faces = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    header = [
        "ply",
        "format ascii 1.0",
        f"element vertex {len(vertices)}",
        "property float x",
        "property float y",
        "property float z",
        f"element face {len(faces)}",
        "property list uchar int vertex_indices",
        "end_header",
    ]
    lines = header + [f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"3 {a} {b} {c}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def read_mesh_ply(path) -> tuple[np.ndarray, np.ndarray]:
    """Reads what write_mesh_ply writes (ASCII, triangles)."""
    path = Path(path)
    lines = path.read_text().splitlines()
    if not lines or lines[0] != "ply" or "format ascii 1.0" not in lines[1]:
        raise ValueError(f"{path}: not an ASCII PLY file")
    counts, end = {}, lines.index("end_header")
    for line in lines[:end]:
        if line.startswith("element"):
            _, name, count = line.split()
            counts[name] = int(count)
    nv, nf = counts.get("vertex", 0), counts.get("face", 0)
    body = lines[end + 1 :]
    vertices = np.array([[float(v) for v in line.split()[:3]] for line in body[:nv]]).reshape(-1, 3)
    faces = np.array([[int(v) for v in line.split()[1:4]] for line in body[nv : nv + nf]]).reshape(
        -1, 3
    )
    return vertices, faces


def sample_surface(
    vertices: np.ndarray, faces: np.ndarray, count: int, seed: int = 0
) -> np.ndarray:
    """(count, 3) points uniformly distributed over the surface area."""
    vertices, faces = np.asarray(vertices, np.float64), np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(
            f"a mesh is vertices (V, 3) and triangles (F, 3), got {vertices.shape} and "
            f"{faces.shape}"
        )
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError(f"a triangle refers to a vertex outside 0..{len(vertices) - 1}")
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if not np.isfinite(area).all() or not area.sum() > 0:
        raise ValueError(
            f"the mesh has no surface to sample ({len(faces)} triangles, total area "
            f"{area.sum():.3g}, or vertices that are not finite)"
        )
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(faces), size=count, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random(count)), rng.random(count)
    a, b, c = tri[pick, 0], tri[pick, 1], tri[pick, 2]
    return (1 - r1)[:, None] * a + (r1 * (1 - r2))[:, None] * b + (r1 * r2)[:, None] * c
