"""Open tours with a depot: nearest neighbour, then 2-opt and or-opt, priced exactly on an asymmetric matrix.

The generic part of :mod:`rowsight.act.weeding.tour` (weeding prices weed → bin → weed arcs with it;
fertilizing prices circle start → circle start). A tour starts at the depot (home), visits every stop
once and returns home; ``start[j]`` is home → stop *j*, ``pair[i, j]`` stop *i* → stop *j* and
``end[i]`` stop *i* → home. The search is deterministic (best reversal per start position, first
improving insertion, fixed scan order).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Improvements smaller than this are not taken (ends the local search).
EPS_S = 1e-9


def depot_matrix(start: NDArray[np.float64], pair: NDArray[np.float64],
                 end: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(n+1, n+1)`` arc costs with node *n* the depot (start → stop *j*, stop *i* → home)."""
    n = len(start)
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = pair
    m[n, :n] = start
    m[:n, n] = end
    return m


def two_opt(m: NDArray[np.float64], path: list[int]) -> bool:
    """One first-improvement scan of segment reversals of *path* (depot at both ends); True if it improved."""
    improved = False
    n = len(path) - 2
    i = 1
    while i < n:
        fwd = np.concatenate([[0.0], np.cumsum(m[path[:-1], path[1:]])])
        bwd = np.concatenate([[0.0], np.cumsum(m[path[1:], path[:-1]])])
        best_j, best = -1, -EPS_S
        a, b = path[i - 1], path[i]
        for j in range(i + 1, n + 1):
            c, d = path[j], path[j + 1]
            delta = (m[a, c] + (bwd[j] - bwd[i]) + m[b, d]) - (m[a, b] + (fwd[j] - fwd[i]) + m[c, d])
            if delta < best:
                best_j, best = j, delta
        if best_j > 0:
            path[i:best_j + 1] = path[i:best_j + 1][::-1]
            improved = True
        i += 1
    return improved


def or_opt(m: NDArray[np.float64], path: list[int]) -> bool:
    """One scan moving runs of 1–3 stops elsewhere (kept or reversed); True if it improved."""
    improved = False
    for length in (1, 2, 3):
        i = 1
        while i + length - 1 <= len(path) - 2:
            run = path[i:i + length]
            p, q = path[i - 1], path[i + length]
            inner = sum(m[run[k], run[k + 1]] for k in range(length - 1))
            inner_rev = sum(m[run[k + 1], run[k]] for k in range(length - 1))
            gain = m[p, run[0]] + inner + m[run[-1], q] - m[p, q]
            rest = path[:i] + path[i + length:]
            best, where, rev = -EPS_S, -1, False
            for k in range(len(rest) - 1):
                if k == i - 1:
                    continue
                u, v = rest[k], rest[k + 1]
                fwd = m[u, run[0]] + inner + m[run[-1], v] - m[u, v] - gain
                back = m[u, run[-1]] + inner_rev + m[run[0], v] - m[u, v] - gain
                for delta, r in ((fwd, False), (back, True)):
                    if delta < best:
                        best, where, rev = delta, k, r
            if where >= 0:
                seg = run[::-1] if rev else run
                path[:] = rest[:where + 1] + seg + rest[where + 1:]
                improved = True
            i += 1
    return improved


def improve_order(start: NDArray[np.float64], pair: NDArray[np.float64], end: NDArray[np.float64],
                  order: list[int]) -> list[int]:
    """2-opt and or-opt until neither improves the tour (each move's change is computed in O(1) from prefix
    sums of the arcs, both directions, so it is exact on an asymmetric matrix)."""
    n = len(start)
    m = depot_matrix(np.asarray(start, dtype=np.float64), pair, end)
    path = [n, *order, n]
    for _ in range(10 * n + 10):  # each round strictly improves: a bound, never reached in practice
        if not (two_opt(m, path) | or_opt(m, path)):
            break
    return path[1:-1]


def nearest_order(start: NDArray[np.float64], pair: NDArray[np.float64]) -> list[int]:
    """Nearest neighbour from home on *pair* (ties: the lower index)."""
    left = set(range(len(start)))
    if not left:
        return []
    j = min(left, key=lambda k: (float(start[k]), k))
    order = [j]
    left.remove(j)
    while left:
        j = min(left, key=lambda k: (float(pair[order[-1], k]), k))
        order.append(j)
        left.remove(j)
    return order


def optimised_order(start: NDArray[np.float64], pair: NDArray[np.float64], end: NDArray[np.float64]) -> list[int]:
    """Nearest neighbour, then 2-opt + or-opt: a short open tour from home through every stop and back."""
    return improve_order(start, pair, end, nearest_order(start, pair))
