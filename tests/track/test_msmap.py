"""register_map / sample_map on NDVI maps drawn from known plants with a known map-to-field offset."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.core.georaster import GeoRaster
from rowsight.core.transforms import Pose2D
from rowsight.track.msmap import MapRegistration, map_blobs, register_map, sample_map

PLANTS_FIELD = np.array([[x, y] for y in (0.0, 0.5) for x in np.arange(0.3, 3.0, 0.45)])
RADII = np.where(np.arange(len(PLANTS_FIELD)) % 3 == 0, 0.08, 0.15)


def draw_map(T_field_map: Pose2D, plants_field=PLANTS_FIELD, radii=RADII, m_per_px=0.01, ndvi_plant=0.8,
             seed=0) -> GeoRaster:
    """NDVI map (map frame) of disks at the plants' positions; soil 0.15 with noise, a NaN strip."""
    rng = np.random.default_rng(seed)
    origin = (-0.5, 1.2)
    h, w = 200, 400
    cols, rows = np.meshgrid(np.arange(w), np.arange(h))
    xy = np.column_stack([origin[0] + cols.ravel() * m_per_px, origin[1] - rows.ravel() * m_per_px])
    vals = np.full(h * w, 0.15) + rng.normal(0, 0.03, h * w)
    pm = T_field_map.inverse().apply(plants_field)
    for (px, py), r in zip(pm, radii, strict=True):
        inside = (xy[:, 0] - px) ** 2 + (xy[:, 1] - py) ** 2 <= r ** 2
        vals[inside] = ndvi_plant + rng.normal(0, 0.02, inside.sum())
    vals = vals.reshape(h, w).astype(np.float32)
    vals[:, :5] = np.nan
    return GeoRaster(vals, m_per_px, origin)


@pytest.mark.parametrize("true_T", [Pose2D(0.0, 0.0, 0.0), Pose2D(0.04, -0.03, 0.012), Pose2D(-0.06, 0.05, -0.02)])
def test_registration_recovers_the_offset(true_T: Pose2D) -> None:
    ndvi_map = draw_map(true_T)
    assert len(map_blobs(ndvi_map)) == len(PLANTS_FIELD)
    reg = register_map(ndvi_map, PLANTS_FIELD + np.random.default_rng(1).normal(0, 0.004, PLANTS_FIELD.shape))
    assert reg.ok and reg.reason == ""
    assert reg.n_matched == len(PLANTS_FIELD)
    assert reg.T_field_map.x_m == pytest.approx(true_T.x_m, abs=0.006)
    assert reg.T_field_map.y_m == pytest.approx(true_T.y_m, abs=0.006)
    assert reg.T_field_map.yaw_rad == pytest.approx(true_T.yaw_rad, abs=0.004)
    assert reg.residual_m < 0.01


def test_a_few_plants_in_view_register_against_a_big_map() -> None:
    true_T = Pose2D(0.03, 0.02, 0.01)
    ndvi_map = draw_map(true_T)
    reg = register_map(ndvi_map, PLANTS_FIELD[2:6])
    assert reg.ok and reg.n_matched == 4
    assert math.hypot(reg.T_field_map.x_m - 0.03, reg.T_field_map.y_m - 0.02) < 0.01


@pytest.mark.parametrize(("plants", "words"), [
    (PLANTS_FIELD[:2], "fewer than 3"),                       # too few matches
    (PLANTS_FIELD + np.array([5.0, 5.0]), "no plant within"),  # nowhere near
])
def test_registration_refuses(plants: np.ndarray, words: str) -> None:
    reg = register_map(draw_map(Pose2D(0.02, 0.0, 0.0)), plants)
    assert not reg.ok and words in reg.reason


def test_high_residual_is_refused() -> None:
    # the plants today in a different pattern from the map: matches exist but do not fit one rigid motion
    moved = PLANTS_FIELD + np.where(np.arange(len(PLANTS_FIELD))[:, None] % 2 == 0, 0.03, -0.03) * [1, 0]
    reg = register_map(draw_map(Pose2D()), moved, inlier_m=0.1, max_residual_m=0.01)
    assert not reg.ok and "residual" in reg.reason


def test_most_plants_unmatched_is_refused() -> None:
    moved = PLANTS_FIELD.copy()
    moved[::3] += [0.0, 0.2]  # a third of today's plants are where the map has none, a third shifted
    moved[1::3] += [0.0, 0.12]
    reg = register_map(draw_map(Pose2D()), moved, min_match_fraction=0.6)
    assert not reg.ok and "of the" in reg.reason


def test_empty_map_is_refused() -> None:
    empty = GeoRaster(np.full((50, 50), 0.1, np.float32), 0.01, (0.0, 0.0))
    reg = register_map(empty, PLANTS_FIELD)
    assert not reg.ok and reg.n_blobs == 0


def test_sample_map_per_plant() -> None:
    true_T = Pose2D(0.04, -0.02, 0.01)
    ndvi_map = draw_map(true_T)
    reg = register_map(ndvi_map, PLANTS_FIELD)
    s = sample_map(ndvi_map, reg, PLANTS_FIELD, RADII * 0.8)
    assert len(s) == len(PLANTS_FIELD) and np.all(s.count > 0)
    assert np.allclose(s.mean, 0.8, atol=0.02) and np.all(s.p10 < s.mean)
    # unregistered, the map's plants are off by 4 cm: the small plants' disks catch soil
    s0 = sample_map(ndvi_map, Pose2D(), PLANTS_FIELD, RADII * 0.8)
    assert s0.mean[RADII < 0.1].max() < 0.75
    outside = sample_map(ndvi_map, reg, [[50.0, 50.0]], 0.1)
    assert outside.count[0] == 0 and np.isnan(outside.mean[0])


def test_sample_map_refuses_an_unregistered_map() -> None:
    bad = MapRegistration(False, "2 plants matched map blobs (fewer than 3)", Pose2D(), math.nan, 2)
    with pytest.raises(InputError, match="registered map"):
        sample_map(draw_map(Pose2D()), bad, PLANTS_FIELD, 0.1)
