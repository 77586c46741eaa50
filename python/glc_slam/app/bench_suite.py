"""`glc-slam bench SUITE`: a benchmark suite — runs of shipped configs on dataset folders —
run one after another, on several GPUs (`--jobs N`) or as Ray tasks on a cluster (`--ray`),
and its table in the paper's layout.

A suite file (configs/suites/*.yaml) names its runs:

    name: replica
    download: where the data comes from and where it goes under --data-root
    repeats: 1                  # each run this many times, seeds 0 .. repeats-1
    warmup: 0                   # frames of a throwaway run first, in the run's process
    overrides: []               # section.key=value for every run
    runs:
      - {scene: room0, setting: realtime, config: replica/room0_realtime.yaml,
         data: Replica/room0}   # data: relative to --data-root ("" for the synthetic scene)

Each run gets its own run folder, OUT/<scene>-<setting>-seed<k>/, and the suite's tables are
OUT/<name>.md and OUT/<name>.csv: per scene and setting, and their average, the ATE RMSE,
PSNR / SSIM / depth L1 at keyframes, PSNR at held-out frames, mesh F1 and the paper's mesh
depth L1 where a mesh exists, fps, peak GPU memory; mean ± spread (half the range) over the
repeats. A run whose folder holds a finished run (its manifest and metrics.json) is not run
again, so a killed suite resumes where it stopped; a run that fails is reported in the table
with its one-line error and the others still run. Dataset folders are checked before
anything runs: a missing one is reported with the suite's download note.

Ray (`pip install '.[cluster]'`): `--ray auto` joins the cluster `ray start` made here,
`--ray ADDRESS` another, `--ray local` starts one in this process. Each run is one task
(one GPU when it runs on CUDA, else one CPU); run folders go to --out, which every node must
reach (a shared filesystem path), and the table is the local run's.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from queue import Queue

import yaml

from glc_slam.app import run_folder as rf
from glc_slam.config import CONFIG_DIR, default_config_path

log = logging.getLogger("glc_slam")


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One run of a suite: a config on a dataset folder, with a seed."""

    scene: str
    setting: str
    config: str  # absolute path of the YAML
    data: str  # absolute dataset path, "" for the synthetic scene
    overrides: tuple  # section.key=value
    seed: int
    warmup: int = 0  # frames of a throwaway run before it (CUDA start-up out of its fps)

    @property
    def name(self) -> str:
        return f"{self.scene}-{self.setting}-seed{self.seed}"


@dataclasses.dataclass
class Outcome:
    spec: RunSpec
    status: str  # "done" (this time), "finished before" (resumed), "failed", "missing" (data)
    metrics: dict | None = None
    error: str = ""


@dataclasses.dataclass
class Suite:
    name: str
    download: str
    runs: list  # RunSpec


def configs_dir() -> Path:
    """The shipped configs (installed with the package, or the checkout's)."""
    return CONFIG_DIR if CONFIG_DIR.is_dir() else default_config_path().parent


def load_suite(path, data_root) -> Suite:
    """The suite file `path` with its data folders under `data_root`; errors name the file
    and the entry."""
    path = Path(path)
    if not path.is_file():  # a shipped one: suites/NAME.yaml, or NAME.yaml, or NAME
        name = path if path.suffix else path.with_suffix(".yaml")
        shipped = [configs_dir() / name, configs_dir() / "suites" / name]
        found = [p for p in shipped if p.is_file()]
        if not found:
            raise FileNotFoundError(f"suite file not found: {path} (nor in {configs_dir()})")
        path = found[0]
    values = yaml.safe_load(path.read_text()) or {}
    if not isinstance(values, dict) or not isinstance(values.get("runs"), list):
        raise ValueError(f"{path}: a suite holds name, runs: [...] (see glc_slam.app.bench_suite)")
    repeats = values.get("repeats", 1)
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"{path}: repeats must be an integer >= 1, got {repeats!r}")
    common = [str(o) for o in values.get("overrides") or []]
    warmup = values.get("warmup", 0)
    if isinstance(warmup, bool) or not isinstance(warmup, int) or warmup < 0:
        raise ValueError(f"{path}: warmup must be an integer >= 0 frames, got {warmup!r}")
    specs = []
    for number, entry in enumerate(values["runs"], start=1):
        where = f"{path}: run {number}"
        if not isinstance(entry, dict):
            raise ValueError(f"{where}: must be a mapping (scene, setting, config, data)")
        missing = [k for k in ("scene", "setting", "config") if not entry.get(k)]
        if missing:
            raise ValueError(f"{where}: missing {', '.join(missing)}")
        config = Path(entry["config"])
        if not config.is_absolute():
            config = configs_dir() / config
        if not config.is_file():
            raise ValueError(f"{where}: config {entry['config']} not found ({config})")
        data = str(Path(data_root) / entry["data"]) if entry.get("data") else ""
        overrides = (*common, *(str(o) for o in entry.get("overrides") or []))
        for seed in range(repeats):
            specs.append(
                RunSpec(
                    entry["scene"], entry["setting"], str(config), data, overrides, seed, warmup
                )
            )
    names = [s.name for s in specs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"{path}: runs named twice (scene and setting): {', '.join(twice)}")
    return Suite(str(values.get("name") or path.stem), str(values.get("download") or ""), specs)


def missing_data(suite: Suite) -> list[str]:
    """The dataset folders (or bag files) the suite needs that are not there."""
    return sorted({s.data for s in suite.runs if s.data and not Path(s.data).exists()})


def finished_metrics(run_dir: Path) -> dict | None:
    """The metrics of a finished run in run_dir (its manifest, no checkpoint, metrics.json),
    None when it did not finish."""
    if not (run_dir / rf.MANIFEST).is_file() or (run_dir / rf.CHECKPOINT).exists():
        return None
    try:
        return json.loads((run_dir / rf.METRICS).read_text())
    except (OSError, ValueError):
        return None


def execute(spec: RunSpec, out_root, progress=None) -> Outcome:
    """One run into out_root/<name> (in this process), unless it finished there before.
    progress: a stream for the run's own progress bar (None: none)."""
    from glc_slam.app.run import run
    from glc_slam.config import SystemConfig

    out_dir = Path(out_root) / spec.name
    metrics = finished_metrics(out_dir)
    if metrics is not None:
        return Outcome(spec, "finished before", metrics)
    overrides = [*spec.overrides, f"seed={spec.seed}"]
    if spec.data:
        overrides.append(f"data.path={spec.data}")
    try:
        config = SystemConfig.from_yaml(spec.config, overrides)
        if spec.warmup:
            _warm_up(config, spec.warmup)
        # A folder a killed run left is replaced (only its own files: the manifest says which).
        replace = (out_dir / rf.MANIFEST).is_file()
        run(config, out_dir, progress=progress, overwrite=replace)
        metrics = finished_metrics(out_dir)  # as written (plain JSON), for every caller
    except Exception as error:  # the suite goes on; the table says why
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        log.warning("%s failed: %s", spec.name, message)
        return Outcome(spec, "failed", error=f"{type(error).__name__}: {message}")
    return Outcome(spec, "done", metrics)


def _warm_up(config, frames: int) -> None:
    """The config's first `frames` frames once, into a folder thrown away: what the first run
    in a process pays (CUDA context, kernels' first launches, allocator growth) stays out of
    the measured run's fps, as bench/quality_speed.py does it."""
    import tempfile

    from glc_slam.app.run import run

    if config.data.kind == "realsense":
        return  # a camera's frames are not for throwing away
    if config.data.max_frames:
        frames = min(frames, config.data.max_frames)
    warm = config.with_overrides([f"data.max_frames={frames}", "mapping.final_iterations=0"])
    with tempfile.TemporaryDirectory(prefix="glc_slam_warmup_") as folder:
        run(warm, Path(folder) / "run", progress=None)


def _execute_in_subprocess(spec: RunSpec, out_root, gpu: str | None) -> Outcome:
    """execute() in a child process (its own CUDA context), pinned to one GPU."""
    env = dict(os.environ)
    if gpu is not None:
        env["CUDA_VISIBLE_DEVICES"] = gpu
    payload = json.dumps({"spec": dataclasses.asdict(spec), "out": str(out_root)})
    child = subprocess.run(
        [sys.executable, "-m", "glc_slam.app.bench_suite", payload],
        env=env,
        capture_output=True,
        text=True,
    )
    lines = child.stdout.strip().splitlines()
    if child.returncode != 0 or not lines:
        last = (child.stderr.strip().splitlines() or ["no output"])[-1]
        return Outcome(spec, "failed", error=f"the run's process failed: {last}")
    result = json.loads(lines[-1])
    return Outcome(spec, result["status"], result["metrics"], result["error"])


def run_suite(suite: Suite, out_root, jobs: int = 1, ray_address: str = "", progress=None):
    """All runs of the suite -> their Outcomes, in the suite's order. jobs > 1: that many
    child processes at a time, the i-th on GPU i mod jobs (CUDA_VISIBLE_DEVICES) when there
    are GPUs; ray_address: Ray tasks instead (module docstring)."""
    out_root = Path(out_root)
    out_root.mkdir(parents=True, exist_ok=True)
    bar = None
    if progress is not None:
        from tqdm import tqdm

        bar = tqdm(total=len(suite.runs), file=progress, unit="run")

    def done(outcome: Outcome) -> Outcome:
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{outcome.spec.name}: {outcome.status}")
        return outcome

    try:
        if ray_address:
            return _run_on_ray(suite, out_root, ray_address, done)
        if jobs <= 1:  # each run's own bar below the suite's
            return [done(execute(spec, out_root, progress)) for spec in suite.runs]
        gpus = _gpu_count()
        free: Queue = Queue()
        for slot in range(jobs):
            free.put(str(slot % gpus) if gpus else None)

        def one(spec):
            gpu = free.get()
            try:
                return done(_execute_in_subprocess(spec, out_root, gpu))
            finally:
                free.put(gpu)

        with ThreadPoolExecutor(max_workers=jobs) as pool:
            return list(pool.map(one, suite.runs))
    finally:
        if bar is not None:
            bar.close()


def _gpu_count() -> int:
    import torch

    return torch.cuda.device_count() if torch.cuda.is_available() else 0


def _run_on_ray(suite: Suite, out_root: Path, address: str, done) -> list:
    try:
        import ray
    except ImportError:
        raise RuntimeError("--ray needs Ray: pip install '.[cluster]'") from None
    started_here = not ray.is_initialized()
    if started_here:
        if address == "local":
            ray.init(num_cpus=max(os.cpu_count() or 1, 1), include_dashboard=False)
        else:
            ray.init(address=address, include_dashboard=False)
    try:
        has_gpus = ray.cluster_resources().get("GPU", 0) > 0
        remote = ray.remote(execute)
        pending = {}
        for spec in suite.runs:
            gpu = has_gpus and _runs_on_cuda(spec)
            options = {"num_gpus": 1} if gpu else {"num_cpus": 1}
            pending[remote.options(**options).remote(spec, str(out_root))] = spec
        outcomes = {}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            spec = pending.pop(ready[0])
            try:
                outcomes[spec] = done(ray.get(ready[0]))
            except Exception as error:  # the task itself died (a node lost, out of memory)
                outcomes[spec] = done(Outcome(spec, "failed", error=f"Ray task: {error}"))
        return [outcomes[spec] for spec in suite.runs]
    finally:
        if started_here:
            ray.shutdown()


def _runs_on_cuda(spec: RunSpec) -> bool:
    from glc_slam.config import SystemConfig

    device = SystemConfig.from_yaml(spec.config, list(spec.overrides)).device
    return device != "cpu"


# --- the table ---------------------------------------------------------------------------------
# (column, metrics.json key, scale, digits)
COLUMNS = (
    ("ATE cm", "ate_rmse_m", 100.0, 2),
    ("PSNR dB", "psnr_db", 1.0, 2),
    ("SSIM", "ssim", 1.0, 3),
    ("depth L1 cm", "depth_l1_m", 100.0, 2),
    ("held-out PSNR dB", "heldout_psnr_db", 1.0, 2),
    ("mesh F1 %", "mesh_f1", 100.0, 1),
    ("mesh depth L1 cm", "mesh_depth_l1_m", 100.0, 2),
    ("fps", "fps", 1.0, 1),
    ("peak GPU MiB", "peak_gpu_memory_mib", 1.0, 0),
)


def _cell(values: list, digits: int) -> str:
    values = [v for v in values if v is not None]
    if not values:
        return ""
    mean = sum(values) / len(values)
    if len(values) == 1:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {(max(values) - min(values)) / 2:.{digits}f}"


def table_rows(outcomes: list) -> list[dict]:
    """One row per (scene, setting) in the order of first appearance, then one average per
    setting over its scenes (of the runs that finished; empty where a scene has no value)."""
    groups: dict = {}
    for outcome in outcomes:
        groups.setdefault((outcome.spec.scene, outcome.spec.setting), []).append(outcome)
    rows = []
    for (scene, setting), group in groups.items():
        finished = [o.metrics for o in group if o.metrics is not None]
        row = {"scene": scene, "setting": setting, "runs": f"{len(finished)}/{len(group)}"}
        for column, key, scale, digits in COLUMNS:
            values = [m.get(key) for m in finished]
            row[column] = _cell([v * scale if v is not None else None for v in values], digits)
        errors = sorted({o.error for o in group if o.status in ("failed", "missing")})
        row["error"] = "; ".join(errors)
        row["_values"] = {
            key: [m.get(key) * scale for m in finished if m.get(key) is not None]
            for _, key, scale, _ in COLUMNS
        }
        rows.append(row)
    for setting in dict.fromkeys(r["setting"] for r in rows):
        mine = [r for r in rows if r["setting"] == setting and r["scene"] != "average"]
        average = {"scene": "average", "setting": setting, "runs": "", "error": ""}
        for column, key, _, digits in COLUMNS:
            means = [sum(v) / len(v) for r in mine if (v := r["_values"][key])]
            complete = len(means) == len(mine)  # an average over some scenes is not one
            average[column] = f"{sum(means) / len(means):.{digits}f}" if means and complete else ""
        rows.append(average)
    return [{k: v for k, v in row.items() if k != "_values"} for row in rows]


def write_tables(suite: Suite, outcomes: list, out_root) -> tuple[Path, Path]:
    """OUT/<name>.md and OUT/<name>.csv from the outcomes."""
    rows = table_rows(outcomes)
    header = ["scene", "setting", *[c[0] for c in COLUMNS], "runs", "error"]
    out_root = Path(out_root)
    csv_path = out_root / f"{suite.name}.csv"
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=header, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    csv_path.write_text(buffer.getvalue())
    lines = [f"# {suite.name}", "", "| " + " | ".join(header) + " |"]
    lines.append("|" + "---|" * len(header))
    for row in rows:
        lines.append("| " + " | ".join(str(row[h]) for h in header) + " |")
    md_path = out_root / f"{suite.name}.md"
    md_path.write_text("\n".join(lines) + "\n")
    return md_path, csv_path


def _child_main(payload: str) -> int:
    """`python -m glc_slam.app.bench_suite JSON`: one execute() for run_suite(jobs > 1)."""
    values = json.loads(payload)
    spec = RunSpec(**{**values["spec"], "overrides": tuple(values["spec"]["overrides"])})
    outcome = execute(spec, values["out"])
    print(
        json.dumps({"status": outcome.status, "metrics": outcome.metrics, "error": outcome.error})
    )
    return 0


if __name__ == "__main__":
    sys.exit(_child_main(sys.argv[1]))
