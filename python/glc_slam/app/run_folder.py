"""The run folder: what `glc-slam run` writes and `glc-slam eval` / `glc-slam export` read.

config.yaml        the resolved configuration
traj_est.txt       estimated trajectory, TUM (timestamp tx ty tz qx qy qz qw, world_from_cam)
traj_gt.txt        ground truth on the same timestamps, TUM (when the dataset has it)
keyframes.txt      keyframe poses, TUM; keyframes.json: their frame indices and submaps
timings.csv        one row per frame: index, keyframe, submap, seconds per stage
metrics.json       ATE, rendering and mesh metrics, fps, per-stage timings, memory, loops
point_cloud.ply    every submap merged, standard 3DGS PLY
submaps/           submap_NNN.ply (3DGS PLY) + submap_NNN.json (its keyframes)
mesh.ply           TSDF fusion of the map's rendered depth at the keyframe poses
renders/           keyframe_NNNNN.png: input | rendered colour | input depth | rendered depth
plots/             trajectory.png, error.png, timing.png
report.md          the metrics table and the plots
checkpoint.pt      the System state after the last checkpointed frame (`--resume`)
glc_slam_run.json  the manifest: what makes a folder a run folder (format, version, the files
                   the run wrote); `--overwrite` removes those and nothing else
run.lock           held (fcntl.flock) by the run writing the folder; a second run is refused
"""

from __future__ import annotations

import csv
import fcntl
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from glc_slam.io.ply import read_gaussians_ply, write_gaussians_ply
from glc_slam.io.tum import read_tum, write_tum

log = logging.getLogger(__name__)

CONFIG = "config.yaml"
TRAJ_EST = "traj_est.txt"
TRAJ_GT = "traj_gt.txt"
KEYFRAMES = "keyframes.txt"
KEYFRAMES_META = "keyframes.json"
TIMINGS = "timings.csv"
METRICS = "metrics.json"
POINT_CLOUD = "point_cloud.ply"
SUBMAPS = "submaps"
MESH = "mesh.ply"
RENDERS = "renders"
PLOTS = "plots"
REPORT = "report.md"
CHECKPOINT = "checkpoint.pt"
SPILL = "frozen_submaps"  # frozen submaps while the run goes on (resume needs them)
VIEWER_LOG = "run.rrd"
MANIFEST = "glc_slam_run.json"
LOCK = "run.lock"
MANIFEST_FORMAT, MANIFEST_VERSION = "glc_slam run folder", 1
# Everything a run writes, by name: the files at the top and, in the folders it makes, the
# names it gives its files. --overwrite removes what matches (and nothing else: a file of the
# user's in plots/ stays), then the folders left empty.
RUN_FILES = (
    CONFIG, TRAJ_EST, TRAJ_GT, KEYFRAMES, KEYFRAMES_META, TIMINGS, METRICS, POINT_CLOUD,
    MESH, REPORT, CHECKPOINT, "checkpoint.partial", VIEWER_LOG,
)  # fmt: skip
RUN_FOLDERS = {
    SUBMAPS: ("submap_*.ply", "submap_*.json"),
    RENDERS: ("keyframe_*.png",),
    PLOTS: ("trajectory.png", "error.png", "timing.png"),
    SPILL: ("submap_*.pt", "submap_*.partial"),
}


def run_files(run_dir) -> list[str]:
    """The files of RUN_FILES / RUN_FOLDERS present in run_dir, relative, sorted (links
    included as the names they are, never followed)."""
    run_dir = Path(run_dir)
    found = [n for n in RUN_FILES if (run_dir / n).is_file() or (run_dir / n).is_symlink()]
    for folder, patterns in RUN_FOLDERS.items():
        path = run_dir / folder
        if path.is_dir() and not path.is_symlink():
            names = {f.name for pattern in patterns for f in path.glob(pattern)}
            found += [f"{folder}/{name}" for name in names]
    return sorted(found)


def refuse_links(run_dir) -> None:
    """A ValueError naming the first of the run's files or folders (RUN_FILES, RUN_FOLDERS, the
    manifest) that is a symbolic link: a run folder received from someone else must not make
    eval, export or a resumed run write to a file elsewhere."""
    run_dir = Path(run_dir)
    names = [*RUN_FILES, MANIFEST, *RUN_FOLDERS]
    for folder, patterns in RUN_FOLDERS.items():
        if (run_dir / folder).is_dir():
            names += [
                f"{folder}/{f.name}"
                for pattern in patterns
                for f in (run_dir / folder).glob(pattern)
            ]
    for name in names:
        if (run_dir / name).is_symlink():
            raise ValueError(
                f"{run_dir / name} is a symbolic link: glc_slam never writes through a link in a "
                "run folder; replace it with the file or folder itself, or remove it"
            )


def write_manifest(run_dir) -> Path:
    """The run's manifest with the run files present now (atomically: a kill leaves the old
    one or the new one)."""
    run_dir = Path(run_dir)
    path = run_dir / MANIFEST
    partial = path.with_suffix(".partial")
    manifest = {
        "format": MANIFEST_FORMAT,
        "version": MANIFEST_VERSION,
        "files": run_files(run_dir),
    }
    partial.write_text(json.dumps(manifest, indent=1))
    os.replace(partial, path)
    return path


def is_run_folder(path) -> bool:
    """A folder with a glc_slam manifest (of any version)."""
    manifest = Path(path) / MANIFEST
    if not manifest.is_file():
        return False
    try:
        content = json.loads(manifest.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(content, dict) and content.get("format") == MANIFEST_FORMAT


class RunFolderLock:
    """An exclusive lock on a run folder for one run's life: fcntl.flock on run.lock (released
    by the system when the process ends, however it ends), the holder's pid in the file."""

    def __init__(self, run_dir):
        self.path = Path(run_dir) / LOCK
        self._file = None

    def acquire(self) -> RunFolderLock:
        handle = open(self.path, "a+")  # noqa: SIM115 - held until release()
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            holder = handle.read().strip() or "unknown"
            handle.close()
            raise FileExistsError(
                f"{self.path.parent} is being written by another glc_slam run (pid {holder}, "
                f"lock {self.path}): wait for it, or choose another --out"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        self._file = handle
        return self

    def release(self) -> None:
        if self._file is None:
            return
        self.path.unlink(missing_ok=True)  # still holding it: no other run has it meanwhile
        self._file.close()
        self._file = None


def prepare_run_folder(
    out_dir, data_path: str, resume: bool, overwrite: bool
) -> tuple[Path, RunFolderLock]:
    """Checks where a run may write (FileExistsError / ValueError naming the folder) and locks
    it (RunFolderLock; the caller releases it): never into the dataset (its mesh.ply, its
    files) or a folder holding other things; an existing run folder (one with a manifest)
    only to resume it, or with overwrite, which first removes that run's files (run_files;
    nothing else in the folder is touched), so that no stale submap or render mixes into
    the new run. The old run's files are only moved aside (stage_run_files) until the new
    run has processed its first frame."""
    out_dir = Path(out_dir)
    if data_path:
        data = Path(data_path).resolve()
        target = out_dir.resolve()
        if target == data or data in target.parents:
            raise ValueError(f"--out {out_dir} is inside the dataset folder {data_path}")
    staged = out_dir / STAGED
    if staged.exists() or staged.is_symlink():
        raise FileExistsError(
            f"{staged} holds the run an interrupted --overwrite was replacing: move its files "
            "back into the folder (or delete it), then run again"
        )
    if resume:
        if not (out_dir / CHECKPOINT).is_file():
            raise FileNotFoundError(
                f"{out_dir / CHECKPOINT}: no checkpoint to resume from (run with "
                "--checkpoint-every)"
            )
        refuse_links(out_dir)
        return out_dir, RunFolderLock(out_dir).acquire()
    if out_dir.is_symlink() and not out_dir.exists():
        raise FileExistsError(
            f"--out {out_dir} is a symbolic link to {os.readlink(out_dir)}, which does not "
            "exist: create that folder, or choose another --out"
        )
    if out_dir.exists() and not out_dir.is_dir():
        raise FileExistsError(f"--out {out_dir} is a file, not a folder")
    occupied = out_dir.is_dir() and any(p.name != LOCK for p in out_dir.iterdir())
    if occupied and not is_run_folder(out_dir):
        raise FileExistsError(
            f"--out {out_dir} is not empty and not a glc_slam run folder (no {MANIFEST}); "
            "choose another"
        )
    if occupied and not overwrite:
        raise FileExistsError(
            f"--out {out_dir} holds a run already: --overwrite replaces it, --resume continues it"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    lock = RunFolderLock(out_dir).acquire()  # before anything of the old run is moved
    if occupied:
        try:
            stage_run_files(out_dir)
        except BaseException:
            lock.release()
            raise
    return out_dir, lock


# Where --overwrite puts the old run's files until the new run has processed its first frame:
# a new run that fails to start gives the old one back (restore_staged), one that started
# deletes it (drop_staged).
STAGED = ".replaced_run"


def stage_run_files(run_dir) -> Path:
    """Moves the run's files (run_files and the manifest) into run_dir/STAGED, keeping their
    relative paths (renames within the folder: no copy, nothing lost if a kill comes)."""
    run_dir = Path(run_dir)
    staged = run_dir / STAGED
    for name in [*run_files(run_dir), MANIFEST]:
        if not ((run_dir / name).is_file() or (run_dir / name).is_symlink()):
            continue
        target = staged / name
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(run_dir / name, target)
    for folder in RUN_FOLDERS:
        path = run_dir / folder
        if path.is_dir() and not path.is_symlink() and not any(path.iterdir()):
            path.rmdir()
    return staged


def restore_staged(run_dir) -> None:
    """The new run failed before its first frame: its files go, the staged old run's come
    back where they were."""
    run_dir = Path(run_dir)
    staged = run_dir / STAGED
    if not staged.is_dir():
        return
    remove_run_files(run_dir)
    for path in sorted(staged.rglob("*")):
        if path.is_file() or path.is_symlink():
            target = run_dir / path.relative_to(staged)
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(path, target)
    drop_staged(run_dir)


def drop_staged(run_dir) -> None:
    """The new run has started: the old run it replaces is deleted."""
    import shutil

    staged = Path(run_dir) / STAGED
    if staged.is_dir() and not staged.is_symlink():
        shutil.rmtree(staged)


def remove_run_files(run_dir) -> None:
    """The run's files (run_files), the folders they leave empty and the manifest; nothing
    else of the folder."""
    run_dir = Path(run_dir)
    for name in run_files(run_dir):
        (run_dir / name).unlink()
    for folder in RUN_FOLDERS:
        path = run_dir / folder
        if path.is_dir() and not path.is_symlink() and not any(path.iterdir()):
            path.rmdir()
    (run_dir / MANIFEST).unlink(missing_ok=True)


def next_free_folder(path) -> Path:
    """path itself when free (missing or empty), else path-2, path-3, ... (the default output
    of `glc-slam run` never replaces an earlier run)."""
    path = Path(path)
    if not path.resolve().name:  # "/" (or a path that resolves to it) has no name to number
        raise ValueError(f"output={path}: the filesystem root cannot be a run folder; name one")
    candidate, number = path, 1
    while candidate.exists() and (not candidate.is_dir() or any(candidate.iterdir())):
        number += 1
        candidate = path.with_name(f"{path.name}-{number}")
    return candidate


@dataclass
class KeyframeView:
    """One keyframe as the outputs need it: its input and where the map was rendered."""

    frame_index: int
    submap_id: int
    world_from_cam: np.ndarray  # (4, 4)
    rgb: np.ndarray  # (H, W, 3) float32 [0, 1]
    depth: np.ndarray  # (H, W) metres, 0 = invalid
    K: np.ndarray  # (3, 3)


def require_run_folder(run_dir) -> Path:
    """A folder to read a run from (eval, export, resume): one with the config.yaml every run
    writes first (runs from before manifests included)."""
    run_dir = Path(run_dir)
    if not (run_dir / CONFIG).is_file():
        raise FileNotFoundError(f"{run_dir} is not a glc_slam run folder (no {CONFIG})")
    refuse_links(run_dir)
    return run_dir


# --- trajectories and timings ----------------------------------------------------------------
def write_trajectories(run_dir: Path, timestamps, trajectory, gt, keyframe_frames) -> None:
    write_tum(run_dir / TRAJ_EST, timestamps, trajectory)
    if gt is not None:  # frames without a valid ground-truth pose have no line (evo pairs by time)
        valid = np.isfinite(np.asarray(gt)).all(axis=(1, 2))
        if valid.any():
            write_tum(run_dir / TRAJ_GT, np.asarray(timestamps)[valid], np.asarray(gt)[valid])
    frames = np.asarray(keyframe_frames, dtype=np.int64)
    write_tum(run_dir / KEYFRAMES, np.asarray(timestamps)[frames], np.asarray(trajectory)[frames])


def read_trajectories(run_dir) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """-> timestamps (N,), estimate (N, 4, 4), ground truth (N, 4, 4) or None."""
    run_dir = Path(run_dir)
    timestamps, est = read_tum(run_dir / TRAJ_EST)
    gt = None
    if (run_dir / TRAJ_GT).is_file():
        gt_times, gt_poses = read_tum(run_dir / TRAJ_GT, invalid="nan")
        # Frames whose ground truth was not valid have no line: NaN there.
        rows = np.searchsorted(timestamps, gt_times)
        rows = np.clip(rows, 0, len(timestamps) - 1)
        if not np.allclose(timestamps[rows], gt_times, atol=1e-6):
            raise ValueError(f"{run_dir / TRAJ_GT}: timestamps that {TRAJ_EST} does not have")
        gt = np.full((len(timestamps), 4, 4), np.nan)
        gt[rows] = gt_poses
    return timestamps, est, gt


def write_timings(run_dir: Path, rows: list[dict]) -> None:
    stages = sorted({k for row in rows for k in row} - {"frame", "keyframe", "submap"})
    with open(run_dir / TIMINGS, "w", newline="") as f:
        writer = csv.DictWriter(f, ["frame", "keyframe", "submap", *stages], restval=0.0)
        writer.writeheader()
        writer.writerows(rows)


def read_timings(run_dir) -> list[dict]:
    with open(Path(run_dir) / TIMINGS, newline="") as f:
        rows = list(csv.DictReader(f))
    return [{k: float(v) for k, v in row.items()} for row in rows]


# --- the map ---------------------------------------------------------------------------------
def write_submaps(run_dir: Path, submaps, keyframe_frame_of: dict[int, int]) -> None:
    """submaps: glc_slam Submaps (any device); keyframe_frame_of: keyframe id -> frame index."""
    folder = run_dir / SUBMAPS
    folder.mkdir(exist_ok=True)
    for submap in submaps:
        stem = f"submap_{submap.id:03d}"
        write_gaussians_ply(folder / f"{stem}.ply", **submap.render_args())
        frames = [kf.frame_index for kf in submap.keyframes]
        created_by = submap.keyframe_ids.cpu().numpy()
        info = dict(
            id=submap.id,
            gaussians=submap.count,
            keyframe_frames=frames,
            global_keyframe_frame=keyframe_frame_of[submap.global_keyframe_id],
            gaussians_per_keyframe={
                str(keyframe_frame_of[int(k)]): int(n)
                for k, n in zip(*np.unique(created_by, return_counts=True), strict=True)
            },
        )
        (folder / f"{stem}.json").write_text(json.dumps(info, indent=2))


def write_keyframes_meta(run_dir: Path, keyframes: list[dict]) -> None:
    """keyframes: {"keyframe_id", "frame" (trajectory index), "dataset_index", "submap"}."""
    (run_dir / KEYFRAMES_META).write_text(json.dumps({"keyframes": keyframes}, indent=2))


def read_keyframes_meta(run_dir, frames: int) -> list[dict]:
    """What write_keyframes_meta wrote, each entry checked against a trajectory of `frames`
    rows (an edited or damaged file names itself, not a KeyError deep in `eval`)."""
    path = Path(run_dir) / KEYFRAMES_META
    keyframes = read_json(path).get("keyframes")
    if not isinstance(keyframes, list):
        raise ValueError(f"{path}: 'keyframes' must be a list")
    for number, kf in enumerate(keyframes):
        fields = ("frame", "dataset_index", "submap")
        if not isinstance(kf, dict) or not all(
            isinstance(kf.get(k), int) and not isinstance(kf.get(k), bool) for k in fields
        ):
            raise ValueError(f"{path}: keyframe {number} needs integer {', '.join(fields)}")
        if not 0 <= kf["frame"] < frames:
            raise ValueError(
                f"{path}: keyframe {number} is frame {kf['frame']}, but the trajectory has "
                f"{frames} frames"
            )
    return keyframes


def read_json(path: Path) -> dict:
    """A JSON object from a run folder's file, or a ValueError naming the file."""
    try:
        value = json.loads(Path(path).read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file") from None
    if not isinstance(value, dict):
        raise ValueError(f"{path}: must hold a JSON object, got {type(value).__name__}")
    return value


def read_submaps(run_dir) -> list[tuple[dict, dict]]:
    """-> [(gaussian tensors, info)] in submap order."""
    folder = Path(run_dir) / SUBMAPS
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no submaps in this run folder")
    out = []
    for info_path in sorted(folder.glob("submap_*.json")):
        info = read_json(info_path)
        if not isinstance(info.get("id"), int):
            raise ValueError(f"{info_path}: needs an integer 'id'")
        gaussians = read_gaussians_ply(info_path.with_suffix(".ply"))
        out.append(({k: torch.as_tensor(v) for k, v in gaussians.items()}, info))
    if not out:
        raise FileNotFoundError(f"{folder}: no submap_*.json files")
    return out


def export_point_cloud(run_dir, out_path=None, overwrite: bool = False) -> tuple[Path, int]:
    """Merges submaps/ into one 3DGS PLY (default RUN_DIR/point_cloud.ply, which is rewritten:
    it is this function's own output). An `out_path` that exists is replaced only with
    `overwrite` (it may be anybody's file), a folder never; its parent folders are made."""
    run_dir = require_run_folder(run_dir)
    path = Path(out_path) if out_path else run_dir / POINT_CLOUD
    if out_path is not None:
        if path.is_dir():
            raise IsADirectoryError(f"--out {path}: is a folder; give the PLY file's path")
        if path.exists() and not overwrite and path.resolve() != (run_dir / POINT_CLOUD).resolve():
            raise FileExistsError(f"--out {path}: the file exists; pass --overwrite to replace it")
    parts = [gaussians for gaussians, _ in read_submaps(run_dir)]
    merged = {k: torch.cat([p[k] for p in parts]) for k in parts[0]}
    finite = torch.stack([v.isfinite().all(1) for v in merged.values()]).all(0)  # (N,)
    if not finite.all():
        bad = int((~finite).sum())
        if bad == len(finite):
            raise ValueError(
                f"{run_dir / SUBMAPS}: every Gaussian has a non-finite parameter: nothing to export"
            )
        log.warning(
            "%s: %d of %d Gaussians have non-finite parameters (NaN or inf): left out of %s",
            run_dir / SUBMAPS,
            bad,
            len(finite),
            path,
        )
        merged = {k: v[finite] for k, v in merged.items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_gaussians_ply(path, **merged)
    return path, int(merged["means"].shape[0])


# --- renders, metrics and mesh ---------------------------------------------------------------
@torch.no_grad()
def render_view(gaussians: dict, view: KeyframeView):
    """-> rendered colour (H, W, 3), depth (H, W) (0 where alpha < 0.5), alpha (H, W)."""
    from glc_slam.ops.render import rasterize

    height, width = view.depth.shape
    cam_from_world = torch.as_tensor(np.linalg.inv(view.world_from_cam), dtype=torch.float32)
    device = gaussians["means"].device
    out = rasterize(
        **gaussians,
        cam_from_world=cam_from_world.to(device),
        K=view.K,
        width=width,
        height=height,
    )
    alpha = out.alpha.cpu().numpy()
    depth = (out.depth / out.alpha.clamp_min(1e-6)).cpu().numpy() * (alpha >= 0.5)
    return out.color.clamp(0, 1).cpu().numpy(), depth.astype(np.float32), alpha


def keyframe_outputs(
    run_dir: Path,
    submap_gaussians: dict[int, dict],
    views: list[KeyframeView],
    render_count: int,
    mesh_voxel_size: float,
    gt_mesh=None,
    mesh_depth_views: int = 0,
) -> dict:
    """Renders every keyframe from its submap: PSNR / SSIM / depth L1 (and its coverage split,
    view_scores) against the input, side-by-side images for `render_count` evenly spread
    keyframes, and the TSDF mesh of the rendered depth (mesh_voxel_size 0 = no mesh).
    gt_mesh: (vertices, faces) or None; with it the mesh metrics, and the mesh depth L1 from
    `mesh_depth_views` random views (0 = none)."""
    scores, fused = [], []
    show = set(np.linspace(0, len(views) - 1, min(render_count, len(views))).round().astype(int))
    (run_dir / RENDERS).mkdir(exist_ok=True)
    for i, view in enumerate(views):
        color, depth, _ = render_view(submap_gaussians[view.submap_id], view)
        scores.append(view_scores(color, depth, view))
        fused.append((view, depth))
        if i in show:
            _write_side_by_side(
                run_dir / RENDERS / f"keyframe_{view.frame_index:05d}.png", view, color, depth
            )
    metrics = {"keyframes_rendered": len(views), **mean_scores(scores)}
    if mesh_voxel_size > 0 and fused:
        metrics.update(_write_mesh(run_dir, fused, mesh_voxel_size, gt_mesh, mesh_depth_views))
    return metrics


def heldout_outputs(submap_gaussians: dict[int, dict], views: list[KeyframeView]) -> dict:
    """The same scores at held-out frames (glc_slam.evaluation.heldout: frames mapping never
    saw), each rendered from its estimated pose with the submap that tracked it; keys
    prefixed "heldout_"."""
    scores = [
        view_scores(*render_view(submap_gaussians[view.submap_id], view)[:2], view)
        for view in views
    ]
    return {"heldout_frames": len(views), **mean_scores(scores, "heldout_")}


def view_scores(color, depth, view: KeyframeView) -> dict:
    """One view's render (colour (H, W, 3), depth (H, W), 0 = not covered) against its input:
    psnr_db, ssim, and where the input has depth depth_l1_m (uncovered pixels count as their
    whole depth, as the peers count them), depth_l1_covered_m (covered pixels only) and
    depth_coverage (share of the input's depth pixels the map covers)."""
    from glc_slam.evaluation import depth_errors, psnr, ssim

    scores = {"psnr_db": psnr(color, view.rgb), "ssim": ssim(color, view.rgb)}
    if (view.depth > 0).any():
        errors = depth_errors(depth, view.depth)
        scores["depth_l1_m"] = errors["l1"]
        scores["depth_l1_covered_m"] = errors["l1_covered"]
        scores["depth_coverage"] = errors["coverage"]
    return scores


SCORES = ("psnr_db", "ssim", "depth_l1_m", "depth_l1_covered_m", "depth_coverage")


def mean_scores(scores: list[dict], prefix: str = "") -> dict:
    """Each of SCORES averaged over the views that have it (None where none has)."""
    means = {}
    for name in SCORES:
        values = [s[name] for s in scores if s.get(name) is not None]
        means[prefix + name] = float(np.mean(values)) if values else None
    return means


def _write_mesh(run_dir: Path, fused, voxel_size: float, gt_mesh, depth_views: int) -> dict:
    from glc_slam.camera import Intrinsics
    from glc_slam.evaluation import mesh_depth_l1, mesh_metrics, tsdf_mesh
    from glc_slam.evaluation.guarded import guarded
    from glc_slam.frame import Frame
    from glc_slam.io.mesh import write_mesh_ply

    frames = []
    for view, depth in fused:
        h, w = depth.shape
        K = view.K
        intrinsics = Intrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], w, h)
        frames.append(Frame(view.frame_index, 0.0, view.rgb.astype(np.float32), depth, intrinsics))
    try:
        vertices, faces = tsdf_mesh(frames, [v.world_from_cam for v, _ in fused], voxel_size)
    except ValueError as error:  # nothing rendered with alpha >= 0.5: no surface to extract
        return {"mesh": f"not written: {error}"}
    write_mesh_ply(run_dir / MESH, vertices, faces)
    out = {"mesh_vertices": int(len(vertices)), "mesh_faces": int(len(faces))}
    if gt_mesh is not None and len(faces):
        scores = mesh_metrics(vertices, faces, *gt_mesh, threshold=max(0.01, voxel_size))
        out.update({f"mesh_{k}": v for k, v in scores.items()})
        if depth_views > 0:  # guarded apart: its failure keeps the scores above
            depth = guarded(
                out, "mesh_depth_l1", lambda: mesh_depth_l1(vertices, faces, *gt_mesh, depth_views)
            )
            if depth is not None:
                out["mesh_depth_l1_m"] = depth["depth_l1"]
                out["mesh_depth_views"] = depth["views"]
                out["mesh_depth_coverage"] = depth["coverage"]
    return out


def _write_side_by_side(path: Path, view: KeyframeView, color, depth) -> None:
    from PIL import Image

    top = np.concatenate([view.rgb, color], axis=1)
    scale = max(float(view.depth.max()), 1e-6)
    depths = np.concatenate([view.depth, depth], axis=1) / scale
    bottom = np.repeat(np.clip(depths, 0, 1)[..., None], 3, axis=2)
    image = np.concatenate([top, bottom], axis=0)
    Image.fromarray((np.clip(image, 0, 1) * 255).astype(np.uint8)).save(path)
