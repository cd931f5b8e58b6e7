"""GeoRaster: cell ↔ metre conversions (+col = +x, +row = -y), bilinear and nearest sampling, no data, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.core.georaster import GeoRaster


def plane(h: int = 20, w: int = 30, m: float = 0.01, origin: tuple[float, float] = (1.0, 2.0)) -> GeoRaster:
    """A raster whose value is 2·x + 3·y of each cell centre (bilinear sampling reproduces it exactly)."""
    cc, rr = np.meshgrid(np.arange(w), np.arange(h))
    x, y = origin[0] + cc * m, origin[1] - rr * m
    return GeoRaster((2 * x + 3 * y).astype(np.float32), m, origin)


@pytest.mark.parametrize("colrow, xy", [((0, 0), (1.0, 2.0)), ((1, 0), (1.01, 2.0)), ((0, 1), (1.0, 1.99)),
                                        ((29, 19), (1.29, 1.81))])
def test_cells_and_metres_follow_the_convention(colrow, xy):
    r = plane()
    np.testing.assert_allclose(r.px_to_xy([colrow])[0], xy, atol=1e-12)
    np.testing.assert_allclose(r.xy_to_px([xy])[0], colrow, atol=1e-9)


def test_round_trip_and_extent():
    r = plane()
    pts = np.random.default_rng(0).uniform([1.0, 1.8], [1.3, 2.0], (50, 2))
    np.testing.assert_allclose(r.px_to_xy(r.xy_to_px(pts)), pts, atol=1e-12)
    np.testing.assert_allclose(r.extent_xy_m(), (0.995, 1.295, 1.805, 2.005), atol=1e-12)
    assert r.shape == (20, 30) and not r.values.flags.writeable


def test_linear_sampling_reproduces_a_plane_and_nearest_picks_the_cell():
    r = plane()
    pts = np.array([[1.005, 1.995], [1.1234, 1.9], [1.2, 1.85]])
    np.testing.assert_allclose(r.sample(pts), 2 * pts[:, 0] + 3 * pts[:, 1], atol=2e-4)
    near = r.sample([[1.0049, 2.0]], interpolation="nearest")
    assert near[0] == pytest.approx(2 * 1.0 + 3 * 2.0, abs=1e-5)


def test_no_data_outside_and_next_to_nan_cells():
    v = np.ones((10, 10), np.float32)
    v[5, 5] = np.nan
    r = GeoRaster(v, 0.1, (0.0, 0.0))
    s = r.sample([[0.2, -0.2], [0.52, -0.52], [-0.2, 0.0], [0.0, 0.3], [math.nan, 0.0]])
    assert s[0] == pytest.approx(1.0) and np.isnan(s[1:]).all()


@pytest.mark.parametrize("values, m, origin", [
    (np.zeros((3,)), 0.01, (0, 0)), (np.zeros((0, 4)), 0.01, (0, 0)), (np.zeros((2, 2)), 0.0, (0, 0)),
    (np.zeros((2, 2)), math.inf, (0, 0)), (np.zeros((2, 2)), 0.01, (math.nan, 0)),
])
def test_bad_rasters_are_refused(values, m, origin):
    with pytest.raises(InputError):
        GeoRaster(values, m, origin)


def test_unknown_interpolation_is_refused():
    with pytest.raises(InputError, match="nearest"):
        plane().sample([[1.0, 2.0]], interpolation="cubic")
