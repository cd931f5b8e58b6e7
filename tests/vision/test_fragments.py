"""Adaptive fragment merging (paper 002): nearest neighbour, distance scaled by the larger fragment."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.vision.fragments import MergeParams, box_gaps, merge_fragments


def box(x: float, y: float, size: float) -> list[float]:
    return [x, y, x + size, y + size]


def test_box_gaps() -> None:
    a = [box(0, 0, 10)]
    b = [box(15, 0, 10), box(5, 5, 10), box(13, 14, 5)]
    np.testing.assert_allclose(box_gaps(a, b), [[5.0, 0.0, 5.0]])


@pytest.mark.parametrize(
    ("gap", "merged"),
    [(0.0, True), (10.0, True), (30.0, False), (200.0, False)],
)
def test_close_fragments_merge_far_ones_do_not(gap: float, merged: bool) -> None:
    # a 40×40 plant (area 1600, equivalent diameter ≈ 45 px) and a 5×5 leaf *gap* px to its right;
    # allowed gap = 0.5 · 45 ≈ 22.6 px
    boxes = [box(0, 0, 40), box(40 + gap, 10, 5)]
    groups = merge_fragments(boxes, [1600, 25], MergeParams(distance_frac=0.5))
    assert (len(set(groups.tolist())) == 1) is merged


def test_distance_scales_with_the_larger_fragment() -> None:
    leaf = 25.0
    gap = 15.0
    small_plant = merge_fragments([box(0, 0, 20), box(20 + gap, 0, 5)], [400, leaf], MergeParams(0.5))
    big_plant = merge_fragments([box(0, 0, 60), box(60 + gap, 0, 5)], [3600, leaf], MergeParams(0.5))
    assert small_plant.tolist() == [0, 1]  # 0.5 · 22.6 px < 15 px
    assert big_plant.tolist() == [0, 0]  # 0.5 · 67.7 px > 15 px


def test_area_ratio_keeps_similar_neighbours_apart() -> None:
    boxes = [box(0, 0, 40), box(45, 0, 38)]
    areas = [1600, 1444]
    assert merge_fragments(boxes, areas, MergeParams(0.5, area_ratio=1.0)).tolist() == [0, 0]
    assert merge_fragments(boxes, areas, MergeParams(0.5, area_ratio=0.5)).tolist() == [0, 1]


def test_max_distance_caps_the_gap() -> None:
    boxes = [box(0, 0, 100), box(120, 0, 5)]
    assert merge_fragments(boxes, [10_000, 25], MergeParams(0.5)).tolist() == [0, 0]
    assert merge_fragments(boxes, [10_000, 25], MergeParams(0.5, max_distance_px=10)).tolist() == [0, 1]


def test_chains_and_repeated_passes() -> None:
    # leaf c is nearest to leaf b, b to the plant a: all three end up in one plant
    boxes = [box(0, 0, 40), box(45, 0, 6), box(54, 0, 4)]
    groups = merge_fragments(boxes, [1600, 36, 16], MergeParams(0.25))
    assert groups.tolist() == [0, 0, 0]


def test_two_plants_each_gather_their_own_leaves() -> None:
    boxes = [box(0, 0, 40), box(42, 5, 5), box(300, 0, 40), box(290, 5, 5)]
    groups = merge_fragments(boxes, [1600, 25, 1600, 25], MergeParams(0.25))
    assert groups.tolist() == [0, 0, 1, 1]


def test_disabled_empty_and_single() -> None:
    boxes = [box(0, 0, 40), box(41, 0, 5)]
    assert merge_fragments(boxes, [1600, 25], MergeParams(0.0)).tolist() == [0, 1]
    assert merge_fragments(np.zeros((0, 4)), [], MergeParams()).tolist() == []
    assert merge_fragments([box(0, 0, 3)], [9], MergeParams()).tolist() == [0]


def test_deterministic_and_order_independent_grouping(rng: np.random.Generator) -> None:
    xy = rng.uniform(0, 500, (60, 2))
    sizes = rng.uniform(3, 40, 60)
    boxes = np.column_stack([xy, xy + sizes[:, None]])
    areas = sizes**2
    g1 = merge_fragments(boxes, areas, MergeParams(0.3))
    g2 = merge_fragments(boxes, areas, MergeParams(0.3))
    np.testing.assert_array_equal(g1, g2)
    perm = rng.permutation(60)
    gp = merge_fragments(boxes[perm], areas[perm], MergeParams(0.3))
    # the same partition, whatever the input order

    def partition(g: np.ndarray) -> set[frozenset[int]]:
        return {frozenset(np.flatnonzero(g == k).tolist()) for k in set(g.tolist())}

    # the same partition whatever the input order (position i of the permuted input is fragment perm[i])
    assert {frozenset(perm[list(part)].tolist()) for part in partition(gp)} == partition(g1)
    assert g1.min() == 0 and set(g1.tolist()) == set(range(g1.max() + 1))


@pytest.mark.parametrize(
    "kw", [{"distance_frac": -1.0}, {"area_ratio": 0.0}, {"area_ratio": 1.5}, {"max_distance_px": -1}]
)
def test_params_validation(kw: dict[str, float]) -> None:
    with pytest.raises(InputError):
        MergeParams(**kw)


def test_mismatched_areas() -> None:
    with pytest.raises(InputError):
        merge_fragments([box(0, 0, 1)], [1, 2])
