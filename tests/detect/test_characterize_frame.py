"""Per-frame helpers of the characterizer: cached rays against the camera model, the fast soil plane."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.detect.characterize_frame import RayTable, full_labels, soil_plane_fast
from rowsight.detect.characterize_geometry import backproject_px, soil_plane
from tests.detect.test_characterize import Rosette, render, tilted_camera


@pytest.fixture(scope="module")
def scene() -> tuple:
    cam = tilted_camera()
    return cam, render(cam, [Rosette(0.40, 0.0, 0.15)], seed=7)


def test_ground_xy_matches_backprojection(scene: tuple) -> None:
    cam, img = scene
    rt = RayTable(cam)
    rows, cols = np.array([0, 100, 479, 250]), np.array([0, 320, 639, 17])
    xy = rt.ground_xy(img["depth_m"], (480, 640), rows, cols)
    u, v = cols * 2 + 1, rows * 2 + 1  # the full-resolution pixel nearest each half-resolution pixel's centre
    ref = backproject_px(cam, u, v, img["depth_m"][v, u])[:, :2]
    np.testing.assert_allclose(xy, ref, atol=1e-6)


def test_soil_plane_fast_agrees_with_the_reference(scene: tuple) -> None:
    cam, img = scene
    veg = img["plant"] > 0
    a = soil_plane_fast(RayTable(cam), img["depth_m"], veg)
    b = soil_plane(cam, img["depth_m"], veg)
    assert a is not None and b is not None
    np.testing.assert_allclose(a, b, atol=1e-3)
    assert abs(a[2]) < 1e-3  # the rendered soil is z = 0
    assert soil_plane_fast(RayTable(cam), np.full_like(img["depth_m"], np.nan), veg) is None


def test_full_labels_stay_on_the_mask() -> None:
    lab = np.zeros((4, 4), np.uint16)
    lab[1, 1] = 3
    mask = np.zeros((8, 8), bool)
    mask[1:5, 1:5] = True
    up = full_labels(lab, mask, reach_px=3)
    assert set(np.unique(up).tolist()) == {0, 3}
    assert not up[~mask].any() and up[2, 2] == 3  # on the mask only
    assert up[4, 2] == 3 and up[4, 4] == 0  # grown by one working pixel (a 3-px disk: not diagonally)


@pytest.mark.parametrize("n_good", [0, 1, 2, 30])
def test_half_feret_matches_the_brute_force_pairs(n_good: int) -> None:
    from rowsight.detect.characterize_frame import _half_feret

    rng = np.random.default_rng(n_good)
    ext = rng.normal(0.0, 0.1, (3, 40, 2))
    good = np.zeros((3, 40), bool)
    good[:, :n_good] = True
    got = _half_feret(ext, good)
    for p in range(3):
        e = ext[p][good[p]]
        want = np.hypot(*(e[:, None] - e[None]).transpose(2, 0, 1)).max() / 2 if len(e) else -np.inf
        assert got[p] == pytest.approx(want, abs=1e-12)


def test_ray_table_points_and_xyz_at_agree(scene: tuple) -> None:
    cam, img = scene
    rt = RayTable(cam)
    grid = rt.points(img["depth_m"], (480, 640))
    li = np.array([0, 640 * 100 + 320, 480 * 640 - 1, 640 * 250 + 17])
    got = rt.xyz_at(img["depth_m"], (480, 640), li)
    want = grid.reshape(3, -1)[:, li].T
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6, equal_nan=True)


def test_view_boundary_follows_the_image_border_on_the_ground_without_depth(scene: tuple) -> None:
    cam, img = scene
    rt = RayTable(cam)
    no_depth = np.full_like(img["depth_m"], np.nan)
    xy = rt.view_boundary_xy(no_depth, (480, 640), None, step_px=80)
    # working pixel (row, col) sits at full-resolution pixel (2 row + 1, 2 col + 1)
    top = [(1, 2 * c + 1) for c in range(0, 640, 80)]
    right = [(2 * r + 1, 1279) for r in range(0, 480, 80)]
    bottom = [(959, 2 * c + 1) for c in range(0, 640, 80)][::-1]
    left = [(2 * r + 1, 1) for r in range(0, 480, 80)][::-1]
    uv = np.array([(u, v) for v, u in top + right + bottom + left], dtype=np.float64)
    np.testing.assert_allclose(xy, cam.pixel_to_ground(uv), atol=1e-6)
    with_depth = rt.view_boundary_xy(img["depth_m"], (480, 640), None, step_px=80)
    assert np.isfinite(with_depth).all() and with_depth.shape == xy.shape


@pytest.mark.parametrize("band_px", [1, 2])
def test_border_test_at_full_resolution_matches_the_upsampled_labels(band_px: int) -> None:
    import cv2

    from rowsight.detect.characterize_border import touches_border_full

    rng = np.random.default_rng(band_px)
    for _ in range(10):
        lab = rng.integers(0, 5, (48, 64)).astype(np.uint16)
        mask = rng.random((96, 128)) < 0.5
        up = cv2.resize(lab, (128, 96), interpolation=cv2.INTER_NEAREST) * mask
        edge = np.concatenate([up[:band_px].ravel(), up[-band_px:].ravel(), up[:, :band_px].ravel(),
                               up[:, -band_px:].ravel()])
        np.testing.assert_array_equal(touches_border_full(lab, mask, 4, band_px), np.isin(np.arange(1, 5), edge))
