"""Gated Hungarian assignment: gating, edge cases, and optimality against brute force."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from rowsight.core.assignment import Assignment, assign


def pairs(a: Assignment) -> set[tuple[int, int]]:
    return {(int(r), int(c)) for r, c in a.matches}


@pytest.mark.parametrize(
    "cost, gate, expected",
    [
        ([[0.1, 0.9], [0.8, 0.2]], 1.0, {(0, 0), (1, 1)}),
        ([[0.1, 0.9], [0.8, 0.2]], 0.15, {(0, 0)}),
        ([[np.inf, 0.5]], 1.0, {(0, 1)}),
        ([[np.nan, 0.5], [0.2, np.nan]], 1.0, {(0, 1), (1, 0)}),
        ([[np.inf, np.inf]], 1.0, set()),
        ([[2.0, 3.0], [4.0, 5.0]], 1.0, set()),  # all gated
        ([[0.5], [0.4], [0.6]], 1.0, {(1, 0)}),  # more rows than columns
        ([[0.5, 0.4, 0.6]], 1.0, {(0, 1)}),  # more columns than rows
        ([[1.0]], 1.0, {(0, 0)}),  # a cost equal to the gate is allowed
        ([[-0.7, -0.1], [-0.6, np.inf]], -0.3, {(0, 0)}),  # negative costs (e.g. -IoU) gated at -0.3
        ([[0.1, 5.0], [5.0, 5.0]], np.inf, {(0, 0), (1, 1)}),  # no gate
    ],
)
def test_assign_table(cost, gate, expected):
    c = np.asarray(cost, dtype=float)
    a = assign(c, max_cost=gate)
    assert pairs(a) == expected
    n, m = c.shape
    assert sorted(a.rows.tolist() + a.unmatched_rows.tolist()) == list(range(n))
    assert sorted(a.cols.tolist() + a.unmatched_cols.tolist()) == list(range(m))


@pytest.mark.parametrize("shape", [(0, 0), (0, 3), (4, 0)])
def test_empty_matrices(shape):
    a = assign(np.zeros(shape), max_cost=1.0)
    assert len(a) == 0
    assert a.matches.shape == (0, 2)
    assert a.unmatched_rows.tolist() == list(range(shape[0]))
    assert a.unmatched_cols.tolist() == list(range(shape[1]))


def test_a_cheap_pair_is_not_broken_up_for_two_dearer_ones():
    # Row 0 fits column 0 well; pairing (0, 1) and (1, 0) would match more but cost more than leaving
    # row 1 free at the gate.
    a = assign(np.array([[0.0, 0.9], [0.9, np.inf]]), max_cost=1.0)
    assert pairs(a) == {(0, 0)}


def test_gate_is_never_leaked_even_when_it_would_lower_the_total():
    a = assign(np.array([[0.0, 5.0], [0.1, 100.0]]), max_cost=1.0)
    assert pairs(a) == {(0, 0)}
    assert a.unmatched_rows.tolist() == [1]


def test_result_is_read_only_and_sorted():
    a = assign(np.array([[0.9, 0.1], [0.1, 0.9]]), max_cost=1.0)
    assert a.rows.tolist() == [0, 1]
    with pytest.raises(ValueError):
        a.matches[0, 0] = 5


def test_rejects_non_matrix():
    with pytest.raises(ValueError):
        assign(np.zeros(3), max_cost=1.0)


def brute_force(cost: np.ndarray, gate: float) -> float:
    """Least ``sum(matched) + gate * unmatched rows`` over all partial matchings."""
    n, m = cost.shape
    best = gate * n
    for k in range(1, min(n, m) + 1):
        for rows in itertools.combinations(range(n), k):
            for cols in itertools.permutations(range(m), k):
                c = cost[list(rows), list(cols)]
                if np.all(c <= gate):
                    best = min(best, float(c.sum()) + gate * (n - k))
    return best


@pytest.mark.parametrize("seed", range(20))
def test_optimal_against_brute_force(seed):
    rng = np.random.default_rng(seed)
    n, m = rng.integers(1, 4, size=2)
    cost = rng.uniform(-1.0, 1.0, (n, m))
    cost[rng.random((n, m)) < 0.2] = np.inf
    gate = float(rng.uniform(-0.5, 0.8))
    a = assign(cost, max_cost=gate)
    assert np.all(cost[a.rows, a.cols] <= gate)
    total = float(cost[a.rows, a.cols].sum()) + gate * len(a.unmatched_rows)
    assert total == pytest.approx(brute_force(cost, gate), abs=1e-9)
