"""MetricPlantMap: one id per plant across stops from metric observations."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.track.metric_map import MetricPlantMap


def _obs(xy, r=0.1, sd=0.005, cls=0):
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    n = len(xy)
    return xy, np.full(n, r), np.full(n, sd), np.full(n, sd), np.full(n, cls)


def test_same_plants_keep_their_ids_across_stops() -> None:
    m = MetricPlantMap()
    first = m.update(*_obs([[0.0, 0.0], [0.4, 0.0]]))
    second = m.update(*_obs([[0.41, 0.005], [0.01, -0.004], [0.8, 0.0]]))
    assert first.tolist() == [1, 2]
    assert second.tolist() == [2, 1, 3]
    assert len(m) == 3


@pytest.mark.parametrize(("shift_m", "same"), [(0.02, True), (0.049, True), (0.06, False), (0.3, False)])
def test_gate_is_half_the_smaller_radius(shift_m: float, same: bool) -> None:
    m = MetricPlantMap(gate_radius_fraction=0.5, min_gate_m=0.01)
    m.update(*_obs([[0.0, 0.0]], r=0.1))
    ids = m.update(*_obs([[shift_m, 0.0]], r=0.1))
    assert bool(ids[0] == 1) is same


def test_estimates_are_inverse_variance_means_and_votes_decide_the_class() -> None:
    m = MetricPlantMap()
    m.update(np.array([[0.0, 0.0]]), [0.10], [0.01], [0.01], [2])
    m.update(np.array([[0.01, 0.0]]), [0.12], [0.005], [0.005], [3])  # 4x the weight
    assert m.xy_field_m[0, 0] == pytest.approx(0.008)
    assert m.radius_m[0] == pytest.approx(0.116)
    assert m.centre_sd_m(1) == pytest.approx(1 / np.sqrt(1 / 0.01**2 + 1 / 0.005**2))
    m.update(np.array([[0.01, 0.0]]), [0.12], [0.005], [0.005], [3])
    assert m.class_of(1) == 3  # two votes for 3, one for 2


def test_zero_weight_observation_gets_an_id_but_moves_nothing() -> None:
    m = MetricPlantMap()
    m.update(*_obs([[0.0, 0.0]]))
    ids = m.update(*_obs([[0.03, 0.0]]), weights=[0.0])
    assert ids.tolist() == [1]
    assert m.xy_field_m[0].tolist() == [0.0, 0.0]


def test_state_round_trip_keeps_ids_and_counter() -> None:
    m = MetricPlantMap()
    m.update(*_obs([[0.0, 0.0], [0.5, 0.0]]))
    m2 = MetricPlantMap.from_state(m.state())
    assert m2.update(*_obs([[0.5, 0.0], [1.0, 0.0]])).tolist() == [2, 3]


@pytest.mark.parametrize("state", [{}, {"version": 99}, {"version": 1, "ids": [1]}, [1, 2]])
def test_bad_state_is_refused(state: object) -> None:
    with pytest.raises(InputError):
        MetricPlantMap.from_state(state)  # type: ignore[arg-type]


def test_separate_maps_count_ids_separately() -> None:
    a, b = MetricPlantMap(), MetricPlantMap()
    a.update(*_obs([[0.0, 0.0]]))
    assert b.update(*_obs([[5.0, 0.0]])).tolist() == [1]
