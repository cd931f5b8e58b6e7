"""Valve timing: the planner's commands through a simulated driver with latency and jitter, scored on the
times the valves really switched.

The planner sends each command early by the boom's configured latency. When the valves' true latency is
the configured one, the spray lands where it was planned; when it is longer by ``Δt``, every pulse lands
``Δt × speed`` late. A disc stays covered while that shift is less than a footprint length plus the planning
margin (each ground point is under the spray for a footprint length); beyond it the near side of every
plant goes bare and the evaluation must show it.
"""

from __future__ import annotations

import pytest

from rowsight.act.drivers import SafeValveBank
from rowsight.act.drivers.simulated import SimulatedDriver
from rowsight.act.spray import SprayPlanner, default_boom
from rowsight.eval.spray import SprayEval, evaluate_spray_arrays, intervals_from_events
from tests.act.test_spray_harness import CAMERA_FOOTPRINT_M, evaluate, row_plants, run_planner, speed_profile

BOOM = default_boom()
TOLERANCE_M = BOOM.nozzles[0].footprint_length_m + SprayPlanner(BOOM).config.margin_m


def _score(speed_mps: float, extra_latency_s: float, jitter_s: float, back_and_forth: bool = False,
           seed: int = 0) -> tuple[SprayEval, SprayEval]:
    """Plan a run with a perfect tracker, send the commands through a simulated driver whose latencies are
    the boom's plus *extra_latency_s*; returns the evaluation on the intended and on the actual times."""
    if back_and_forth:
        poses = speed_profile([(2.6, speed_mps), (0.0, 1.0), (-3.0, speed_mps)])
        plants = row_plants(-0.3, 3.0, seed=4)
    else:
        poses = speed_profile([(2.8, speed_mps)])
        plants = row_plants(0.0, 1.5, seed=2)
    run = run_planner(SprayPlanner(BOOM), poses, plants)
    driver = SimulatedDriver(nozzles=BOOM.indices, open_latency_s=BOOM.valve_open_latency_s + extra_latency_s,
                             close_latency_s=BOOM.valve_close_latency_s + extra_latency_s, jitter_s=jitter_s,
                             seed=seed)
    results = SafeValveBank(driver).apply(run.events)
    assert all(r.ok for r in results)
    rows = [(s.t_s, 0, s.nozzle, -1, "open" if s.open else "close") for s in driver.switches]
    actual = intervals_from_events(rows, float(poses.t_s[-1]))
    return evaluate(run, poses, plants, BOOM), evaluate_spray_arrays(
        poses, plants, actual, BOOM, camera_footprint_m=CAMERA_FOOTPRINT_M, valve_times="actual")

@pytest.mark.parametrize(("back_and_forth", "jitter_s", "seed"), [(False, 0.0, 0), (True, 0.0, 0),
                                                                  (False, 0.01, 1), (True, 0.01, 2)])
def test_valves_with_the_configured_latency_spray_as_planned(back_and_forth: bool, jitter_s: float,
                                                             seed: int) -> None:
    intended, actual = _score(0.45, 0.0, jitter_s, back_and_forth, seed)
    assert actual.eligible == intended.eligible >= 10
    assert actual.covered_95_fraction == 1.0 and min(p.coverage for p in actual.plants if p.eligible) >= 0.95
    assert actual.double_sprayed == 0 and actual.sprays_missing == 0
    if jitter_s == 0.0:
        a, b = actual.as_dict(per_plant=False), intended.as_dict(per_plant=False)
        assert (a.pop("valve_times"), b.pop("valve_times")) == ("actual", "intended")
        assert a == pytest.approx(b)  # the valves switched exactly when planned


@pytest.mark.parametrize(("speed_mps", "extra_latency_s"), [
    (0.45, 0.1),  # 4.5 cm late: within a footprint length + margin (6 cm), still covered (for less time)
    (0.45, 0.2),  # 9 cm late
    (0.8, 0.1),  # 8 cm late
])
def test_a_latency_the_planner_does_not_know_shows_as_lost_coverage(speed_mps: float,
                                                                     extra_latency_s: float) -> None:
    intended, actual = _score(speed_mps, extra_latency_s, 0.0)
    assert intended.covered_95_fraction == 1.0  # as planned, every eligible plant is covered
    shift_m = extra_latency_s * speed_mps
    if shift_m < 0.8 * TOLERANCE_M:
        assert actual.covered_95_fraction == 1.0
    else:
        assert shift_m > 1.2 * TOLERANCE_M  # the table keeps clear of the edge
        assert actual.covered_95_fraction <= 0.5
        assert actual.mean_coverage < intended.mean_coverage - 0.05
