"""The no-memory baseline of the spray evaluation: a sprayer that opens a nozzle over every detection, on every
pass (no tracking, no record of what was treated), with ideal timing along the true trajectory."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.eval.spray_geometry import _footprint_meets_discs
from rowsight.eval.spray_inputs import (
    BoomGeometry,
    BoomLike,
    PlantDiscs,
    PoseTrack,
    ValveEventRow,
    ValveIntervals,
    _intervals,
)

F64 = NDArray[np.float64]


# ------------------------------------------------------------------------------------------ baseline
@dataclass(frozen=True, eq=False)
class FieldDetections:
    """Detections mapped into the field (all ``(M,)``): time seen (s), centre (m), radius (m)."""

    t_s: F64
    x_m: F64
    y_m: F64
    radius_m: F64

    def __len__(self) -> int:
        return len(self.t_s)


def detections_in_view(poses: PoseTrack, plants: PlantDiscs,
                       camera_footprint_m: tuple[float, float, float, float],
                       kinds: Sequence[str] = ("crop",)) -> FieldDetections:
    """Perfect per-frame detections: every plant of *kinds* whose centre is in the camera's view, per pose."""
    sel = np.isin(plants.kind, list(kinds))
    x0, x1, y0, y1 = camera_footprint_m
    c, s = np.cos(poses.yaw_rad)[:, None], np.sin(poses.yaw_rad)[:, None]
    dx, dy = plants.x_m[sel][None, :] - poses.x_m[:, None], plants.y_m[sel][None, :] - poses.y_m[:, None]
    rx, ry = c * dx + s * dy, -s * dx + c * dy
    f, p = np.nonzero((rx >= x0) & (rx <= x1) & (ry >= y0) & (ry <= y1))
    return FieldDetections(poses.t_s[f], plants.x_m[sel][p], plants.y_m[sel][p], plants.radius_m[sel][p])


def baseline_intervals_every_detection(
    detections: FieldDetections,
    poses: PoseTrack,
    boom: BoomLike | BoomGeometry | str | Path,
    *,
    margin_m: float = 0.01,
    resolution_s: float = 0.002,
    moving_speed_mps: float = 0.05,
) -> ValveIntervals:
    """Open intervals of a sprayer without tracking: every detection sprayed on every pass.

    A nozzle is open while the robot moves and the disc (radius + *margin_m*) of any detection made at or
    before that time meets its footprint, along the true trajectory (ideal timing: this baseline's only
    fault is having no memory of what it treated). Gaps shorter than the boom's ``min_gap_s`` are bridged
    and pulses shorter than ``min_pulse_s`` lengthened.

    Args:
        detections: Field positions of each frame's detections (:func:`detections_in_view`, or a detector's
            boxes projected to the ground).
        poses: True robot poses.
        boom: Boom object, :class:`BoomGeometry` or boom YAML path.
        margin_m: Added to every radius, metres.
        resolution_s: Time step of the open/closed decision, seconds.
        moving_speed_mps: Valves stay closed below this true speed.
    """
    geo = BoomGeometry.of(boom)
    t = np.arange(poses.t_s[0], poses.t_s[-1] + 0.5 * resolution_s, resolution_s)
    x, y, yaw = poses.at(t)
    v = np.hypot(np.gradient(x, t), np.gradient(y, t)) if len(t) > 1 else np.zeros(len(t))
    moving = v > moving_speed_mps
    # identical detections (the same disc seen in many frames) only matter from their first time
    order = np.argsort(detections.t_s, kind="stable")
    key = np.round(np.column_stack([detections.x_m, detections.y_m, detections.radius_m])[order], 9)
    det: PlantDiscs | None = None
    t_det = np.zeros(0)
    if len(key):
        _, first = np.unique(key, axis=0, return_index=True)
        first = np.sort(first)
        k = key[first]
        det = PlantDiscs(np.arange(len(k)), np.full(len(k), "crop"), k[:, 0], k[:, 1], k[:, 2])
        t_det = detections.t_s[order][first]
    rows: list[tuple[int, float, float, int]] = []
    gap_n = math.ceil(geo.min_gap_s / resolution_s - 1e-9)
    pulse_n = math.ceil(geo.min_pulse_s / resolution_s - 1e-9)
    for j in range(len(geo)):
        want = np.zeros(len(t), dtype=bool)
        if det is not None:
            for a in range(0, len(t), 2048):
                sl = slice(a, a + 2048)
                meet = _footprint_meets_discs(x[sl], y[sl], yaw[sl], geo, j, det, margin_m)
                want[sl] = (meet & (t_det[None, :] <= t[sl, None])).any(axis=1)
        want &= moving
        d = np.diff(np.concatenate([[0], want.astype(np.int8), [0]]))
        runs = [[int(a), int(b)] for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True)]
        merged: list[list[int]] = []
        for r in runs:
            if merged and r[0] - merged[-1][1] < gap_n:
                merged[-1][1] = r[1]
            else:
                merged.append(r)
        for a, b in merged:
            b = max(b, a + pulse_n)
            t1 = min(float(t[0] + b * resolution_s), float(poses.t_s[-1]))
            if t1 > t[a]:
                rows.append((int(geo.index[j]), float(t[a]), t1, -1))
    return _intervals(rows)


def baseline_events_every_detection(
    detections: FieldDetections,
    poses: PoseTrack,
    boom: BoomLike | BoomGeometry | str | Path,
    **kwargs: Any,
) -> list[ValveEventRow]:
    """:func:`baseline_intervals_every_detection` as ``valve_events.csv`` rows (for the same evaluation)."""
    return events_from_intervals(baseline_intervals_every_detection(detections, poses, boom, **kwargs), poses)


def events_from_intervals(intervals: ValveIntervals, poses: PoseTrack) -> list[ValveEventRow]:
    """Open/close rows of *intervals*, sorted by time; ``frame`` is the last pose frame at or before."""
    rows = []
    for m in range(len(intervals)):
        for t, action in ((float(intervals.t_open_s[m]), "open"), (float(intervals.t_close_s[m]), "close")):
            k = max(int(np.searchsorted(poses.t_s, t, side="right")) - 1, 0)
            rows.append(ValveEventRow(t, int(poses.frame[k]), int(intervals.nozzle[m]),
                                      int(intervals.plant_id[m]), action))
    rows.sort(key=lambda r: (r.t_s, r.action == "open", r.nozzle))
    return rows
