"""Gated optimal assignment — the one home of Hungarian matching in rowsight.

Two rules, both on :func:`scipy.optimize.linear_sum_assignment`:

* :func:`assign` (trackers): minimises ``sum(matched costs) + max_cost × (unmatched rows)``, so a pair
  is used only when it beats leaving its row free, and a cheap pair is never broken up just to fit in two
  dearer ones.
* :func:`assign_max_matches` (evaluation): the most pairs under the gate first, then the least total cost
  — the matching rule of the CLEAR-MOT and detection metrics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment


@dataclass(frozen=True, eq=False)
class Assignment:
    """The result of :func:`assign`.

    Attributes:
        matches: ``(K, 2)`` int64 ``[row, col]`` pairs, sorted by row.
        unmatched_rows: ``(N - K,)`` int64 rows left without a column, ascending.
        unmatched_cols: ``(M - K,)`` int64 columns left without a row, ascending.
    """

    matches: NDArray[np.int64]
    unmatched_rows: NDArray[np.int64]
    unmatched_cols: NDArray[np.int64]

    def __post_init__(self) -> None:
        self.matches.flags.writeable = False
        self.unmatched_rows.flags.writeable = False
        self.unmatched_cols.flags.writeable = False

    def __len__(self) -> int:
        return len(self.matches)

    @property
    def rows(self) -> NDArray[np.int64]:
        """``(K,)`` matched rows."""
        return self.matches[:, 0]

    @property
    def cols(self) -> NDArray[np.int64]:
        """``(K,)`` matched columns (``cols[i]`` goes with ``rows[i]``)."""
        return self.matches[:, 1]


def assign(cost: ArrayLike, max_cost: float) -> Assignment:
    """Match rows to columns at least cost, never using a pair that costs more than *max_cost*.

    Args:
        cost: ``(N, M)`` pair costs (any sign). ``inf`` and NaN entries are never matched.
        max_cost: The gate: pairs with ``cost > max_cost`` are forbidden (``cost == max_cost`` is allowed).
            Raising it matches more (and worse) pairs; ``inf`` allows every finite pair.

    Returns:
        The matched pairs and the unmatched rows and columns, minimising the matched costs plus
        *max_cost* for every unmatched row. An empty matrix or one whose pairs are all gated gives no
        matches.
    """
    c = np.asarray(cost, dtype=np.float64)
    if c.ndim != 2:
        raise ValueError(f"cost must be a 2-D (N, M) matrix, got shape {c.shape}")
    n, m = c.shape
    valid = np.isfinite(c) & (c <= max_cost)
    if not valid.any():
        return _result(np.zeros((0, 2), dtype=np.int64), n, m)
    # Fast path: every row taking its cheapest allowed column is a lower bound of the objective; when no
    # two rows want the same column it is feasible, hence optimal (the common case of separated plants).
    masked = np.where(valid, c, np.inf)
    best = masked.argmin(axis=1)
    has = valid[np.arange(n), best]
    chosen = best[has]
    if len(np.unique(chosen)) == len(chosen):
        rows_ = np.flatnonzero(has)
        return _result(np.column_stack([rows_, chosen]).astype(np.int64), n, m)
    # Each row may take one of n "unmatched" columns at the gate cost; a forbidden pair costs more than
    # that, so it is never chosen. The unmatched cost sits a hair above the gate so that a pair costing
    # exactly the gate is matched.
    gate = float(max_cost) if np.isfinite(max_cost) else float(c[valid].max()) + 1.0
    free = gate + 1e-9 * (1.0 + abs(gate))
    work = np.hstack([np.where(valid, c, free + 1.0 + abs(free)), np.full((n, n), free)])
    rows, cols = linear_sum_assignment(work)
    real = cols < m
    rows, cols = rows[real], cols[real]
    ok = valid[rows, cols]
    pairs = np.column_stack([rows[ok], cols[ok]]).astype(np.int64)
    return _result(pairs, n, m)


def _result(pairs: NDArray[np.int64], n: int, m: int) -> Assignment:
    if len(pairs) > 1 and (np.diff(pairs[:, 0]) < 0).any():
        pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)
    free_rows = np.ones(n, dtype=bool)
    free_cols = np.ones(m, dtype=bool)
    free_rows[pairs[:, 0]] = False
    free_cols[pairs[:, 1]] = False
    return Assignment(matches=pairs, unmatched_rows=np.flatnonzero(free_rows), unmatched_cols=np.flatnonzero(free_cols))


def assign_max_matches(cost: ArrayLike, max_cost: float = np.inf) -> Assignment:
    """The most one-to-one pairs with ``cost <= max_cost``, then the least total cost among them.

    Args:
        cost: ``(N, M)`` cost matrix; ``inf``/NaN entries are forbidden pairs.
        max_cost: Pairs with ``cost > max_cost`` stay unmatched.
    """
    c = np.asarray(cost, dtype=np.float64)
    if c.ndim != 2:
        raise ValueError(f"cost must be a 2-D (N, M) matrix, got shape {c.shape}")
    n, m = c.shape
    allowed = np.isfinite(c) & (c <= max_cost)
    if not allowed.any():
        return _result(np.zeros((0, 2), dtype=np.int64), n, m)
    finite = c[allowed]
    big = (np.abs(finite).max() + 1.0) * (n + m) + 1.0
    r, k = linear_sum_assignment(np.where(allowed, c, big))
    ok = allowed[r, k]
    return _result(np.column_stack([r[ok], k[ok]]).astype(np.int64), n, m)
