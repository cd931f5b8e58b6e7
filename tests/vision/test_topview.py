"""Top-view instances: vegetation points rasterised on a metric grid and split at their necks."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.vision.topview import (
    _touches_other_label,
    canopy_height_model,
    largest_part_per_label,
    topview_instances,
)


def disc_points(cx: float, cy: float, r: float, spacing: float = 0.003) -> np.ndarray:
    g = np.arange(-r, r + spacing, spacing)
    xx, yy = np.meshgrid(g, g)
    keep = xx ** 2 + yy ** 2 <= r ** 2
    return np.column_stack([xx[keep] + cx, yy[keep] + cy])


@pytest.mark.parametrize(("discs", "n"), [
    ([(0.0, 0.0, 0.15)], 1),
    ([(0.0, 0.0, 0.15), (0.28, 0.0, 0.15)], 2),            # overlapping canopies: a neck between them
    ([(0.0, 0.0, 0.15), (0.5, 0.0, 0.10)], 2),             # apart
    ([(0.0, 0.0, 0.15), (0.17, 0.0, 0.008)], 1),           # a speck beside a plant is no seed
])
def test_discs_are_counted(discs: list[tuple[float, float, float]], n: int) -> None:
    pts = np.vstack([disc_points(*d) for d in discs])
    tv = topview_instances(pts)
    assert tv.n == n
    first = disc_points(*discs[0])
    assert np.all(tv.point_labels[: len(first)][np.hypot(*first.T) < 0.1] == tv.point_labels[0])


def test_thin_attachment_is_opened_away() -> None:
    plant = disc_points(0.0, 0.0, 0.15)
    strip = np.column_stack([np.linspace(0.15, 0.30, 60), np.zeros(60)])  # a 1-point-wide weed leaf
    tv = topview_instances(np.vstack([plant, strip]), open_m=0.025)
    assert tv.n == 1 and np.all(tv.point_labels[len(plant) + 20:] == 0)


def test_nan_points_get_no_label_and_bad_input_is_refused() -> None:
    pts = np.vstack([disc_points(0.0, 0.0, 0.1), [[np.nan, np.nan]]])
    tv = topview_instances(pts)
    assert tv.point_labels[-1] == 0 and tv.n == 1
    assert topview_instances(np.full((3, 2), np.nan)).n == 0
    with pytest.raises(InputError):
        topview_instances(np.zeros((3, 3)))
    with pytest.raises(InputError, match="cells"):
        topview_instances(np.array([[0.0, 0.0], [1e4, 1e4]]))


def test_largest_part_per_label() -> None:
    lab = np.zeros((20, 20), np.int32)
    lab[2:10, 2:10] = 1
    lab[15:17, 15:17] = 1   # a stray part of label 1
    lab[2:10, 12:18] = 2
    out = largest_part_per_label(lab, 2)
    assert np.all(out[15:17, 15:17] == 0)
    assert (out == 1).sum() > 30 and (out == 2).sum() > 20


@pytest.mark.parametrize("seed", range(4))
def test_touching_other_labels_by_morphology_matches_the_neighbour_comparison(seed: int) -> None:
    """The grey-morphology test (labels within uint16) marks exactly the labelled pixels with a 4-neighbour of
    another non-zero label, as the direct neighbour comparison (labels past uint16) does, at the border too."""
    rng = np.random.default_rng(seed)
    lab = rng.integers(0, 5, (37, 41)) * (rng.random((37, 41)) < 0.7)
    lab[0, :] = 65534 if seed == 3 else lab[0, :]  # a label next to the uint16 ceiling
    fast = _touches_other_label(lab.astype(np.uint16))
    slow = _touches_other_label(np.where(lab > 0, lab + 70000, 0))  # labels past uint16: the comparison path
    ref = np.zeros(lab.shape, bool)
    for dy, dx in ((0, 1), (1, 0), (0, -1), (-1, 0)):
        for y, x in zip(*np.nonzero(lab), strict=True):
            q = (y + dy, x + dx)
            if 0 <= q[0] < lab.shape[0] and 0 <= q[1] < lab.shape[1] and lab[q] and lab[q] != lab[y, x]:
                ref[y, x] = True
    assert fast.dtype == bool and np.array_equal(fast, ref) and np.array_equal(slow, ref)


def canopy(plants: list[tuple[float, float, float, float]], profile: str = "dome") -> tuple[np.ndarray, np.ndarray]:
    """Points of discs ``(cx, cy, r, top_m)`` and their heights above the soil: a dome (highest at the centre)
    or a cup (a ring of upturned leaves around a low centre); where canopies overlap the higher one is seen."""
    pts = np.vstack([disc_points(cx, cy, r) for cx, cy, r, _ in plants])
    h = np.zeros(len(pts))
    for cx, cy, r, top in plants:
        d = np.clip(np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) / r, 0, 1)
        h = np.maximum(h, top * ((1 - d ** 2) if profile == "dome" else np.sin(np.pi * d)) * (d < 1))
    return pts, h


@pytest.mark.parametrize(("small_x", "profile"), [(0.26, "dome"), (0.27, "dome"), (0.27, "cup")])
def test_heights_split_a_small_plant_overlapping_a_big_one(small_x: float, profile: str) -> None:
    # the outline of a 20 cm plant overlapping a 12 cm one has no neck (one instance without heights), but
    # their leaf tips meet low: the core above 2 cm has a waist, and the small plant's seed survives a
    # small peak window
    pts, h = canopy([(0.0, 0.0, 0.2, 0.15), (small_x, 0.0, 0.12, 0.06)], profile)
    assert topview_instances(pts, cell_m=0.01).n == 1
    assert topview_instances(pts, cell_m=0.01, height_m=h, height_neck_ratio=0.9).n == 1  # seed suppressed
    tv = topview_instances(pts, cell_m=0.01, height_m=h, height_neck_ratio=0.9, peak_window_m=0.03)
    assert tv.n == 2
    big, small = np.hypot(*pts.T) < 0.1, np.hypot(pts[:, 0] - small_x, pts[:, 1]) < 0.06
    assert len(set(tv.point_labels[big])) == 1 and len(set(tv.point_labels[small])) == 1
    assert tv.point_labels[big][0] != tv.point_labels[small][0]


@pytest.mark.parametrize("profile", ["dome", "cup"])
def test_heights_keep_one_plant_whole(profile: str) -> None:
    pts, h = canopy([(0.0, 0.0, 0.22, 0.16)], profile)  # a cup's low centre is a hole of the core, filled
    assert topview_instances(pts, cell_m=0.01, height_m=h, height_neck_ratio=0.9, peak_window_m=0.03).n == 1


def test_heights_of_the_wrong_shape_are_refused() -> None:
    with pytest.raises(InputError, match="heights"):
        topview_instances(disc_points(0.0, 0.0, 0.1), height_m=np.zeros(3), height_neck_ratio=0.9)


def test_canopy_height_model_fills_empty_cells() -> None:
    flat = np.array([0, 2, 4, 6, 8])  # every other cell of a 3x3 grid
    chm = canopy_height_model(flat, np.full(5, 0.1), (3, 3), sigma_cells=1.0)
    assert chm.shape == (3, 3) and np.allclose(chm, 0.1)
    assert canopy_height_model(flat, np.full(5, 0.1), (3, 3), sigma_cells=0.0)[0, 1] == 0.0


@pytest.mark.parametrize("edge_x", [0.50, 0.52])
def test_beyond_the_view_is_unknown_so_a_cut_plant_splits_from_a_whole_one(edge_x: float) -> None:
    # a whole 16 cm plant and a 14 cm one overlapping it, cut by the view's edge: the sliver left in view is too
    # thin for a seed when the cells beyond the edge count as soil (one instance: the whole plant is lost with
    # the cut one); as unknown, the sliver keeps a seed and the two split at their neck
    pts, h = canopy([(0.30, 0.0, 0.16, 0.12), (0.52, 0.0, 0.14, 0.10)])
    keep = pts[:, 0] <= edge_x
    pts, h = pts[keep], h[keep]
    view = np.array([[-0.5, -0.5], [edge_x + 0.004, -0.5], [edge_x + 0.004, 0.5], [-0.5, 0.5]])
    params = {"cell_m": 0.01, "min_peak_m": 0.0225, "neck_ratio": 0.8, "height_m": h, "height_neck_ratio": 0.9,
              "peak_window_m": 0.03, "core_min_peak_m": 0.045}
    assert topview_instances(pts, **params).n == 1
    tv = topview_instances(pts, **params, view_xy_m=view)
    assert tv.n == 2
    whole = tv.point_labels[np.hypot(pts[:, 0] - 0.30, pts[:, 1]) < 0.12]
    cut = tv.point_labels[np.hypot(pts[:, 0] - 0.30, pts[:, 1]) > 0.17]
    assert len(set(whole.tolist())) == 1 and whole[0] not in set(cut.tolist())


def test_a_view_polygon_without_area_changes_nothing() -> None:
    pts = np.vstack([disc_points(0.0, 0.0, 0.15), disc_points(0.28, 0.0, 0.15)])
    a = topview_instances(pts)
    b = topview_instances(pts, view_xy_m=np.array([[0.0, 0.0], [np.nan, 1.0]]))
    np.testing.assert_array_equal(a.point_labels, b.point_labels)
