"""Touching plants split by distance transform, peaks, watershed and the neck test (vision/instances.py)."""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.vision.instances import component_depths, distance_to_soil, instance_parents, split_touching
from rowsight.vision.morphology import connected_components

Centre = tuple[float, float]
#: The parameters of every table row: plants at least 6 px deep, centres at least 10 px apart, and a neck at
#: most 0.7 of the thinner part.
PARAMS = {"min_distance_px": 10.0, "min_peak_px": 6.0, "neck_ratio": 0.7}


def discs(*specs: tuple[float, float, float], h: int = 140, w: int = 260) -> np.ndarray:
    """``(h, w)`` bool mask of filled discs ``(cx, cy, r)``."""
    m = np.zeros((h, w), np.uint8)
    for cx, cy, r in specs:
        cv2.circle(m, (round(cx), round(cy)), round(r), 1, -1)
    return m.astype(bool)


def ellipse_3_to_1() -> np.ndarray:
    m = np.zeros((140, 260), np.uint8)
    cv2.ellipse(m, (130, 70), (90, 30), 0, 0, 360, 1, -1)
    return m.astype(bool)


def lobed() -> np.ndarray:
    """A disc of radius 40 with four petal discs of radius 10 centred 45 px out (one plant)."""
    petals = [(80 + 45 * math.cos(a), 80 + 45 * math.sin(a), 10) for a in np.arange(4) * math.pi / 2]
    return discs((80, 80, 40), *petals, h=160, w=160)


# name → (mask, expected number of instances, expected centres (u, v), or None to skip the check)
CASES: dict[str, tuple[Callable[[], np.ndarray], int, list[Centre] | None]] = {
    # centres 50 px apart, radius 30: neck half-width 16.6 px < 0.7 · 30
    "two equal discs": (lambda: discs((60, 70, 30), (110, 70, 30)), 2, [(60, 70), (110, 70)]),
    # radii 30 and 20, 45 px apart: neck half-width 10.6 px < 0.7 · 20
    "two unequal discs": (lambda: discs((60, 70, 30), (105, 70, 20)), 2, [(60, 70), (105, 70)]),
    "three in a row": (lambda: discs((40, 70, 28), (90, 70, 28), (140, 70, 28)), 3,
                       [(40, 70), (90, 70), (140, 70)]),
    # a long body: its ridge barely dips between local maxima, so it stays one plant
    "ellipse 3:1": (ellipse_3_to_1, 1, [(130, 70)]),
    # five peaks, but the petals (10 px deep) meet the disc at a neck 8.1 px half-wide (ratio 0.81 > 0.7): lobes
    "lobed single plant": (lobed, 1, [(80, 80)]),
    # a 5 px blob on a disc: below the 6 px depth limit, it is part of the disc
    "disc with a speck": (lambda: discs((60, 70, 30), (93, 70, 5)), 1, None),
    # the same place, a 12 px deep blob: above the limit, split off (the limit is what decides above)
    "disc with a deep blob": (lambda: discs((60, 70, 30), (100, 70, 12)), 2, [(60, 70), (100, 70)]),
    "empty mask": (lambda: np.zeros((60, 80), bool), 0, []),
}


def _match_centres(got: np.ndarray, want: list[Centre], tol: float) -> None:
    """Every expected centre has its own instance centroid within *tol* px (instances in any order)."""
    remaining = list(range(len(got)))
    for c in want:
        d = [math.dist(got[i], c) for i in remaining]
        k = int(np.argmin(d))
        assert d[k] <= tol, f"no instance within {tol} px of {c}: {got.round(1).tolist()}"
        remaining.pop(k)


@pytest.mark.parametrize("name", list(CASES))
def test_split_table(name: str) -> None:
    make, count, centres = CASES[name]
    mask = make()
    inst = split_touching(mask, **PARAMS)
    assert len(inst) == count
    if centres is not None:
        # a part's centroid sits a few px off its disc's centre (the neighbour's lens is cut off)
        _match_centres(inst.centroids, centres, tol=4.0)
    # the instances tile the mask exactly
    assert np.array_equal(inst.labels > 0, mask)
    np.testing.assert_array_equal(np.sort(np.unique(inst.labels[mask])), np.arange(1, count + 1))
    assert inst.areas_px.sum() == mask.sum()


@pytest.mark.parametrize("name", ["two equal discs", "three in a row", "disc with a deep blob"])
def test_stats_of_split_instances(name: str) -> None:
    inst = split_touching(CASES[name][0](), **PARAMS)
    assert inst.labels.dtype in (np.uint16, np.int32)
    for i in range(len(inst)):
        ys, xs = np.nonzero(inst.labels == i + 1)
        assert inst.areas_px[i] == len(xs)
        # boxes on pixel edges: x2 = last column + 1
        np.testing.assert_array_equal(inst.xyxy[i], [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
        np.testing.assert_allclose(inst.centroids[i], [xs.mean(), ys.mean()])


@pytest.mark.parametrize("make", [ellipse_3_to_1, lobed])
@pytest.mark.parametrize("min_distance_px", [1.0, 3.0])
def test_single_plants_stay_whole_with_every_local_maximum_a_peak(make: Callable[[], np.ndarray],
                                                                  min_distance_px: float) -> None:
    # small windows make every bump of the ridge a peak: only the neck test keeps these plants whole
    assert len(split_touching(make(), **{**PARAMS, "min_distance_px": min_distance_px})) == 1


def test_split_cuts_at_the_neck() -> None:
    inst = split_touching(discs((60, 70, 30), (110, 70, 30)), **PARAMS)
    left = inst.labels[70, 60]
    assert left != inst.labels[70, 110]
    cols = np.nonzero(inst.labels[70] == left)[0]
    assert abs(int(cols.max()) + 1 - 85) <= 1  # the boundary runs through the neck at u = 85


def test_unsplit_components_keep_their_stats_and_order() -> None:
    # two lone discs and a touching pair
    centres = [(25, 70), (80, 70), (122, 70), (200, 70)]
    mask = discs((25, 70, 15), (80, 70, 25), (122, 70, 25), (200, 70, 20), w=240)
    comps = connected_components(mask)
    inst = split_touching(mask, **PARAMS, components=comps)
    assert len(comps) == 3 and len(inst) == 4
    comp_at = [int(comps.labels[v, u]) - 1 for u, v in centres]
    inst_at = [int(inst.labels[v, u]) - 1 for u, v in centres]
    parents = instance_parents(inst, comps)
    assert [parents[i] for i in inst_at] == comp_at
    assert np.all(np.diff(parents) >= 0)  # instances are numbered in component order
    for k in (0, 3):  # the lone discs
        i, c = inst_at[k], comp_at[k]
        assert inst.areas_px[i] == comps.areas_px[c]
        np.testing.assert_array_equal(inst.xyxy[i], comps.xyxy[c])
        np.testing.assert_array_equal(inst.centroids[i], comps.centroids[c])


@pytest.mark.parametrize(
    ("kwargs", "count"),
    [
        ({"neck_ratio": 0.0}, 1),  # 0 never splits
        ({"neck_ratio": 0.5}, 1),  # the neck (16.6 px of 30) is wider than half the peak
        ({"neck_ratio": 0.6}, 2),
        ({"min_peak_px": 31.0}, 1),  # no peak is that deep
        ({"min_distance_px": 51.0}, 1),  # peaks 50 px apart count as one
    ],
)
def test_each_parameter_moves_the_decision(kwargs: dict[str, float], count: int) -> None:
    assert len(split_touching(discs((60, 70, 30), (110, 70, 30)), **{**PARAMS, **kwargs})) == count


@pytest.mark.parametrize("centre_gap_px", [48, 52])
def test_a_small_peak_window_keeps_the_seed_of_a_small_plant_beside_a_big_one(centre_gap_px: int) -> None:
    # a 14 px plant 48-52 px from a 40 px one: within the 30 px window of its centre the big plant is deeper,
    # so the full window drops its seed; a 3 px window keeps it, and the neck test then splits them
    mask = discs((60, 70, 40), (60 + centre_gap_px, 70, 14), w=200)
    params = {"min_distance_px": 30.0, "min_peak_px": 6.0, "neck_ratio": 0.8}
    assert len(split_touching(mask, **params)) == 1
    assert len(split_touching(mask, **params, peak_window_px=3.0)) == 2


def test_precomputed_distance_gives_the_same_result() -> None:
    mask = discs((40, 70, 28), (90, 70, 28), (140, 70, 28))
    a = split_touching(mask, **PARAMS)
    b = split_touching(mask, **PARAMS, distance=distance_to_soil(mask))
    np.testing.assert_array_equal(a.labels, b.labels)


def test_distance_and_depths() -> None:
    mask = discs((40, 40, 10), (120, 40, 20), h=80, w=160)
    dist = distance_to_soil(mask)
    assert dist.shape == mask.shape and dist.dtype == np.float32
    assert not dist[~mask].any()
    comps = connected_components(mask)
    depths = component_depths(dist, comps)
    # a disc of radius r is r px deep at its centre (to the centre of the nearest soil pixel: r + a little)
    assert depths[comps.labels[40, 40] - 1] == pytest.approx(10.0, abs=0.5)
    assert depths[comps.labels[40, 120] - 1] == pytest.approx(20.0, abs=0.5)


@pytest.mark.parametrize(
    "kwargs",
    [{"min_distance_px": -1.0}, {"min_peak_px": math.nan}, {"neck_ratio": 1.5}, {"neck_ratio": -0.1}],
)
def test_bad_parameters_are_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(InputError):
        split_touching(discs((60, 70, 30)), **{**PARAMS, **kwargs})


def test_non_2d_mask_is_refused() -> None:
    with pytest.raises(InputError):
        split_touching(np.zeros((4, 4, 3), bool), **PARAMS)


def test_split_stats_match_the_labels_with_corner_joined_pixels() -> None:
    # two touching discs, and a pixel chain joined to the left disc by corners only (8-connected)
    mask = discs((60, 70, 30), (110, 70, 30))
    top = int(np.flatnonzero(mask[:, 60])[0])  # the left disc's top pixel
    for k in range(1, 12):
        mask[top - k, 60 - k] = True
    assert not mask[top - 1, 60] and not mask[top, 59]  # the chain's first pixel touches the disc by a corner
    inst = split_touching(mask, **PARAMS)
    assert len(inst) == 2
    lab = np.asarray(inst.labels)
    assert not (mask & (lab == 0)).any()
    for i in range(len(inst)):
        ys, xs = np.nonzero(lab == i + 1)
        assert inst.areas_px[i] == len(xs)
        np.testing.assert_array_equal(inst.xyxy[i], [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])


def test_peaks_of_a_given_distance_outside_every_component_are_not_seeds() -> None:
    # the top view's core split passes the distance of a hole-filled core, which can be deepest where the mask
    # has a hole. Two touching discs, each a ring whose filled hole holds its deepest point, and a lone disc
    # numbered last (two peaks outside every component once took the last component's box and crashed)
    pair = discs((60, 70, 30), (110, 70, 30))
    extra = discs((200, 70, 8))
    filled = pair | extra
    mask = filled & ~discs((60, 70, 12), (110, 70, 12))
    inst = split_touching(mask, **PARAMS, distance=distance_to_soil(filled))
    assert len(split_touching(filled, **PARAMS)) == 3
    assert len(inst) == 2  # the rings' seeds lie in their holes: no seeds, so the pair stays one
    lab = np.asarray(inst.labels)
    assert not (mask & (lab == 0)).any() and not (~mask & (lab > 0)).any()
    for i in range(len(inst)):
        assert inst.areas_px[i] == int((lab == i + 1).sum())


def test_distance_is_exact_so_the_same_mask_always_gives_the_same_bits() -> None:
    # OpenCV's exact transform may differ in the last bit between calls; the squared distances of an exact
    # transform are integers, and their square roots are what distance_to_soil returns, bit for bit
    from scipy import ndimage

    rng = np.random.default_rng(5)
    mask = discs(*[(float(rng.uniform(0, 260)), float(rng.uniform(0, 140)), float(rng.uniform(5, 40)))
                   for _ in range(12)])
    d = distance_to_soil(mask)
    sq = ndimage.distance_transform_edt(mask) ** 2
    np.testing.assert_array_equal(d, np.sqrt(np.rint(sq)).astype(np.float32))
    buf = np.zeros(mask.size + 7, np.uint8)
    for offset in range(4):  # the same mask in buffers at other alignments
        view = buf[offset:offset + mask.size].reshape(mask.shape)
        view[:] = mask
        np.testing.assert_array_equal(distance_to_soil(view), d)
