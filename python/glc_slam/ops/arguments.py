"""Checks of plain (non-tensor) arguments shared by the ops and the datasets."""

from __future__ import annotations

import operator

import numpy as np


def checked_int(name: str, value, minimum: int | None) -> int:
    """`value` as an int >= minimum (numpy integers too), or an error naming `name`: a float
    would be truncated (a stride of 1.5 read as 1) or fail much later."""
    if isinstance(value, bool | np.bool_):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    try:
        number = operator.index(value)
    except TypeError:
        raise TypeError(
            f"{name} must be an integer, got {value!r} ({type(value).__name__})"
        ) from None
    if minimum is not None and number < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {number}")
    return number
