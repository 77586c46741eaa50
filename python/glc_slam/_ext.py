"""Loads the compiled core, with a sentence instead of a bare ImportError."""

try:
    from glc_slam import _core
except ImportError as error:  # pragma: no cover - only without a build
    raise ImportError(
        "glc_slam's compiled core (glc_slam._core) is missing or broken; build and install "
        f"the package with `pip install .` from the repository root ({error})"
    ) from error

__all__ = ["_core"]
