"""Valve pulses on the planner's time grid: stretches of a boolean mask, merged and lengthened.

A mask has one sample per grid step (``resolution_s``); a pulse ``[a, e)`` keeps the valve open on the
ground from sample *a* up to (not including) sample *e*.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Mask = NDArray[np.bool_]


def _runs(mask: Mask) -> list[list[int]]:
    """``[start, end)`` index pairs of the true stretches of *mask*."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return [[int(a), int(b)] for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True)]


def _merge(runs: list[list[int]], forbid: Mask, gap_n: int) -> list[list[int]]:
    """Bridge gaps shorter than *gap_n* samples that hold no forbidden sample (and any overlap)."""
    out: list[list[int]] = []
    for r in runs:
        if out and (r[0] <= out[-1][1] or (r[0] - out[-1][1] < gap_n and not forbid[out[-1][1]:r[0]].any())):
            out[-1][1] = max(out[-1][1], r[1])
        else:
            out.append(list(r))
    return out


def pulses(allowed: Mask, forbid: Mask, core: Mask, first: int, is_open: bool, gap_n: int,
            pulse_n: int) -> list[list[int]]:
    """The pulses of one valve on the grid: allowed stretches merged over short gaps, lengthened to
    *pulse_n* samples (end first, else start, never before *first* or over a forbidden sample), and kept
    only when they reach a disc's core (*core*) — except the pulse already open at sample 0."""
    k = len(allowed)
    fixed: list[list[int]] = []
    bound = first
    for a, e in _merge(_runs(allowed), forbid, gap_n):
        if (is_open and a == 0) or e - a >= pulse_n or e == k:
            fixed.append([a, e])
        elif a + pulse_n <= k and not forbid[e:a + pulse_n].any():
            fixed.append([a, a + pulse_n])
        elif e - pulse_n >= bound and not forbid[e - pulse_n:a].any():
            fixed.append([e - pulse_n, e])
        if fixed:
            bound = fixed[-1][1] + gap_n
    return [r for r in _merge(fixed, forbid, gap_n) if (is_open and r[0] == 0) or core[r[0]:r[1]].any()]


def pulse_plant(W: Mask, ids: list[int], a: int, e: int, first: bool) -> int:
    """The plant whose disc a pulse ``[a, e)`` meets first (or, with ``first=False``, last); -1 for none."""
    if not ids:
        return -1
    seg = W[:, a:e]
    hit = seg.any(axis=1)
    if not hit.any():
        return -1
    if first:
        return ids[int(np.argmin(np.where(hit, np.argmax(seg, axis=1), np.iinfo(np.int64).max)))]
    return ids[int(np.argmax(np.where(hit, seg.shape[1] - 1 - np.argmax(seg[:, ::-1], axis=1), -1)))]
