"""Every config shipped with the package loads and validates (a misspelt key or an
out-of-range value in a YAML file fails here, not in a user's run)."""

import pytest

from glc_slam.app.run import default_config_path
from glc_slam.config import SystemConfig

# System configs; configs/suites/ holds benchmark suites (tests/python/test_bench_suite.py).
CONFIGS = sorted(
    p for p in default_config_path().parent.rglob("*.yaml") if p.parent.name != "suites"
)


def test_the_shipped_configs_are_found():
    names = {path.name for path in CONFIGS}
    assert {"base.yaml", "synthetic.yaml", "room0.yaml", "room0_realtime.yaml"} <= names


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_shipped_config_loads_and_survives_writing(path, tmp_path):
    config = SystemConfig.from_yaml(path)  # raises on an unknown key or a bad value
    assert SystemConfig.from_yaml(config.write(tmp_path / "resolved.yaml")) == config


def test_replica_realtime_is_room0_with_a_lighter_schedule():
    folder = default_config_path().parent / "replica"
    accurate = SystemConfig.from_yaml(folder / "room0.yaml")
    realtime = SystemConfig.from_yaml(folder / "room0_realtime.yaml")
    assert realtime.mapping.first_iterations < accurate.mapping.first_iterations
    assert realtime.mapping.iterations < accurate.mapping.iterations
    light, full = realtime.tracking.gauss_newton, accurate.tracking.gauss_newton
    assert light.refine_iterations < full.refine_iterations
    # everything else is inherited
    assert realtime.data == accurate.data and realtime.seeding == accurate.seeding
    assert realtime.tracking.render.color_weight == accurate.tracking.render.color_weight


def test_a_yaml_alias_bomb_is_refused_at_once_and_messages_stay_short(tmp_path):
    import time

    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    for level in range(1, 10):  # 9^10 values once expanded, in ~400 bytes
        refs = ", ".join([f"*a{level - 1}"] * 9)
        lines.append(f"a{level}: &a{level} [{refs}]")
    lines.append("tracking:\n  iterations: *a9")
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("\n".join(lines) + "\n")
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"bomb.yaml.*aliases expand to more than"):
        SystemConfig.from_yaml(bomb)
    assert time.perf_counter() - start < 5  # was 91 s and 4 GB, then MemoryError
    big = tmp_path / "big.yaml"
    big.write_text("tracking:\n  render:\n    iterations: [" + ", ".join(["1"] * 5000) + "]\n")
    with pytest.raises(ValueError, match="tracking.render.iterations must be an integer") as error:
        SystemConfig.from_yaml(big)
    assert len(str(error.value)) < 300  # the value quoted in part, not 15 kB of it


def test_deep_nesting_duplicate_keys_and_huge_integers_are_errors_naming_the_file(tmp_path):
    deep = tmp_path / "deep.yaml"
    deep.write_text("data:\n  path: " + "[" * 20000 + "]" * 20000 + "\n")
    with pytest.raises(ValueError, match=r"deep.yaml:2: .*nested deeper than 64 levels"):
        SystemConfig.from_yaml(deep)  # was a RecursionError naming no file
    twice = tmp_path / "twice.yaml"
    twice.write_text("data:\n  width: 64\ntracking:\n  iterations: 5\ndata:\n  height: 48\n")
    with pytest.raises(ValueError, match=r"twice.yaml:5: .*'data' given twice \(lines 1 and 5\)"):
        SystemConfig.from_yaml(twice)  # YAML kept the second data: block, dropped width
    inner = tmp_path / "inner.yaml"
    inner.write_text("tracking:\n  iterations: 5\n  iterations: 6\n")
    with pytest.raises(ValueError, match=r"'iterations' given twice \(lines 2 and 3\)"):
        SystemConfig.from_yaml(inner)
    merged = tmp_path / "merged.yaml"  # a merge key's keys may be overridden: not a duplicate
    merged.write_text("common: &c {iterations: 5}\ntracking:\n  <<: *c\n  iterations: 7\n")
    with pytest.raises(ValueError, match="unknown config key 'common'"):
        SystemConfig.from_yaml(merged)
    huge = tmp_path / "huge.yaml"
    huge.write_text("data:\n  synthetic_seed: 12345678901234567890123\n")
    with pytest.raises(ValueError, match=r"data.synthetic_seed must fit in 64 bits"):
        SystemConfig.from_yaml(huge)  # was "Overflow when unpacking long long" at the run
    with pytest.raises(ValueError, match=r"data.width must be <= 16384"):
        SystemConfig.from_yaml(huge, ["data.synthetic_seed=1", "data.width=100000"])


def _restated(prefix: str, values: dict, inherited) -> list[str]:
    """The keys of a YAML mapping whose value equals what the config would have without them."""
    found = []
    for key, value in values.items():
        if key == "inherit_from":
            continue
        if isinstance(value, dict):
            found += _restated(f"{prefix}{key}.", value, getattr(inherited, key))
        elif getattr(inherited, key) == value:
            found.append(f"{prefix}{key}: {value!r}")
    return found


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_a_shipped_config_holds_only_what_it_changes(path):
    """One source of defaults: the dataclasses. A YAML key that repeats the value its parent
    (or, for a config without one, the dataclass default) gives is a second source that can
    silently disagree later."""
    import yaml

    values = yaml.safe_load(path.read_text()) or {}
    parent = values.get("inherit_from")
    inherited = SystemConfig.from_yaml(path.parent / parent) if parent else SystemConfig()
    assert _restated("", values, inherited) == [], f"{path} restates inherited values"


def test_the_check_for_restated_values_finds_one(tmp_path):
    (tmp_path / "parent.yaml").write_text("mapping:\n  iterations: 12\n")
    values = {"inherit_from": "parent.yaml", "mapping": {"iterations": 12, "first_iterations": 7}}
    inherited = SystemConfig.from_yaml(tmp_path / "parent.yaml")
    assert _restated("", values, inherited) == ["mapping.iterations: 12"]
    assert _restated("", {"seed": SystemConfig().seed}, SystemConfig()) == ["seed: 0"]


def test_system_without_a_config_runs_what_glc_slam_run_runs(monkeypatch, tmp_path):
    import glc_slam.app.run as run_module
    from glc_slam.app import cli
    from glc_slam.slam.system import System

    default = SystemConfig.from_yaml(default_config_path())
    assert System(None).config == default
    seen = {}

    def recorded(config, out, **kwargs):
        seen["config"] = config
        return {"frames": 0, "fps": 0.0, "skipped_frames": []}

    monkeypatch.setattr(run_module, "run", recorded)
    assert cli.main(["run", "--out", str(tmp_path / "run")]) == 0
    assert seen["config"] == default
    # base.yaml adds nothing: a dataset config starts from the dataclass defaults.
    assert SystemConfig.from_yaml(default_config_path().parent / "base.yaml") == SystemConfig()
