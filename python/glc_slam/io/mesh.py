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


_PLY_SIZES = {
    **dict.fromkeys(("char", "uchar", "int8", "uint8"), 1),
    **dict.fromkeys(("short", "ushort", "int16", "uint16"), 2),
    **dict.fromkeys(("int", "uint", "float", "int32", "uint32", "float32"), 4),
    **dict.fromkeys(("double", "float64"), 8),
}
MAX_PLY_HEADER = 1 << 16  # bytes; real headers are a few hundred


def check_ply_header(path) -> None:
    """A ValueError naming the file when it is not a PLY, or when its header promises more
    elements than the file can hold: every element needs at least its scalar properties'
    bytes (binary) or 2 bytes a value (ASCII: a digit and a separator), a list property at
    least its count. Checked before anything is allocated (a 180-byte file claiming 6e8 faces
    took minutes and gigabytes before "early end-of-file")."""
    path = Path(path)
    with open(path, "rb") as f:
        head = f.read(MAX_PLY_HEADER)
    if not head.startswith(b"ply"):
        raise ValueError(f"{path}: not a readable PLY mesh (it does not start with 'ply')")
    end = head.find(b"end_header")
    if end < 0:
        raise ValueError(
            f"{path}: not a readable PLY mesh (no end_header in its first {MAX_PLY_HEADER} bytes)"
        )
    ascii_format, needed, element = False, end, None
    counts: list[list] = []  # [element, count, minimal bytes of one]
    for line in head[:end].decode("ascii", errors="replace").splitlines():
        words = line.split()
        if not words:
            continue
        if words[0] == "format" and len(words) > 1:
            ascii_format = words[1] == "ascii"
        elif words[0] == "element" and len(words) == 3:
            try:
                count = int(words[2])
            except ValueError:
                raise ValueError(f"{path}: element {words[1]} has count {words[2]!r}") from None
            if count < 0:
                raise ValueError(f"{path}: element {words[1]} has a negative count {count}")
            element = [words[1], count, 0]
            counts.append(element)
        elif words[0] == "property" and element is not None and len(words) >= 3:
            kind = words[2] if words[1] == "list" else words[1]
            element[2] += 2 if ascii_format else _PLY_SIZES.get(kind, 1)
    needed += sum(count * each for _, count, each in counts)
    size = path.stat().st_size
    if needed > size:
        promised = ", ".join(f"{count} {name}" for name, count, _ in counts)
        raise ValueError(
            f"{path}: its header promises {promised}, at least {needed} bytes, but the file "
            f"has {size}: truncated or damaged"
        )


def read_mesh_ply(path) -> tuple[np.ndarray, np.ndarray]:
    """Any PLY mesh, ASCII or binary (what write_mesh_ply writes; Replica's and ScanNet's
    ground-truth meshes), read with plyfile -> vertices (V, 3) float64, triangles (F, 3)
    int64; polygons of more corners are split into triangle fans. Errors name the file."""
    from plyfile import PlyData, PlyParseError

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    check_ply_header(path)
    # Triangles as fixed-length lists are memory-mapped in one read; plyfile checks every
    # length and refuses otherwise, and polygons are then read one by one.
    triangles = {"face": {"vertex_indices": 3, "vertex_index": 3}}
    try:
        try:
            ply = PlyData.read(str(path), known_list_len=triangles)
        except PlyParseError:
            ply = PlyData.read(str(path))
    except (PlyParseError, ValueError, OSError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: not a readable PLY mesh ({error})") from None
    names = [element.name for element in ply.elements]
    if "vertex" not in names or "face" not in names:
        raise ValueError(f"{path}: a mesh needs 'vertex' and 'face' elements, has {names}")
    vertex = ply["vertex"].data
    if not all(axis in vertex.dtype.names for axis in "xyz"):
        raise ValueError(f"{path}: the vertices have no x, y, z")
    vertices = np.stack([vertex[axis] for axis in "xyz"], axis=1).astype(np.float64)
    face = ply["face"]
    indices = next(
        (p.name for p in face.properties if p.name in ("vertex_indices", "vertex_index")), None
    )
    if indices is None:
        raise ValueError(f"{path}: the faces have no vertex_indices list")
    lists = face.data[indices]
    faces = lists.astype(np.int64) if lists.dtype != object else _triangle_fans(path, lists)
    faces = faces.reshape(-1, 3)
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError(f"{path}: a face refers to a vertex outside 0..{len(vertices) - 1}")
    if not np.isfinite(vertices).all():
        raise ValueError(f"{path}: vertices that are not finite")
    return vertices, faces


def _triangle_fans(path, polygons) -> np.ndarray:  # (P,) arrays of corner indices -> (F, 3)
    triangles = []
    for corners in polygons:
        if len(corners) < 3:
            raise ValueError(f"{path}: a face with {len(corners)} corners")
        corners = np.asarray(corners, dtype=np.int64)
        fan = np.stack([np.full(len(corners) - 2, corners[0]), corners[1:-1], corners[2:]], axis=1)
        triangles.append(fan)
    return np.concatenate(triangles) if triangles else np.zeros((0, 3), np.int64)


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
