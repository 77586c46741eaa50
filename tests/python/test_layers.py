"""The package's layers (ARCHITECTURE.md): imports go app -> slam -> ops, never upwards, and
the ops take plain arguments (no config import). Read from the source with ast, so that an
import inside a function counts too."""

import ast
from pathlib import Path

import glc_slam

PACKAGE = Path(glc_slam.__file__).parent

SHARED = {"config", "camera", "frame", "scenes", "datasets", "io", "evaluation"}


def _layer(module: str) -> str:
    """glc_slam.<layer>.x -> layer: the folders ops/, slam/, app/; the core (glc_slam._core,
    reached through glc_slam._ext) counts as ops; data types, datasets, I/O and evaluation are
    shared by all layers."""
    parts = module.split(".")
    if module == "glc_slam":
        return "package"
    top = parts[1]
    if top in ("ops", "slam", "app"):
        return top
    if top in ("_core", "_ext"):
        return "ops"
    if top in SHARED or top == "__main__":
        return "app" if top == "__main__" else "shared"
    return "unknown"


def _imports(path: Path) -> set[str]:
    """glc_slam modules imported by a source file (`from glc_slam import x` counts as
    glc_slam.x when x is a submodule, else as the package)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("glc_slam")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "glc_slam":
                for alias in node.names:
                    sub = PACKAGE / alias.name
                    compiled = any(PACKAGE.glob(f"{alias.name}.*.so"))  # _core
                    is_module = sub.with_suffix(".py").exists() or sub.is_dir() or compiled
                    found.add(f"glc_slam.{alias.name}" if is_module else "glc_slam")
            elif node.module.startswith("glc_slam."):
                found.add(node.module)
    return found


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(("glc_slam", *parts)), path


ALLOWED = {  # layer -> layers it may import
    "ops": {"ops"},
    "slam": {"ops", "slam", "shared"},
    "shared": {"ops", "shared"},
    "app": {"ops", "slam", "shared", "app", "package"},
}


def test_every_module_has_a_layer():
    unknown = [name for name, _ in _modules() if _layer(name) == "unknown"]
    assert not unknown, f"modules outside the layers of ARCHITECTURE.md: {unknown}"


def test_imports_never_go_up_a_layer():
    wrong = []
    for name, path in _modules():
        layer = _layer(name)
        if layer == "package":
            continue  # glc_slam/__init__.py: the public API gathers every layer
        for imported in _imports(path):
            if _layer(imported) not in ALLOWED[layer] and _layer(imported) != "unknown":
                wrong.append(f"{name} ({layer}) imports {imported} ({_layer(imported)})")
    assert not wrong, "\n".join(wrong)


def test_the_check_sees_a_wrong_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from glc_slam.config import TrackingConfig\n")
    assert _layer(next(iter(_imports(bad)))) == "shared"
    assert "shared" not in ALLOWED["ops"]  # so an op importing the config would fail above
