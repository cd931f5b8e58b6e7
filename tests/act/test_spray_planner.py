"""Behaviour of the spray-once planner on synthetic straight-line runs, scored by ``rowsight.eval.spray``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rowsight.act.registry import PLANNERS
from rowsight.act.spray import Boom, Nozzle, SprayPlanner, SprayPlannerConfig, default_boom
from rowsight.core.config import config_defaults, constructor_defaults, from_mapping
from rowsight.core.errors import InputError
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D
from rowsight.eval.spray import PoseTrack, ValveEventRow, intervals_from_events
from tests.act.test_spray_harness import (
    evaluate,
    plants_of,
    row_plants,
    run_planner,
    speed_knots,
    speed_profile,
    tracks_in_view,
)

BOOM = default_boom()


def _events_between(run, t0: float, t1: float, action: str | None = None):
    return [e for e in run.events if t0 <= e.t_s <= t1 and (action is None or e.action == action)]


def _assert_clean(ev, *, min_fraction: float = 1.0) -> None:
    assert ev.eligible > 0
    assert ev.covered_95_fraction >= min_fraction, [p for p in ev.plants if p.eligible and p.coverage < 0.95]
    assert ev.double_sprayed == 0, [p for p in ev.plants if p.double_sprayed]
    assert ev.sprays_missing == 0


# ------------------------------------------------------------------------------------------ straight
@pytest.mark.parametrize(("speed", "y0"), [(0.2, 0.0), (0.45, 0.0), (0.8, 0.03), (0.4, -0.04)])
def test_straight_pass_sprays_each_plant_once(speed: float, y0: float) -> None:
    plants = row_plants(0.0, 2.0, seed=3)
    poses = speed_profile([(3.6, speed)], x0_m=-0.4)
    poses = PoseTrack(poses.t_s, poses.x_m, poses.y_m + y0, poses.yaw_rad)
    run = run_planner(SprayPlanner(BOOM), poses, plants)
    ev = evaluate(run, poses, plants, BOOM)
    assert ev.eligible == len(plants)
    _assert_clean(ev)
    assert all(p.sprays == 1 for p in ev.plants)  # every plant inside one nozzle's strip
    assert ev.mean_coverage > 0.999
    assert sorted(run.ledger) == sorted(plants.ids.tolist())
    done = sorted(i for s in run.steps for i in s.completed)
    assert done == sorted(plants.ids.tolist())
    assert 0.05 < ev.chemical_vs_blanket < 0.5


def test_plants_leave_the_view_before_the_boom_and_are_still_sprayed() -> None:
    plants = plants_of([(0.5, 0.15, 0.06)])
    poses = speed_profile([(2.5, 0.4)])
    run = run_planner(SprayPlanner(BOOM), poses, plants)
    opened = _events_between(run, 0, 99, "open")[0]
    k = int(np.searchsorted(poses.t_s, opened.command_t_s))
    pose = Pose2D(poses.x_m[k], poses.y_m[k], 0.0)
    assert len(tracks_in_view(pose, plants)) == 0  # out of view when the valve opens
    assert evaluate(run, poses, plants, BOOM).plants[0].coverage > 0.99


def test_rows_at_the_strip_boundary_use_both_nozzles_without_double_spray() -> None:
    plants = plants_of([(0.5, 0.0, 0.06), (0.9, 0.3, 0.05)])
    poses = speed_profile([(2.8, 0.4)])
    run = run_planner(SprayPlanner(BOOM), poses, plants)
    ev = evaluate(run, poses, plants, BOOM)
    _assert_clean(ev)
    assert [p.sprays for p in ev.plants] == [2, 2]
    assert {e.nozzle for e in run.events if e.plant_id == 1} == {1, 2}


# ------------------------------------------------------------------------------------------ reversal
def test_back_and_forth_sprays_nothing_twice() -> None:
    plants = row_plants(-0.3, 3.0, seed=4)
    poses = speed_profile([(2.6, 0.4), (0.0, 1.0), (-3.0, 0.4)])
    run = run_planner(SprayPlanner(BOOM), poses, plants)
    ev = evaluate(run, poses, plants, BOOM)
    _assert_clean(ev)
    t_rev = poses.t_s[np.argmax(poses.x_m)]
    reversing_opens = [e for e in _events_between(run, t_rev, 1e9, "open")]
    assert reversing_opens == []  # everything under the reverse pass was treated going forward
    assert all(p.sprays <= 1 for p in ev.plants)
    assert any(s.speed_mps < -0.3 for s in run.steps)


def test_plant_treated_in_the_ledger_is_never_sprayed() -> None:
    plants = plants_of([(0.4, 0.15, 0.05), (0.8, 0.15, 0.05), (1.2, 0.15, 0.05)])
    poses = speed_profile([(3.0, 0.4)])
    asked: list[int] = []

    def treated(pid: int) -> bool:
        asked.append(pid)
        return pid == 2

    run = run_planner(SprayPlanner(BOOM), poses, plants, treated=treated)
    ev = evaluate(run, poses, plants, BOOM)
    cov = {p.id: p.coverage for p in ev.plants}
    assert cov[2] == 0.0 and cov[1] > 0.99 and cov[3] > 0.99
    assert 2 in asked and 2 not in run.ledger
    assert all(e.plant_id != 2 for e in run.events)


def test_untreated_plant_passing_while_reversing_is_sprayed_with_negative_speed() -> None:
    # the robot reverses from x = 2.0; the plants behind the boom come from the tracker's map (frame 0 only)
    plants = plants_of([(0.7, 0.15, 0.06), (0.3, -0.15, 0.05)])
    poses = speed_profile([(-2.2, 0.35)], x0_m=2.0)
    mapped = Tracks(plants.ids, np.zeros((2, 4)), xy_field_m=np.column_stack([plants.x_m, plants.y_m]),
                    data={"radius_m": plants.radius_m})

    def tracks_fn(k: int, pose: Pose2D) -> Tracks:
        return mapped if k == 0 else tracks_in_view(pose, plants)

    run = run_planner(SprayPlanner(BOOM), poses, plants, tracks_fn=tracks_fn)
    ev = evaluate(run, poses, plants, BOOM, camera_footprint_m=None)
    _assert_clean(ev)
    assert [p.sprays for p in ev.plants] == [1, 1]
    speed_at = {round(s.t_s, 6): s.speed_mps for s in run.steps}
    for e in _events_between(run, 0, 99, "open"):
        k = max(t for t in speed_at if t <= e.command_t_s)
        assert speed_at[k] < -0.1


def test_reversing_mid_plant_finishes_the_plant_as_interrupted() -> None:
    plants = plants_of([(0.125, 0.15, 0.06)])
    poses = speed_profile([(1.0, 0.4), (0.0, 0.5), (-1.0, 0.4)])
    run = run_planner(SprayPlanner(BOOM), poses, plants)
    assert [i for s in run.steps for i in s.interrupted] == [1]
    ev = evaluate(run, poses, plants, BOOM)
    p = ev.plants[0]
    assert not p.eligible and 0.2 < p.coverage < 0.9 and not p.double_sprayed
    assert len(run.intervals) == 1


# ------------------------------------------------------------------------------------------ stopping
@pytest.mark.parametrize("offset", [-0.04, -0.01, 0.0, 0.03])
def test_stop_mid_plant_closes_and_resumes_without_double_spray(offset: float) -> None:
    # the robot stops at x = 1.0, where the nozzles' leading edge is at field x = 0.125
    plants = plants_of([(0.125 + offset, 0.15, 0.06)])
    poses = speed_profile([(1.0, 0.4), (0.0, 1.5), (1.0, 0.4)])
    run = run_planner(SprayPlanner(BOOM), poses, plants)
    stopped = poses.t_s[np.flatnonzero(np.isclose(poses.x_m, 1.0, atol=1e-4))]
    t_stop, t_go = float(stopped[0]), float(stopped[-1])
    closes = _events_between(run, t_stop - 0.2, t_stop + 0.1, "close")
    assert closes, "the valve must close when the robot stops"
    assert not _events_between(run, t_stop + 0.1, t_go, "open")  # nothing opens while standing
    ev = evaluate(run, poses, plants, BOOM)
    p = ev.plants[0]
    assert p.coverage >= 0.95 and not p.double_sprayed and p.double_fraction < 0.005
    assert len(run.intervals) == 2
    assert any(not s.moving for s in run.steps)


def test_stop_and_go_run_meets_the_floors() -> None:
    plants = row_plants(0.0, 4.0, seed=5)
    poses = speed_profile([(0.9, 0.4), (0.0, 1.0), (0.75, 0.45), (0.0, 2.0), (0.8, 0.3), (0.0, 0.7), (2.0, 0.4)])
    run = run_planner(SprayPlanner(BOOM), poses, plants)
    ev = evaluate(run, poses, plants, BOOM)
    _assert_clean(ev)
    assert ev.floors_met()


def test_robust_to_small_tracking_noise() -> None:
    plants = row_plants(-0.3, 3.0, seed=6)
    poses = speed_profile([(2.6, 0.4), (0.0, 1.0), (-3.0, 0.4)])
    run = run_planner(SprayPlanner(BOOM), poses, plants, noise_m=0.004, pose_noise_m=0.001, seed=1)
    _assert_clean(evaluate(run, poses, plants, BOOM))


# ------------------------------------------------------------------------------------- speed changes
@pytest.mark.parametrize("knots", [
    [(0.0, 0.15), (2.4, 0.15), (2.6, 0.7), (6.0, 0.7)],   # speeds up under the boom
    [(0.0, 0.7), (1.6, 0.7), (1.8, 0.15), (8.0, 0.15)],   # slows down under the boom
])
def test_speed_change_mid_pass(knots: list[tuple[float, float]]) -> None:
    plants = plants_of([(0.6, 0.15, 0.07), (0.75, -0.15, 0.05), (1.1, 0.15, 0.05)])
    poses = speed_knots(knots, x0_m=0.0)
    run = run_planner(SprayPlanner(BOOM), poses, plants)
    ev = evaluate(run, poses, plants, BOOM)
    _assert_clean(ev)
    assert all(p.sprays == 1 for p in ev.plants)


def test_odometry_speed_can_replace_the_pose_estimate() -> None:
    plants = row_plants(0.0, 1.5, seed=7)
    poses = speed_profile([(2.8, 0.4)])
    v = np.gradient(poses.x_m, poses.t_s)
    pl = SprayPlanner(BOOM)
    ledger: set[int] = set()
    rows = []
    for k in range(len(poses)):
        pose = Pose2D(poses.x_m[k], 0.0, 0.0)
        st = pl.step(poses.t_s[k], pose, tracks_in_view(pose, plants), ledger.__contains__, speed_mps=v[k])
        assert st.speed_mps == pytest.approx(v[k])
        ledger.update(st.claims)
        rows += [ValveEventRow(e.t_s, k + 1, e.nozzle, e.plant_id, e.action) for e in st.events]
    run_iv = intervals_from_events(rows, poses.t_s[-1])
    from rowsight.eval.spray import evaluate_spray_arrays

    _assert_clean(evaluate_spray_arrays(poses, plants, run_iv, BOOM))


# -------------------------------------------------------------------------------------- valve timing
def _with_timing(**timing: float) -> Boom:
    fields = dict(valve_open_latency_s=BOOM.valve_open_latency_s, valve_close_latency_s=BOOM.valve_close_latency_s,
                  min_pulse_s=BOOM.min_pulse_s, min_gap_s=BOOM.min_gap_s, flow_ml_per_s=BOOM.flow_ml_per_s)
    fields.update(timing)
    return Boom(BOOM.nozzles, **fields)


def test_latency_shifts_command_times_not_ground_times() -> None:
    plants = row_plants(0.5, 1.5, seed=8)
    poses = speed_knots([(0.0, 0.4), (9.0, 0.4)])
    fast, slow = _with_timing(), _with_timing(valve_open_latency_s=0.15, valve_close_latency_s=0.1)
    a = run_planner(SprayPlanner(fast), poses, plants)
    b = run_planner(SprayPlanner(slow, lookahead_s=1.2), poses, plants)
    for run, boom in ((a, fast), (b, slow)):
        for e in run.events:
            assert e.command_t_s == pytest.approx(e.t_s - boom.latency_s(e.open))
    ga = sorted((e.nozzle, e.action, e.t_s) for e in a.events)
    gb = sorted((e.nozzle, e.action, e.t_s) for e in b.events)
    assert [g[:2] for g in ga] == [g[:2] for g in gb]
    assert np.allclose([g[2] for g in ga], [g[2] for g in gb], atol=0.005)
    _assert_clean(evaluate(b, poses, plants, slow))


def test_close_neighbours_merge_into_one_pulse_far_ones_do_not() -> None:
    boom = _with_timing(min_gap_s=0.2)
    # at 0.4 m/s: pulses of plants 1 and 2 are 0.01 m (25 ms) apart, plants 2 and 3 0.25 m (625 ms)
    plants = plants_of([(0.5, 0.15, 0.05), (0.5 + 0.18, 0.15, 0.05), (0.5 + 0.18 + 0.42, 0.15, 0.05)])
    poses = speed_knots([(0.0, 0.4), (8.0, 0.4)])
    run = run_planner(SprayPlanner(boom), poses, plants)
    iv = run.intervals
    assert len(iv) == 2
    order = np.argsort(iv.t_open_s)
    assert iv.t_open_s[order[1]] - iv.t_close_s[order[0]] >= boom.min_gap_s
    ev = evaluate(run, poses, plants, boom)
    _assert_clean(ev)
    assert [p.sprays for p in ev.plants] == [1, 1, 1]


def test_short_pulses_are_lengthened_to_the_minimum() -> None:
    boom = _with_timing(min_pulse_s=0.3)
    # the plant pokes 2 cm into nozzle 0's strip (y > 0.3): a short pulse there, lengthened to 0.3 s
    plants = plants_of([(0.6, 0.25, 0.07)])
    poses = speed_knots([(0.0, 0.6), (6.0, 0.6)])
    run = run_planner(SprayPlanner(boom), poses, plants)
    lengths = run.intervals.t_close_s - run.intervals.t_open_s
    assert set(run.intervals.nozzle.tolist()) == {0, 1}
    assert lengths.min() >= boom.min_pulse_s - 1e-9
    _assert_clean(evaluate(run, poses, plants, boom))


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_valve_limits_and_no_bare_soil_on_random_runs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    boom = _with_timing(min_gap_s=0.08, min_pulse_s=0.06)
    plants = row_plants(-0.5, 4.0, spacing=float(rng.uniform(0.15, 0.35)), radius=(0.02, 0.09), seed=seed,
                        jitter=0.03)
    legs = [(float(rng.uniform(0.3, 1.5)) * s, float(rng.uniform(0.2, 0.6))) for s in (1, 1, -1, 1)]
    legs.insert(2, (0.0, float(rng.uniform(0.3, 1.5))))
    poses = speed_profile(legs)
    run = run_planner(SprayPlanner(boom), poses, plants)
    iv = run.intervals
    assert np.all(iv.t_close_s - iv.t_open_s >= boom.min_pulse_s - 1e-9)
    for n in np.unique(iv.nozzle):
        sel = np.sort(np.flatnonzero(iv.nozzle == n))
        t0, t1 = iv.t_open_s[sel], iv.t_close_s[sel]
        o = np.argsort(t0)
        assert np.all(t0[o][1:] - t1[o][:-1] >= boom.min_gap_s - 1e-9)
    ev = evaluate(run, poses, plants, boom)
    assert ev.sprays_missing == 0  # no pulse over bare soil
    assert ev.double_sprayed == 0


# ------------------------------------------------------------------------------------ state and config
def test_state_dict_round_trip_continues_identically() -> None:
    plants = row_plants(-0.3, 3.0, seed=9)
    poses = speed_profile([(1.05, 0.4), (0.0, 1.0), (1.0, 0.4), (0.0, 1.0), (-1.5, 0.4)])
    whole = run_planner(SprayPlanner(BOOM), poses, plants)
    for cut in (60, 170, 300):
        first = SprayPlanner(BOOM)
        part = run_planner(first, poses, plants, frames=range(cut))
        state = json.loads(json.dumps(first.state_dict(), allow_nan=False))
        second = SprayPlanner(BOOM)
        second.load_state_dict(state)
        rest = run_planner(second, poses, plants, frames=range(cut, len(poses)), ledger=set(part.ledger))
        assert part.events + rest.events == whole.events
        assert [s.claims for s in part.steps + rest.steps] == [s.claims for s in whole.steps]


def test_state_dict_rejects_another_boom_or_version() -> None:
    state = SprayPlanner(BOOM).state_dict()
    other = SprayPlanner(Boom((Nozzle(0, -0.9, 0.0, 0.05, 0.3),)))
    with pytest.raises(InputError, match="nozzles"):
        other.load_state_dict(state)
    with pytest.raises(InputError, match="version"):
        SprayPlanner(BOOM).load_state_dict({**state, "version": 99})


def test_config_mirrors_the_constructor() -> None:
    ctor = constructor_defaults(SprayPlanner)
    ctor.pop("boom")
    assert list(ctor.items()) == list(config_defaults(SprayPlannerConfig).items())
    cfg = from_mapping(SprayPlannerConfig, {"margin_m": 0.02, "treat_once": False})
    pl = PLANNERS.build("spray", cfg, boom=BOOM)
    assert pl.config == cfg


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"margin_m": -0.1}, "margin_m"),
    ({"lookahead_s": 0.05}, "lookahead_s"),
    ({"resolution_s": 0.0}, "resolution_s"),
    ({"min_speed_mps": 0.0}, "min_speed_mps"),
])
def test_bad_settings_are_rejected(kwargs: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        SprayPlanner(BOOM, **kwargs)


def test_time_must_increase() -> None:
    pl = SprayPlanner(BOOM)
    pl.step(1.0, Pose2D(), Tracks.empty(), lambda _: False)
    with pytest.raises(InputError, match="t_s"):
        pl.step(1.0, Pose2D(), Tracks.empty(), lambda _: False)


def test_abort_reports_plants_under_way() -> None:
    plants = plants_of([(0.5, 0.15, 0.06), (1.5, 0.15, 0.06)])
    poses = speed_profile([(3.0, 0.4)])
    whole = run_planner(SprayPlanner(BOOM), poses, plants)
    first_open = _events_between(whole, 0, 99, "open")[0]
    cut = int(np.searchsorted(poses.t_s, first_open.t_s)) + 3  # the pulse is on the ground
    pl = SprayPlanner(BOOM)
    run_planner(pl, poses, plants, frames=range(cut))
    assert pl.valve_open(first_open.nozzle)
    assert pl.abort(poses.t_s[cut - 1]) == (1,)
    assert not pl.valve_open(first_open.nozzle)


# ------------------------------------------------------------------------------ every-detection baseline
def test_every_detection_mode_sprays_again_after_reversal() -> None:
    plants = row_plants(-0.3, 3.0, seed=4)
    poses = speed_profile([(2.6, 0.4), (0.0, 1.0), (-3.0, 0.4)])
    asked: list[int] = []
    naive = run_planner(SprayPlanner(BOOM, treat_once=False), poses, plants,
                        treated=lambda pid: asked.append(pid) or True)
    once = run_planner(SprayPlanner(BOOM), poses, plants)
    ev_naive, ev_once = evaluate(naive, poses, plants, BOOM), evaluate(once, poses, plants, BOOM)
    assert asked == []  # the baseline does not ask the ledger
    assert ev_once.double_sprayed == 0
    assert ev_naive.double_sprayed >= 0.8 * ev_naive.eligible
    assert ev_naive.chemical_ml > 1.7 * ev_once.chemical_ml
