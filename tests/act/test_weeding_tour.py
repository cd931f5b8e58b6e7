"""Tours: the heuristic matches the exact optimum on small cases and beats the paper's order; deterministic."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.act.weeding import GantryConfig, compare_strategies, make_tour, plan_picks
from rowsight.act.weeding.tour import EXACT_MAX_WEEDS, TravelCosts, exact_tour, optimised_tour, tour_cost
from rowsight.core.errors import InputError
from tests.act.test_weeding_builders import free_weeds_layout, make_plants


def _random_costs(seed: int, n: int, m: int = 3) -> TravelCosts:
    """Distances between random points, the way back from a bin 0–30 % dearer (asymmetric)."""
    rng = np.random.default_rng(seed)
    w, b, h = rng.uniform(0, 1, (n, 2)), rng.uniform(0, 1, (m, 2)), rng.uniform(0, 1, 2)
    d = np.linalg.norm(w[:, None] - b[None], axis=2)
    back = d.T * rng.uniform(1.0, 1.3, (m, n))
    return TravelCosts(np.linalg.norm(w - h, axis=1), d, back, np.linalg.norm(b - h, axis=1))


@pytest.mark.parametrize("seed", range(20))
def test_the_heuristic_finds_the_exact_optimum_on_small_tours(seed):
    costs = _random_costs(seed, n=3 + seed % 6)
    heur, exact = optimised_tour(costs), exact_tour(costs)
    assert sorted(exact.order) == list(range(costs.n))
    assert exact.travel_s == pytest.approx(tour_cost(costs, exact.order, exact.bins))
    assert heur.travel_s == pytest.approx(exact.travel_s, rel=1e-9, abs=1e-9)


def test_exact_is_exhaustive_for_tiny_tours():
    from itertools import permutations

    costs = _random_costs(7, n=5)
    pair, _ = costs.pair()
    end, _ = costs.end()
    brute = min(costs.start[p[0]] + sum(pair[p[k], p[k + 1]] for k in range(4)) + end[p[-1]]
                for p in permutations(range(5)))
    assert exact_tour(costs).travel_s == pytest.approx(brute)


@pytest.mark.parametrize("bins", ["back", "side"])
@pytest.mark.parametrize("seed", range(4))
def test_optimised_beats_nearest_and_the_papers_order_on_gantry_layouts(bins, seed):
    plans = compare_strategies(free_weeds_layout(seed), GantryConfig(bins=bins),
                               ("paper", "nearest", "optimised", "exact"))
    assert len({len(p.targets) for p in plans.values()}) == 1 and len(plans["paper"].targets) == 10
    assert plans["optimised"].estimated_s <= plans["paper"].estimated_s + 1e-9
    assert plans["optimised"].estimated_s <= plans["nearest"].estimated_s + 1e-9
    assert plans["optimised"].estimated_s == pytest.approx(plans["exact"].estimated_s, rel=1e-9)
    assert plans["optimised"].fixed_s == pytest.approx(plans["paper"].fixed_s)  # only travel depends on order


def test_side_bins_are_faster_than_back_bins():
    back = plan_picks(free_weeds_layout(0), GantryConfig(bins="back"))
    side = plan_picks(free_weeds_layout(0), GantryConfig(bins="side"))
    assert side.estimated_s < back.estimated_s


def test_tours_are_deterministic_and_the_papers_order_is_detection_order():
    p = free_weeds_layout(3)
    a, b = plan_picks(p, strategy="optimised"), plan_picks(p, strategy="optimised")
    assert [t.plant_id for t in a.targets] == [t.plant_id for t in b.targets] and a.bins == b.bins
    paper = plan_picks(p, strategy="paper")
    assert [t.plant_id for t in paper.targets] == sorted(t.plant_id for t in paper.targets)


def test_unknown_strategy_and_too_many_for_exact():
    with pytest.raises(InputError, match="paper, nearest, optimised, exact"):
        plan_picks(make_plants([]), strategy="fastest")
    with pytest.raises(InputError, match="at most"):
        exact_tour(_random_costs(0, EXACT_MAX_WEEDS + 1))
    assert make_tour(_random_costs(0, 0), "optimised").order == ()
