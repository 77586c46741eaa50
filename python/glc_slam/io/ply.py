"""3D Gaussians as the standard 3DGS PLY that common viewers open (binary little endian):
x y z nx ny nz f_dc_0..2 opacity scale_0..2 rot_0..3, all float32. Values are
pre-activation: opacity is a logit, scale_i a log-scale, rot a w-x-y-z quaternion, and colour
is stored as the SH degree-0 coefficient f_dc = (c - 0.5) / 0.28209479."""

from __future__ import annotations

from pathlib import Path

import numpy as np

SH_C0 = 0.28209479177387814
FIELDS = (
    "x",
    "y",
    "z",
    "nx",
    "ny",
    "nz",
    "f_dc_0",
    "f_dc_1",
    "f_dc_2",
    "opacity",
    "scale_0",
    "scale_1",
    "scale_2",
    "rot_0",
    "rot_1",
    "rot_2",
    "rot_3",
)


def write_gaussians_ply(path, means, quats_wxyz, log_scales, opacity_logits, colors) -> Path:
    """Arrays: means (N, 3), quats_wxyz (N, 4), log_scales (N, 3), opacity_logits (N, 1),
    colors (N, 3) RGB in [0, 1]; numpy or torch."""
    arrays = [
        np.asarray(_numpy(a), dtype=np.float32)
        for a in (means, quats_wxyz, log_scales, opacity_logits, colors)
    ]
    means, quats, scales, logits, colors = arrays
    n = len(means)
    for name, a, width in (
        ("means", means, 3),
        ("quats_wxyz", quats, 4),
        ("log_scales", scales, 3),
        ("opacity_logits", logits.reshape(n, -1) if n else logits.reshape(0, 1), 1),
        ("colors", colors, 3),
    ):
        if a.shape != (n, width):
            raise ValueError(f"{name} must be ({n}, {width}), got {a.shape}")
    data = np.concatenate(
        [
            means,
            np.zeros((n, 3), np.float32),
            (colors - 0.5) / SH_C0,
            logits.reshape(n, 1),
            scales,
            quats,
        ],
        axis=1,
    ).astype("<f4")
    header = (
        "\n".join(
            [
                "ply",
                "format binary_little_endian 1.0",
                f"element vertex {n}",
                *(f"property float {f}" for f in FIELDS),
                "end_header",
            ]
        )
        + "\n"
    )
    path = Path(path)
    with path.open("wb") as out:
        out.write(header.encode("ascii"))
        out.write(data.tobytes())
    return path


def read_gaussians_ply(path) -> dict:
    """Reads a 3DGS PLY (binary little endian, float properties; extra properties such as
    f_rest_* are ignored). Returns numpy arrays as write_gaussians_ply takes them."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"Gaussian PLY file not found: {path}")
    blob = path.read_bytes()
    end = blob.find(b"end_header\n")
    if not blob.startswith(b"ply\n") or end < 0:
        raise ValueError(f"{path}: not a PLY file")
    try:
        lines = blob[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise ValueError(f"{path}: the PLY header is not ASCII") from None
    if "format binary_little_endian 1.0" not in lines:
        raise ValueError(f"{path}: only binary little-endian 3DGS PLY files are supported")
    count, names = None, []
    for line in lines:
        parts = line.split()
        if parts[:1] == ["element"]:
            # A 3DGS file holds one element: another one's body would be read as Gaussians.
            if count is not None or len(parts) != 3 or parts[1] != "vertex":
                raise ValueError(f"{path}: only a single 'element vertex N' is supported")
            try:
                count = int(parts[2])
            except ValueError:
                raise ValueError(f"{path}: vertex count {parts[2]!r} is not a number") from None
            if count < 0:
                raise ValueError(f"{path}: vertex count {count} is negative")
        elif parts[:1] == ["property"]:
            if len(parts) != 3 or parts[1] != "float":
                raise ValueError(f"{path}: property {parts[-1]} is {parts[1]}, expected float")
            names.append(parts[2])
    if count is None:
        raise ValueError(f"{path}: no 'element vertex N' in the header")
    missing = [f for f in FIELDS if f not in names and f not in ("nx", "ny", "nz")]
    if missing:
        raise ValueError(f"{path}: missing property {missing[0]}")
    body = len(blob) - end - len(b"end_header\n")
    if body < count * len(names) * 4:
        raise ValueError(
            f"{path}: the header announces {count} Gaussians ({count * len(names) * 4} bytes) "
            f"but the file holds {body} bytes after it (truncated?)"
        )
    data = np.frombuffer(
        blob, dtype="<f4", offset=end + len(b"end_header\n"), count=count * len(names)
    )
    data = data.reshape(count, len(names))
    col = {name: data[:, i] for i, name in enumerate(names)}

    def stack(*keys):
        return np.stack([col[k] for k in keys], axis=1).astype(np.float32)

    return dict(
        means=stack("x", "y", "z"),
        quats_wxyz=stack("rot_0", "rot_1", "rot_2", "rot_3"),
        log_scales=stack("scale_0", "scale_1", "scale_2"),
        opacity_logits=stack("opacity"),
        colors=stack("f_dc_0", "f_dc_1", "f_dc_2") * SH_C0 + 0.5,
    )


def _numpy(a):
    return a.detach().cpu().numpy() if hasattr(a, "detach") else a
