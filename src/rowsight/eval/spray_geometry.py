"""Geometry of the spray evaluation: disc cells, swept footprints, passes of the boom over a plant."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rowsight.eval.spray_inputs import BoomGeometry, PlantDiscs, PoseTrack

F64 = NDArray[np.float64]


def _disc_cells(radius_m: float, cell_m: float) -> F64:
    """Centres ``(C, 2)`` of the *cell_m* cells whose centre lies inside a disc of *radius_m* at the origin."""
    n = max(1, math.ceil(radius_m / cell_m))
    c = (np.arange(-n, n) + 0.5) * cell_m
    xx, yy = np.meshgrid(c, c, indexing="ij")
    keep = xx * xx + yy * yy <= radius_m * radius_m
    if not keep.any():
        return np.zeros((1, 2))
    return np.column_stack([xx[keep], yy[keep]])


def _sample_times(poses: PoseTrack, t0: float, t1: float, geo: BoomGeometry) -> F64:
    """Times in ``[t0, t1]`` (both included) at which every footprint moves less than a quarter of its
    shorter side between samples."""
    step = 0.25 * float(np.min(np.minimum(geo.length_m, geo.width_m)))
    inner = poses.t_s[(poses.t_s > t0) & (poses.t_s < t1)]
    ts = np.concatenate([[t0], inner, [t1]])
    x, y, yaw = poses.at(ts)
    reach = float(np.max(np.hypot(np.abs(geo.x_m) + geo.length_m, np.abs(geo.y_m) + geo.width_m)))
    seg = np.hypot(np.diff(x), np.diff(y)) + np.abs(np.diff(yaw)) * reach
    out = [ts[:1]]
    for i, d in enumerate(seg):
        n = max(1, math.ceil(d / step))
        out.append(np.linspace(ts[i], ts[i + 1], n + 1)[1:])
    return np.concatenate(out)


def _covered(cx: F64, cy: F64, px: float, py: float, r: float, x: F64, y: F64, yaw: F64, geo: BoomGeometry,
             j: int) -> NDArray[np.bool_]:
    """``(C,)``: disc cells (field centres *cx*, *cy*; disc at *px*, *py* of radius *r*) inside nozzle *j*'s
    footprint at any of the poses *x*, *y*, *yaw* (``(S,)`` each)."""
    c, s = np.cos(yaw), np.sin(yaw)
    fx = x + c * geo.x_m[j] - s * geo.y_m[j]
    fy = y + s * geo.x_m[j] + c * geo.y_m[j]
    near = np.hypot(fx - px, fy - py) <= r + 0.5 * math.hypot(geo.length_m[j], geo.width_m[j]) + 1e-9
    out = np.zeros(len(cx), dtype=bool)
    idx = np.flatnonzero(near)
    for a in range(0, len(idx), 64):
        k = idx[a:a + 64]
        dx, dy = cx[None, :] - fx[k, None], cy[None, :] - fy[k, None]
        rx, ry = c[k, None] * dx + s[k, None] * dy, -s[k, None] * dx + c[k, None] * dy
        out |= ((np.abs(rx) <= 0.5 * geo.length_m[j]) & (np.abs(ry) <= 0.5 * geo.width_m[j])).any(axis=0)
    return out


def _footprint_meets_discs(x: F64, y: F64, yaw: F64, geo: BoomGeometry, j: int, plants: PlantDiscs,
                           margin_m: float = 0.0) -> NDArray[np.bool_]:
    """``(S, P)``: nozzle *j*'s footprint at the *S* poses meets each plant disc (radius + *margin_m*)."""
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    dx, dy = plants.x_m[None, :] - x[:, None], plants.y_m[None, :] - y[:, None]
    rx, ry = c * dx + s * dy, -s * dx + c * dy
    u = np.maximum(np.abs(rx - geo.x_m[j]) - 0.5 * geo.length_m[j], 0.0)
    v = np.maximum(np.abs(ry - geo.y_m[j]) - 0.5 * geo.width_m[j], 0.0)
    r = plants.radius_m[None, :] + margin_m
    return u * u + v * v <= r * r


def _seen_times(poses: PoseTrack, plants: PlantDiscs, footprint: tuple[float, float, float, float] | None) -> F64:
    if footprint is None:
        return np.full(len(plants), poses.t_s[0])
    x0, x1, y0, y1 = footprint
    c, s = np.cos(poses.yaw_rad)[:, None], np.sin(poses.yaw_rad)[:, None]
    dx, dy = plants.x_m[None, :] - poses.x_m[:, None], plants.y_m[None, :] - poses.y_m[:, None]
    rx, ry = c * dx + s * dy, -s * dx + c * dy
    inside = (rx >= x0) & (rx <= x1) & (ry >= y0) & (ry <= y1)  # (N, P)
    first = np.argmax(inside, axis=0)
    return np.where(inside.any(axis=0), poses.t_s[first], np.inf)


def _near_spans(poses: PoseTrack, px: float, py: float, reach: float, t_from: float) -> list[tuple[float, float]]:
    """Time spans (after *t_from*) when a point is within *reach* of the robot origin."""
    d = np.hypot(poses.x_m - px, poses.y_m - py)
    near = (d <= reach) & (poses.t_s >= t_from)
    spans = []
    idx = np.flatnonzero(np.diff(np.concatenate([[0], near.astype(np.int8), [0]])))
    for a, b in zip(idx[::2], idx[1::2], strict=True):
        t0 = max(poses.t_s[max(a - 1, 0)], t_from)
        t1 = poses.t_s[min(b, len(poses) - 1)]
        if t1 > t0:
            spans.append((float(t0), float(t1)))
    return spans


def _boom_box(geo: BoomGeometry) -> tuple[float, float, float, float]:
    """Robot-frame bounding box ``(x_min, x_max, y_min, y_max)`` of every footprint, metres."""
    return (float(np.min(geo.x_m - 0.5 * geo.length_m)), float(np.max(geo.x_m + 0.5 * geo.length_m)),
            float(np.min(geo.y_m - 0.5 * geo.width_m)), float(np.max(geo.y_m + 0.5 * geo.width_m)))


def _passes(t: F64, rx: F64, ry: F64, r: float, box: tuple[float, float, float, float], pad: float,
            reversal_m: float) -> list[tuple[float, float]]:
    """Passes over one plant (module docs): ``(t_start, t_end)`` spans, in time order.

    Args:
        t: ``(S,)`` sample times covering the track, seconds (consecutive footprints at most *pad* apart).
        rx: ``(S,)`` the plant's centre in the robot frame at those times, metres (x).
        ry: ``(S,)`` the same, y.
        r: Disc radius, metres.
        box: The boom's footprint bounding box (:func:`_boom_box`).
        pad: Reach beyond the box, metres (at least the footprint's movement between samples).
        reversal_m: Retreat of ``rx`` from its furthest point that counts as a reversal, metres.
    """
    x0, x1, y0, y1 = box
    u = np.maximum(np.maximum(x0 - rx, rx - x1), 0.0)
    v = np.maximum(np.maximum(y0 - ry, ry - y1), 0.0)
    near = u * u + v * v <= (r + pad) ** 2
    edges = np.flatnonzero(np.diff(np.concatenate([[0], near.astype(np.int8), [0]])))
    spans: list[tuple[float, float]] = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):  # samples a .. b-1 are within reach
        start, direction, hi, lo, ext = a, 0.0, a, a, a
        for k in range(a + 1, b):
            if direction == 0.0:  # the sweep direction is not known yet
                hi = k if rx[k] > rx[hi] else hi
                lo = k if rx[k] < rx[lo] else lo
                if rx[hi] - rx[lo] > reversal_m:
                    direction = 1.0 if hi > lo else -1.0
                    ext = hi if direction > 0 else lo
                continue
            if direction * (rx[k] - rx[ext]) >= 0.0:
                ext = k
            elif direction * (rx[ext] - rx[k]) > reversal_m:  # turned back: a new pass from the turning point
                spans.append((float(t[start]), float(t[ext])))
                direction = -direction
                seg = direction * rx[ext:k + 1]
                start, ext = ext, ext + int(np.argmax(seg))
        spans.append((float(t[start]), float(t[b - 1])))
    return [(t0, t1) for t0, t1 in spans if t1 >= t0]


def _layers(pieces: list[tuple[int, int, NDArray[np.bool_]]], n_cells: int) -> tuple[NDArray[np.int32], int]:
    """Application layers per cell (module docs) from pieces ``(pass, nozzle row, covered cells)``, and the
    number of passes with any covered cell."""
    layers = np.zeros(n_cells, dtype=np.int32)
    by_pass: dict[int, dict[int, NDArray[np.int32]]] = {}
    for k, j, cov in pieces:
        per = by_pass.setdefault(k, {})
        per[j] = per[j] + cov if j in per else cov.astype(np.int32)
    for per in by_pass.values():
        layers += np.max(np.stack(list(per.values())), axis=0)
    return layers, sum(any(c.any() for c in per.values()) for per in by_pass.values())


