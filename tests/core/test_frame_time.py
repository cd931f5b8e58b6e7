"""Frame times in whole nanoseconds: a folder's frames and a bag's stamps of the same rate agree to the last bit."""

from __future__ import annotations

import pytest

from rowsight.core.frame import frame_time_s

T0_NS = 1_700_000_000_123_456_789  # a ROS clock reading


@pytest.mark.parametrize("rate_hz", [30.0, 25.0, 29.97, 15.0, 7.0, 60.0, 1000.0])
def test_folder_and_bag_times_are_the_same_floats(rate_hz: float) -> None:
    for index in (0, 1, 2, 3, 29, 30, 1001, 107_999, 1_000_000):
        bag_ns = T0_NS + round(index * 1e9 / rate_hz)  # how a recorder at that rate stamps frame *index*
        assert frame_time_s(index, rate_hz) == (bag_ns - T0_NS) / 1e9


@pytest.mark.parametrize(("index", "rate_hz", "t_s"), [(0, 30.0, 0.0), (1, 30.0, 0.033333333), (3, 30.0, 0.1),
                                                       (2, 25.0, 0.08), (10, 29.97, 0.333667)])
def test_frame_times_are_index_over_rate_to_the_nanosecond(index: int, rate_hz: float, t_s: float) -> None:
    assert frame_time_s(index, rate_hz) == pytest.approx(t_s, abs=1e-9)
    assert abs(frame_time_s(index, rate_hz) - index / rate_hz) <= 0.5e-9
