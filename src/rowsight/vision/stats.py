"""Small statistics over per-blob values shared by the detectors."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def weighted_median(values: NDArray[np.float64], weights: NDArray[np.float64]) -> float:
    """The *weights*-weighted median of *values* ``(N,)``: the smallest value at or below which half the
    weight lies (0.0 for no values or no weight)."""
    if len(values) == 0 or float(np.sum(weights)) <= 0:
        return 0.0
    order = np.argsort(values, kind="stable")
    cum = np.cumsum(weights[order])
    return float(values[order][int(np.searchsorted(cum, 0.5 * cum[-1]))])


__all__ = ["weighted_median"]
