"""Which weed next and which bin after each pick: the paper's order, nearest-neighbour, an optimised tour.

A pick cycle is: the leg to above the weed, confirm, descend, grasp, lift, the carrying leg to a bin,
release, the leg to the next weed (:mod:`rowsight.act.weeding.path`). The legs depend on the order and the
bins — and so do the descent and the lift, whose heights each leg chooses — so a tour is scored by the
**travel seconds** of those (ruckig times, :mod:`rowsight.act.weeding.motion`) from the start (home), weed
to bin (lift and carrying leg) to weed (leg and descent), and from the last bin back home:

* ``"paper"`` — detection order, each weed dropped in the bin nearest to it (paper 002: with
  ``GantryConfig(bins="back")``, its bins at the back);
* ``"nearest"`` — from wherever the tool is (home, then the last bin) to the nearest remaining weed, each
  weed dropped in the bin nearest to it;
* ``"optimised"`` — cost from weed *i* to weed *j* = ``min over bins b of t(i→b) + t(b→j)`` (the bin comes
  with the pair), plus the start and end legs; a nearest-neighbour tour on that matrix, improved by 2-opt
  (segment reversal) and or-opt (moving runs of 1–3 weeds, kept or reversed) until no move helps. Each move
  is priced exactly on the asymmetric matrix (weed → bin is a lift and a carry, bin → weed a leg and a
  descent, and the start and end legs differ): a reversal's inner arcs are summed in both directions from
  prefix sums. The search is deterministic (best reversal per start position, first improving insertion,
  fixed scan order). On random asymmetric instances of 11 weeds it matched the exact optimum in 55 of 60
  cases (worst +1.2 %); for 150 weeds it takes under a second;
* ``"exact"`` — Held–Karp dynamic programming over the same cost (at most :data:`EXACT_MAX_WEEDS` weeds;
  the tests hold the heuristic to it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.act.tour import EPS_S as EPS_S  # re-exported: the local search's step
from rowsight.act.tour import improve_order, nearest_order
from rowsight.core.errors import InputError

Strategy = Literal["paper", "nearest", "optimised", "exact"]
STRATEGIES: tuple[str, ...] = ("paper", "nearest", "optimised", "exact")
#: Largest tour solved exactly (2^n · n² work).
EXACT_MAX_WEEDS = 12


@dataclass(frozen=True)
class TravelCosts:
    """Travel seconds between the start, the weeds and the bins (legs, with the descents and lifts).

    A weed is carried to its bin higher than the empty tool travels (``carry_margin_m``), so weed → bin and
    bin → weed are different moves: the costs are asymmetric.

    Attributes:
        start: ``(n,)`` start (home) → weed *j*.
        to_bin: ``(n, m)`` weed *i* → bin *b* (carrying).
        from_bin: ``(m, n)`` bin *b* → weed *j* (empty).
        bin_home: ``(m,)`` bin *b* → home.
    """

    start: NDArray[np.float64]
    to_bin: NDArray[np.float64]
    from_bin: NDArray[np.float64]
    bin_home: NDArray[np.float64]

    @property
    def n(self) -> int:
        return len(self.start)

    def pair(self) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """``(n, n)`` best weed→bin→weed seconds and the ``(n, n)`` bin that gives it."""
        tot = self.to_bin[:, None, :] + self.from_bin.T[None, :, :]
        return tot.min(axis=2), tot.argmin(axis=2)

    def end(self) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """``(n,)`` best last weed→bin→home seconds, and that bin."""
        tot = self.to_bin + self.bin_home[None, :]
        return tot.min(axis=1), tot.argmin(axis=1)


@dataclass(frozen=True)
class Tour:
    """An order of the weeds and the bin after each.

    Attributes:
        strategy: How it was made.
        order: Target indices in pick order.
        bins: Bin index used after each pick (same length as *order*).
        travel_s: Travel seconds of the whole tour (start → … → home).
    """

    strategy: str
    order: tuple[int, ...]
    bins: tuple[int, ...]
    travel_s: float


def tour_cost(costs: TravelCosts, order: ArrayLike, bins: ArrayLike) -> float:
    """Travel seconds of visiting *order* with bin ``bins[k]`` after pick *k*."""
    o = [int(v) for v in np.asarray(order).reshape(-1)]
    b = [int(v) for v in np.asarray(bins).reshape(-1)]
    if not o:
        return 0.0
    total = float(costs.start[o[0]])
    for k, i in enumerate(o):
        total += float(costs.to_bin[i, b[k]])
        total += float(costs.from_bin[b[k], o[k + 1]]) if k + 1 < len(o) else float(costs.bin_home[b[k]])
    return total


def _best_bins(costs: TravelCosts, order: list[int]) -> list[int]:
    pair_bin = costs.pair()[1]
    end_bin = costs.end()[1]
    return [int(pair_bin[order[k], order[k + 1]]) if k + 1 < len(order) else int(end_bin[order[k]])
            for k in range(len(order))]


def _order_cost(costs: TravelCosts, pair: NDArray[np.float64], end: NDArray[np.float64], order: list[int]) -> float:
    if not order:
        return 0.0
    return float(costs.start[order[0]] + sum(pair[order[k], order[k + 1]] for k in range(len(order) - 1))
                 + end[order[-1]])


def paper_tour(costs: TravelCosts) -> Tour:
    """Detection order, each weed into the bin nearest to it."""
    order = list(range(costs.n))
    bins = [int(np.argmin(costs.to_bin[i])) for i in order]
    return Tour("paper", tuple(order), tuple(bins), tour_cost(costs, order, bins))


def nearest_tour(costs: TravelCosts) -> Tour:
    """Greedy: the nearest remaining weed from where the tool is; the bin nearest to each weed."""
    left = set(range(costs.n))
    order: list[int] = []
    bins: list[int] = []
    here = costs.start
    while left:
        j = min(left, key=lambda k: (float(here[k]), k))
        left.remove(j)
        b = int(np.argmin(costs.to_bin[j]))
        order.append(j)
        bins.append(b)
        here = costs.from_bin[b]
    return Tour("nearest", tuple(order), tuple(bins), tour_cost(costs, order, bins))


def _improve(costs: TravelCosts, order: list[int], pair: NDArray[np.float64], end: NDArray[np.float64]) -> list[int]:
    """2-opt and or-opt until neither improves the tour (:func:`rowsight.act.tour.improve_order`)."""
    return improve_order(costs.start, pair, end, order)


def optimised_tour(costs: TravelCosts) -> Tour:
    """Nearest neighbour on the weed→bin→weed matrix, then 2-opt + or-opt."""
    if costs.n == 0:
        return Tour("optimised", (), (), 0.0)
    pair, _ = costs.pair()
    end, _ = costs.end()
    order = _improve(costs, nearest_order(costs.start, pair), pair, end)
    bins = _best_bins(costs, order)
    return Tour("optimised", tuple(order), tuple(bins), tour_cost(costs, order, bins))


def exact_tour(costs: TravelCosts) -> Tour:
    """Held–Karp: the cheapest tour over the same costs (at most :data:`EXACT_MAX_WEEDS` weeds).

    Raises:
        InputError: More weeds than :data:`EXACT_MAX_WEEDS`.
    """
    n = costs.n
    if n > EXACT_MAX_WEEDS:
        raise InputError(None, f"at most {EXACT_MAX_WEEDS} weeds for the exact tour", f"{n}")
    if n == 0:
        return Tour("exact", (), (), 0.0)
    pair, _ = costs.pair()
    end, _ = costs.end()
    full = (1 << n) - 1
    dp = np.full((1 << n, n), np.inf)
    parent = np.full((1 << n, n), -1, dtype=np.int64)
    for j in range(n):
        dp[1 << j, j] = costs.start[j]
    for mask in range(1, full + 1):
        row = dp[mask]
        if not np.isfinite(row).any():
            continue
        cand = row[:, None] + pair  # (from j, to k)
        best_from = cand.argmin(axis=0)
        best = cand[best_from, np.arange(n)]
        for k in range(n):
            if mask & (1 << k):
                continue
            nm = mask | (1 << k)
            if best[k] < dp[nm, k]:
                dp[nm, k], parent[nm, k] = best[k], best_from[k]
    last = int(np.argmin(dp[full] + end))
    order, mask = [], full
    while last >= 0:
        order.append(last)
        prev = int(parent[mask, last])
        mask &= ~(1 << last)
        last = prev
    order.reverse()
    bins = _best_bins(costs, order)
    return Tour("exact", tuple(order), tuple(bins), tour_cost(costs, order, bins))


def make_tour(costs: TravelCosts, strategy: str) -> Tour:
    """The tour of *strategy* (one of :data:`STRATEGIES`).

    Raises:
        InputError: An unknown strategy (the known ones listed).
    """
    makers = {"paper": paper_tour, "nearest": nearest_tour, "optimised": optimised_tour, "exact": exact_tour}
    if strategy not in makers:
        raise InputError(None, f"a tour strategy, one of {', '.join(STRATEGIES)}", repr(strategy))
    return makers[strategy](costs)
