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

from rowsight.core.errors import InputError

Strategy = Literal["paper", "nearest", "optimised", "exact"]
STRATEGIES: tuple[str, ...] = ("paper", "nearest", "optimised", "exact")
#: Largest tour solved exactly (2^n · n² work).
EXACT_MAX_WEEDS = 12
#: Improvements smaller than this (seconds) are not taken (ends the local search).
EPS_S = 1e-9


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


def _depot_matrix(costs: TravelCosts, pair: NDArray[np.float64], end: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(n+1, n+1)`` arc costs with node *n* the depot (start → weed, weed → bin → home)."""
    n = costs.n
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = pair
    m[n, :n] = costs.start
    m[:n, n] = end
    return m


def _two_opt(m: NDArray[np.float64], path: list[int]) -> bool:
    """One first-improvement scan of segment reversals of *path* (depot at both ends); True if it improved."""
    improved = False
    n = len(path) - 2
    i = 1
    while i < n:
        fwd = np.concatenate([[0.0], np.cumsum(m[path[:-1], path[1:]])])
        bwd = np.concatenate([[0.0], np.cumsum(m[path[1:], path[:-1]])])
        best_j, best = -1, -EPS_S
        a, b = path[i - 1], path[i]
        for j in range(i + 1, n + 1):
            c, d = path[j], path[j + 1]
            delta = (m[a, c] + (bwd[j] - bwd[i]) + m[b, d]) - (m[a, b] + (fwd[j] - fwd[i]) + m[c, d])
            if delta < best:
                best_j, best = j, delta
        if best_j > 0:
            path[i:best_j + 1] = path[i:best_j + 1][::-1]
            improved = True
        i += 1
    return improved


def _or_opt(m: NDArray[np.float64], path: list[int]) -> bool:
    """One scan moving runs of 1–3 weeds elsewhere (kept or reversed); True if it improved."""
    improved = False
    for length in (1, 2, 3):
        i = 1
        while i + length - 1 <= len(path) - 2:
            run = path[i:i + length]
            p, q = path[i - 1], path[i + length]
            inner = sum(m[run[k], run[k + 1]] for k in range(length - 1))
            inner_rev = sum(m[run[k + 1], run[k]] for k in range(length - 1))
            gain = m[p, run[0]] + inner + m[run[-1], q] - m[p, q]
            rest = path[:i] + path[i + length:]
            best, where, rev = -EPS_S, -1, False
            for k in range(len(rest) - 1):
                if k == i - 1:
                    continue
                u, v = rest[k], rest[k + 1]
                fwd = m[u, run[0]] + inner + m[run[-1], v] - m[u, v] - gain
                back = m[u, run[-1]] + inner_rev + m[run[0], v] - m[u, v] - gain
                for delta, r in ((fwd, False), (back, True)):
                    if delta < best:
                        best, where, rev = delta, k, r
            if where >= 0:
                seg = run[::-1] if rev else run
                path[:] = rest[:where + 1] + seg + rest[where + 1:]
                improved = True
            i += 1
    return improved


def _improve(costs: TravelCosts, order: list[int], pair: NDArray[np.float64], end: NDArray[np.float64]) -> list[int]:
    """2-opt and or-opt until neither improves the tour (each move's change is computed in O(1) from prefix
    sums of the arcs, both directions, so it is exact on an asymmetric matrix)."""
    m = _depot_matrix(costs, pair, end)
    depot = costs.n
    path = [depot, *order, depot]
    for _ in range(10 * costs.n + 10):  # each round strictly improves: a bound, never reached in practice
        if not (_two_opt(m, path) | _or_opt(m, path)):
            break
    return path[1:-1]


def optimised_tour(costs: TravelCosts) -> Tour:
    """Nearest neighbour on the weed→bin→weed matrix, then 2-opt + or-opt."""
    if costs.n == 0:
        return Tour("optimised", (), (), 0.0)
    pair, _ = costs.pair()
    end, _ = costs.end()
    left = set(range(costs.n))
    j = min(left, key=lambda k: (float(costs.start[k]), k))
    order = [j]
    left.remove(j)
    while left:
        j = min(left, key=lambda k: (float(pair[order[-1], k]), k))
        order.append(j)
        left.remove(j)
    order = _improve(costs, order, pair, end)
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
