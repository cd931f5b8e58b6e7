"""Synthetic spray runs for the planner tests: trajectories, plants, a perfect tracker and a ledger.

Builders (imported by the other ``test_spray_*`` modules) and a few tests of the builders themselves.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from rowsight.act.spray import Boom, Nozzle, PlanStep, SprayPlanner, ValveCommand, default_boom
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D
from rowsight.eval.spray import (
    PlantDiscs,
    PoseTrack,
    SprayEval,
    ValveEventRow,
    ValveIntervals,
    evaluate_spray_arrays,
    intervals_from_events,
)

CAMERA_FOOTPRINT_M = (-0.635, 0.635, -0.475, 0.475)  # default simulator camera, robot frame
FRAME_RATE_HZ = 30.0


def speed_profile(legs: Sequence[tuple[float, float]], accel_mps2: float = 0.8,
                  frame_rate_hz: float = FRAME_RATE_HZ, x0_m: float = 0.0) -> PoseTrack:
    """Straight-line poses along field x driving *legs* ``(signed distance m, cruise speed m/s)``.

    Each leg accelerates from standstill at *accel_mps2*, cruises and brakes to a stop at its end; a leg
    with distance 0 is a pause of *speed* seconds.
    """
    dt_fine = 1e-3
    v_list: list[float] = []
    for dist, speed in legs:
        if dist == 0:
            v_list += [0.0] * round(speed / dt_fine)
            continue
        sign, d = math.copysign(1.0, dist), abs(dist)
        vmax = min(speed, math.sqrt(accel_mps2 * d))
        t_acc = vmax / accel_mps2
        d_cruise = d - vmax * t_acc
        t_cruise = d_cruise / vmax
        total = 2 * t_acc + t_cruise
        t = np.arange(0.0, total, dt_fine)
        v = np.minimum.reduce([accel_mps2 * t, np.full_like(t, vmax), accel_mps2 * (total - t)])
        v_list += list(sign * np.maximum(v, 0.0))
    v = np.asarray([*v_list, 0.0])
    x = x0_m + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt_fine)])
    t_fine = np.arange(len(v)) * dt_fine
    t = np.arange(0.0, t_fine[-1], 1.0 / frame_rate_hz)
    return PoseTrack(t, np.interp(t, t_fine, x), np.zeros(len(t)), np.zeros(len(t)))


def speed_knots(knots: Sequence[tuple[float, float]], frame_rate_hz: float = FRAME_RATE_HZ,
                x0_m: float = 0.0) -> PoseTrack:
    """Straight-line poses with the signed speed interpolated linearly between ``(t_s, v_mps)`` knots."""
    kt, kv = np.array(knots).T
    t_fine = np.arange(0.0, kt[-1], 1e-3)
    v = np.interp(t_fine, kt, kv)
    x = x0_m + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 1e-3)])
    t = np.arange(0.0, t_fine[-1], 1.0 / frame_rate_hz)
    return PoseTrack(t, np.interp(t, t_fine, x), np.zeros(len(t)), np.zeros(len(t)))


def row_plants(x_from: float, x_to: float, rows_y: Sequence[float] = (0.15, -0.15), spacing: float = 0.32,
               radius: tuple[float, float] = (0.04, 0.08), seed: int = 0, jitter: float = 0.01) -> PlantDiscs:
    """Crop discs along rows of field x, ids from 1."""
    rng = np.random.default_rng(seed)
    xs, ys, rs = [], [], []
    for y in rows_y:
        for x in np.arange(x_from, x_to, spacing):
            xs.append(x + rng.normal(0, jitter))
            ys.append(y + rng.normal(0, jitter))
            rs.append(rng.uniform(*radius))
    n = len(xs)
    return PlantDiscs(np.arange(1, n + 1), np.full(n, "crop"), np.array(xs), np.array(ys), np.array(rs))


def plants_of(rows: Sequence[tuple[float, float, float]], kind: str = "crop", first_id: int = 1) -> PlantDiscs:
    """Discs ``(x, y, r)`` with ids from *first_id*."""
    a = np.array(rows, float).reshape(-1, 3)
    return PlantDiscs(np.arange(first_id, first_id + len(a)), np.full(len(a), kind), a[:, 0], a[:, 1], a[:, 2])


def tracks_in_view(pose: Pose2D, plants: PlantDiscs, noise_m: float = 0.0,
                   rng: np.random.Generator | None = None,
                   footprint: tuple[float, float, float, float] = CAMERA_FOOTPRINT_M) -> Tracks:
    """A perfect tracker: the plants whose centre is in the camera's view, true ids and radii."""
    rel = pose.inverse().apply(np.column_stack([plants.x_m, plants.y_m]))
    x0, x1, y0, y1 = footprint
    sel = np.flatnonzero((rel[:, 0] >= x0) & (rel[:, 0] <= x1) & (rel[:, 1] >= y0) & (rel[:, 1] <= y1))
    xy = np.column_stack([plants.x_m[sel], plants.y_m[sel]])
    if noise_m > 0 and rng is not None:
        xy = xy + rng.normal(0.0, noise_m, xy.shape)
    return Tracks(plants.ids[sel], np.zeros((len(sel), 4)), xy_field_m=xy,
                  data={"radius_m": plants.radius_m[sel]})


@dataclass
class SprayRun:
    """The outcome of :func:`run_planner`."""

    steps: list[PlanStep]
    events: list[ValveCommand]
    rows: list[ValveEventRow]
    intervals: ValveIntervals
    ledger: set[int] = field(default_factory=set)


def run_planner(planner: SprayPlanner, poses: PoseTrack, plants: PlantDiscs, *,
                treated: Callable[[int], bool] | None = None, ledger: set[int] | None = None,
                frames: range | None = None, noise_m: float = 0.0, pose_noise_m: float = 0.0,
                seed: int = 0, tracks_fn: Callable[[int, Pose2D], Tracks] | None = None) -> SprayRun:
    """Drive *planner* over *poses* with a perfect tracker; claims go to *ledger* (a set).

    *noise_m* jitters the plant positions the tracker reports, *pose_noise_m* the pose the planner gets
    (standard deviations per frame, metres; the yaw gets *pose_noise_m* / 1 m radians).
    """
    ledger = set() if ledger is None else ledger
    rng = np.random.default_rng(seed)
    steps, events, rows = [], [], []
    for k in frames if frames is not None else range(len(poses)):
        pose = Pose2D(poses.x_m[k], poses.y_m[k], poses.yaw_rad[k])
        tracks = tracks_fn(k, pose) if tracks_fn is not None else tracks_in_view(pose, plants, noise_m, rng)
        if pose_noise_m > 0:
            pose = Pose2D(*(np.array(pose.as_tuple()) + rng.normal(0.0, pose_noise_m, 3)))

        def is_treated(pid: int) -> bool:
            return pid in ledger or (treated is not None and treated(pid))

        st = planner.step(float(poses.t_s[k]), pose, tracks, is_treated)
        ledger.update(st.claims)
        steps.append(st)
        events += st.events
        rows += [ValveEventRow(e.t_s, int(poses.frame[k]), e.nozzle, e.plant_id, e.action) for e in st.events]
    return SprayRun(steps, events, rows, intervals_from_events(rows, float(poses.t_s[-1])), ledger)


def evaluate(run: SprayRun, poses: PoseTrack, plants: PlantDiscs, boom: Boom, **kw: object) -> SprayEval:
    kw.setdefault("camera_footprint_m", CAMERA_FOOTPRINT_M)
    return evaluate_spray_arrays(poses, plants, run.intervals, boom, **kw)  # type: ignore[arg-type]


def one_nozzle_boom(length: float = 0.05, width: float = 0.3, **timing: float) -> Boom:
    return Boom((Nozzle(0, -0.9, 0.0, length, width),), **timing)


# ------------------------------------------------------------------------------------------ tests
def test_speed_profile_drives_the_legs() -> None:
    poses = speed_profile([(2.0, 0.4), (0.0, 1.0), (-1.0, 0.4)])
    assert abs(poses.x_m.max() - 2.0) < 0.01
    assert abs(poses.x_m[-1] - 1.0) < 0.01
    v = np.diff(poses.x_m) / np.diff(poses.t_s)
    assert v.max() <= 0.41 and v.min() >= -0.41


def test_tracker_reports_plants_in_view_only() -> None:
    plants = plants_of([(0.0, 0.15, 0.05), (1.0, 0.15, 0.05)])
    tr = tracks_in_view(Pose2D(0.0, 0.0, 0.0), plants)
    assert tr.ids.tolist() == [1]
    assert tr.data["radius_m"].tolist() == [0.05]


def test_default_boom_is_behind_the_camera() -> None:
    b = default_boom()
    _, x1, _, _ = b.extent_robot_m()
    assert x1 < CAMERA_FOOTPRINT_M[0]
