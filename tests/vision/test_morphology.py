"""Morphology: opening, closing, disks, area filters, holes, connected components."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.vision.morphology import (
    close_mask,
    connected_components,
    disk,
    fill_small_holes,
    open_mask,
    remove_small_areas,
    scaled_diameter,
)


def square(shape=(40, 40), y0=10, y1=20, x0=10, x1=20) -> np.ndarray:
    m = np.zeros(shape, dtype=bool)
    m[y0:y1, x0:x1] = True
    return m


def bbox(m: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(m)
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


@pytest.mark.parametrize("d", [2, 3, 4, 5, 10, 11])
def test_disks_are_symmetric(d: int) -> None:
    k = disk(d)
    assert k.shape == (d, d) and k.dtype == np.uint8
    np.testing.assert_array_equal(k, k[::-1, :])
    np.testing.assert_array_equal(k, k[:, ::-1])
    np.testing.assert_array_equal(k, k.T)
    assert k[d // 2, d // 2] == 1


def test_disk_shapes_of_paper_002() -> None:
    assert disk(3).tolist() == [[0, 1, 0], [1, 1, 1], [0, 1, 0]]
    assert disk(10).sum() == 76 and disk(10)[0].sum() == 4  # a round 10×10 disk
    with pytest.raises(InputError):
        disk(0)


@pytest.mark.parametrize("d", [2, 3, 4, 10])
def test_open_and_close_do_not_shift_shapes(d: int) -> None:
    m = square(y1=22, x1=22)
    assert bbox(open_mask(m, d)) == bbox(m)
    assert bbox(close_mask(m, d)) == bbox(m)


@pytest.mark.parametrize(("d", "speck_survives"), [(1, True), (3, False)])
def test_opening_removes_specks_not_blobs(d: int, speck_survives: bool) -> None:
    m = square()
    m[30, 30] = True
    out = open_mask(m, d)
    assert bool(out[30, 30]) is speck_survives
    assert out[11:19, 10:20].all() and out[10:20, 11:19].all()  # a plus-shaped disk only trims corners
    assert out.sum() >= 96


@pytest.mark.parametrize(
    ("gap", "d", "joined"), [(1, 3, True), (4, 10, True), (4, 3, False), (12, 10, False)]
)
def test_closing_bridges_gaps_narrower_than_the_disk(gap: int, d: int, joined: bool) -> None:
    m = square(x0=5, x1=15) | square(x0=15 + gap, x1=25 + gap)
    assert bool(close_mask(m, d)[15, 15 + gap // 2]) is joined


def test_closing_fills_holes_and_keeps_the_border_background() -> None:
    m = square(y0=0, y1=12, x0=0, x1=12)
    m[5, 5] = False
    out = close_mask(m, 5)
    assert out[5, 5]
    assert out.sum() == 144  # not grown beyond the square, also at the image border


def test_remove_small_areas() -> None:
    m = square() | square(y0=30, y1=32, x0=30, x1=32)  # 100 px and 4 px
    np.testing.assert_array_equal(remove_small_areas(m, 5), square())
    assert remove_small_areas(m, 0).sum() == 104
    assert remove_small_areas(m, 1, max_area_px=50).sum() == 4


def test_fill_small_holes_leaves_big_holes_and_the_outside() -> None:
    m = square(y0=2, y1=30, x0=2, x1=30)
    m[5:7, 5:7] = False  # 4 px hole
    m[10:20, 10:20] = False  # 100 px hole
    out = fill_small_holes(m, 10)
    assert out[5:7, 5:7].all()
    assert not out[10:20, 10:20].any()
    assert not out[0, 0]


def test_connected_components_stats() -> None:
    m = square() | square(y0=25, y1=30, x0=0, x1=3)
    c = connected_components(m)
    assert len(c) == 2
    np.testing.assert_array_equal(c.areas_px, [100, 15])
    np.testing.assert_array_equal(c.xyxy, [[10, 10, 20, 20], [0, 25, 3, 30]])  # pixel edges
    np.testing.assert_allclose(c.centroids, [[14.5, 14.5], [1.0, 27.0]])
    assert c.labels[15, 15] == 1 and c.labels[26, 1] == 2 and c.labels[0, 39] == 0
    with pytest.raises(InputError):
        connected_components(m, connectivity=6)


def test_diagonal_pixels_join_with_8_connectivity_only() -> None:
    m = np.eye(5, dtype=bool)
    assert len(connected_components(m, 8)) == 1
    assert len(connected_components(m, 4)) == 5


def test_inputs_are_not_modified_and_uint8_is_accepted() -> None:
    m = square()
    m[30, 30] = True
    before = m.copy()
    for f in (lambda x: open_mask(x, 3), lambda x: close_mask(x, 5), lambda x: remove_small_areas(x, 5),
              lambda x: fill_small_holes(x, 5), lambda x: open_mask(x, 1)):
        out = f(m)
        assert out is not m and out.dtype == bool
    np.testing.assert_array_equal(m, before)
    np.testing.assert_array_equal(open_mask(m.astype(np.uint8) * 255, 3), open_mask(m, 3))
    with pytest.raises(InputError):
        open_mask(np.zeros((2, 2, 2), bool), 3)


@pytest.mark.parametrize(
    ("d", "s", "expected"), [(3, 1.0, 3), (10, 0.5, 5), (3, 0.25, 1), (1, 0.5, 1), (0, 1.0, 1)]
)
def test_scaled_diameter(d: int, s: float, expected: int) -> None:
    assert scaled_diameter(d, s) == expected
