import numpy as np
import pytest

from rowsight.core.assignment import assign
from rowsight.core.boxes import box_iou, touches_border, xywh_to_xyxy, xyxy_to_xywh


@pytest.mark.parametrize(
    "cost, gate, pairs",
    [
        ([[0.1, 0.9], [0.8, 0.2]], 1.0, {(0, 0), (1, 1)}),
        ([[0.1, 0.9], [0.8, 0.2]], 0.15, {(0, 0)}),
        ([[np.inf, 0.5]], 1.0, {(0, 1)}),
        ([[np.inf, np.inf]], 1.0, set()),
        (np.zeros((0, 3)), 1.0, set()),
        ([[0.5], [0.4], [0.6]], 1.0, {(1, 0)}),
    ],
)
def test_assign(cost, gate, pairs):
    a = assign(np.asarray(cost, dtype=float), max_cost=gate)
    assert set(zip(a.rows.tolist(), a.cols.tolist(), strict=True)) == pairs
    n, m = np.asarray(cost).shape
    assert len(a.rows) + len(a.unmatched_rows) == n
    assert len(a.cols) + len(a.unmatched_cols) == m


def test_gate_is_respected_even_when_solver_prefers_it():
    # the global optimum pairs (0,1),(1,0) with a gated cost; gating must not leak
    cost = np.array([[0.0, 5.0], [0.1, 100.0]])
    a = assign(cost, max_cost=1.0)
    assert all(cost[r, c] <= 1.0 for r, c in zip(a.rows, a.cols, strict=True))


def test_box_iou_values():
    a = np.array([[0, 0, 10, 10]])
    b = np.array([[0, 0, 10, 10], [5, 0, 15, 10], [20, 20, 30, 30]])
    np.testing.assert_allclose(box_iou(a, b), [[1.0, 50 / 150, 0.0]])
    assert box_iou(np.zeros((0, 4)), b).shape == (0, 3)


def test_box_conversions_and_border():
    xywh = np.array([[1, 2, 3, 4]])
    np.testing.assert_allclose(xyxy_to_xywh(xywh_to_xyxy(xywh)), xywh)
    assert touches_border([[0, 10, 5, 20], [10, 10, 20, 20]], 100, 100).tolist() == [True, False]
