"""Small array helpers of the stage-boundary types: read-only arrays and per-row data columns."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError


def frozen(a: NDArray[Any]) -> NDArray[Any]:
    """*a* made read-only (in place) and returned: stage outputs are never edited downstream."""
    a.setflags(write=False)
    return a


def row_columns(data: Mapping[str, Any], n: int, owner: str) -> dict[str, NDArray[Any]]:
    """Per-row extras validated to length *n* and frozen (copies); errors name ``owner.data[key]``."""
    out: dict[str, NDArray[Any]] = {}
    for key, value in data.items():
        arr = np.array(value)
        if arr.ndim == 0 or len(arr) != n:
            raise InputError(None, f"{owner}.data[{key!r}] of length {n}", f"shape {arr.shape}")
        out[key] = frozen(arr)
    return out
