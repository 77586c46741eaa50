"""Plots and the Markdown report of a run folder (see glc_slam.app.run_folder for the layout)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from glc_slam.app import run_folder as rf


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_error(path, errors: np.ndarray, keyframe_positions=()) -> Path:
    """Translation error (metres) of every frame, keyframes marked."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(errors * 100, "r-", lw=1, label="translation error")
    keyframe_positions = [i for i in keyframe_positions if i < len(errors)]
    if keyframe_positions:
        ax.plot(keyframe_positions, errors[keyframe_positions] * 100, "k.", ms=4, label="keyframes")
    ax.set_xlabel("frame")
    ax.set_ylabel("error [cm]")
    ax.set_title(f"ATE over time (RMSE {np.sqrt(np.mean(errors**2)) * 100:.2f} cm)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_timing(path, rows: list[dict]) -> Path:
    """Per-frame seconds of each stage, stacked."""
    plt = _pyplot()
    order = ("tracking", "keyframe_check", "seeding", "mapping", "loop_closure")
    present = {k for row in rows for k in row} - {"frame", "keyframe", "submap", "total"}
    stages = [k for k in order if k in present] + sorted(present - set(order))
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(8, 3.5))
    bottom = np.zeros(len(rows))
    for stage in stages:
        values = np.array([row.get(stage, 0.0) for row in rows]) * 1000
        if values.any():
            ax.bar(x, values, bottom=bottom, width=1.0, label=stage)
            bottom += values
    ax.set_xlabel("frame")
    ax.set_ylabel("ms")
    ax.set_title("time per frame by stage")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _fmt(value) -> str:
    if value is None or (isinstance(value, float) and value != value):  # None or NaN: no value
        return ""
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


HEADLINE = [
    ("frames", "frames"),
    ("ATE RMSE (aligned) [cm]", "ate_rmse_m", 100),
    ("ATE RMSE (unaligned) [cm]", "ate_rmse_unaligned_m", 100),
    ("PSNR at keyframes [dB]", "psnr_db"),
    ("SSIM at keyframes", "ssim"),
    ("depth L1 at keyframes [cm]", "depth_l1_m", 100),
    ("depth L1 at keyframes, covered pixels [cm]", "depth_l1_covered_m", 100),
    ("depth coverage at keyframes", "depth_coverage"),
    ("held-out frames", "heldout_frames"),
    ("PSNR at held-out frames [dB]", "heldout_psnr_db"),
    ("SSIM at held-out frames", "heldout_ssim"),
    ("depth L1 at held-out frames [cm]", "heldout_depth_l1_m", 100),
    ("depth L1 at held-out frames, covered pixels [cm]", "heldout_depth_l1_covered_m", 100),
    ("depth coverage at held-out frames", "heldout_depth_coverage"),
    ("mesh F1", "mesh_f1"),
    ("mesh accuracy [cm]", "mesh_accuracy", 100),
    ("mesh completion [cm]", "mesh_completion", 100),
    ("mesh depth L1 [cm]", "mesh_depth_l1_m", 100),
    ("frames per second (on-line)", "fps"),
    ("final refinement [s]", "refinement_s"),
    ("frames per second with the final refinement", "fps_with_refinement"),
    ("keyframes", "keyframes"),
    ("submaps", "submaps"),
    ("Gaussians", "gaussians"),
    ("peak GPU memory [MiB]", "peak_gpu_memory_mib"),
    ("peak host memory [MiB]", "peak_host_memory_mib"),
    ("device", "device"),
]


def _loop_table(loops: list) -> list[str]:
    """The loop candidates, one row each (none: no table)."""
    lines = []
    if loops:
        lines += [
            "",
            "| loop query frame | match frame | kind | rank | similarity | inliers | overlap "
            "| registration | edge against (keyframe inlier ratio) | accepted "
            "| correction cm / deg | edge chi2 | reason |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for lp in loops:
            edge = lp.get("edge_measured", "")
            if _fmt(lp.get("keyframe_inlier_ratio")):
                edge += f" ({_fmt(lp.get('keyframe_inlier_ratio'))})"
            correction = (
                f"{_fmt(lp.get('correction_cm'))} / {_fmt(lp.get('correction_deg'))}"
                if _fmt(lp.get("correction_cm"))
                else ""
            )
            lines.append(
                f"| {lp.get('query_frame')} | {lp.get('match_frame')} | {lp.get('kind', '')} | "
                f"{lp.get('rank', 1)} | {_fmt(lp.get('similarity'))} | {lp.get('inliers', '')} | "
                f"{_fmt(lp.get('overlap'))} | {lp.get('registration', '')} | "
                f"{edge} | {lp.get('accepted')} | {correction} | "
                f"{_fmt(lp.get('edge_chi2'))} | "
                f"{lp.get('reason', '')} |"
            )
    return lines


def write_report(run_dir, metrics: dict) -> Path:
    """report.md: the headline metrics, per-stage timings, loops, plots and renders."""
    run_dir = Path(run_dir)
    lines = [f"# glc_slam run: {metrics.get('sequence', run_dir.name)}", ""]
    lines += ["| metric | value |", "|---|---|"]
    for label, key, *scale in HEADLINE:
        value = metrics.get(key)
        if value is None:
            continue
        if scale and isinstance(value, (int, float)):
            value = value * scale[0]
        lines.append(f"| {label} | {_fmt(value)} |")
    stages = metrics.get("seconds_per_frame", {})
    if stages:
        lines += ["", "| stage | ms per frame |", "|---|---|"]
        lines += [f"| {k} | {v * 1000:.1f} |" for k, v in stages.items()]
    lines += _loop_table(metrics.get("loops", []))
    skipped = metrics.get("skipped_frames", [])
    if skipped:
        lines += ["", "Skipped frames:", ""]
        lines += [f"- frame {s['frame']}: {s['reason']}" for s in skipped]
    lines += [""]
    for name in ("trajectory.png", "error.png", "timing.png"):
        if (run_dir / rf.PLOTS / name).is_file():
            lines.append(f"![{name}]({rf.PLOTS}/{name})")
    renders = (
        sorted((run_dir / rf.RENDERS).glob("*.png")) if (run_dir / rf.RENDERS).is_dir() else []
    )
    if renders:
        lines += ["", "Keyframes (input | render; input depth | rendered depth):", ""]
        lines += [f"![{p.stem}]({rf.RENDERS}/{p.name})" for p in renders]
    path = run_dir / rf.REPORT
    path.write_text("\n".join(lines) + "\n")
    return path
