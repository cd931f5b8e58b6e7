"""Soil fit, heights above soil, local soil height, plants from depth, hole filling (rowsight.vision.depth)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from rowsight.core.camera import Camera
from rowsight.core.errors import InputError
from rowsight.core.rgbd import RGBDImage
from rowsight.vision.depth import (
    SoilFit,
    fill_depth_holes,
    fit_soil,
    height_above_soil,
    local_soil_z,
    soil_inliers,
    soil_z_at,
    vegetation_from_height,
)

W, H = 320, 240
NOISE_M = 0.002

Surface = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _plane(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return 0.02 + 0.08 * x - 0.05 * y  # ≈ 4.6° and 2.9° of slope


def _quadratic(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return 0.01 + 0.03 * x - 0.02 * y + 0.4 * x * x - 0.2 * x * y + 0.3 * y * y


def _camera(yaw: float = 0.0) -> Camera:
    return Camera.nadir(height_m=0.6, width_px=W, height_px=H, fx_px=300.0, forward_offset_m=0.1,
                        lateral_offset_m=-0.05, yaw_rad=yaw)


def _render(cam: Camera, surface: Surface, bumps: list[tuple[int, int, int, float]]) -> np.ndarray:
    """z-depth ``(H, W)`` of *surface* seen by *cam*, with square boxes ``(u, v, half, height_m)`` on top."""
    vv, uu = np.mgrid[0:H, 0:W]
    uv = np.column_stack([uu.ravel(), vv.ravel()]).astype(float)
    rays = np.column_stack([cam.undistort_pixels(uv), np.ones(len(uv))]) @ cam.T_robot_camera.R.T
    t = cam.T_robot_camera.t_m
    extra = np.zeros((H, W))
    for u, v, half, height in bumps:
        extra[v - half : v + half, u - half : u + half] = height
    extra = extra.ravel()
    lam = np.full(len(uv), t[2])
    for _ in range(40):  # fixed point: the ray meets z = surface(x, y) + extra
        p = t + lam[:, None] * rays
        lam = (t[2] - surface(p[:, 0], p[:, 1]) - extra) / -rays[:, 2]
    return lam.reshape(H, W)  # the rays have camera z = 1: λ is the z-depth


PLANTS = [(80, 60, 15, 0.06), (230, 70, 20, 0.10), (160, 170, 25, 0.04), (270, 200, 10, 0.15)]


def _scene(surface: Surface, seed: int = 1, holes: float = 0.05, yaw: float = 0.0):
    cam = _camera(yaw)
    rng = np.random.default_rng(seed)
    depth = _render(cam, surface, PLANTS) + rng.normal(0.0, NOISE_M, (H, W))
    depth[rng.random((H, W)) < holes] = np.nan
    depth[20:40, 200:240] = np.nan  # one large hole
    plants = np.zeros((H, W), dtype=bool)
    for u, v, half, _ in PLANTS:
        plants[v - half : v + half, u - half : u + half] = True
    return cam, depth, cam.depth_to_points(depth), plants


@pytest.mark.parametrize(("surface", "model"), [(_plane, "plane"), (_plane, "quadratic"), (_quadratic, "quadratic")])
@pytest.mark.parametrize("use_exclude", [False, True])
@pytest.mark.parametrize("yaw", [0.0, 0.7])
def test_soil_recovered_within_noise(surface, model, use_exclude, yaw):
    cam, _, pts, plants = _scene(surface, yaw=yaw)
    fit = fit_soil(pts, plants if use_exclude else None, model=model)
    assert fit.ok and fit.reason == "" and fit.model == model
    assert fit.coeffs.shape == ({"plane": 3, "quadratic": 6}[model],)
    assert fit.rms_m == pytest.approx(NOISE_M, rel=0.25)
    assert fit.inlier_fraction > (0.95 if use_exclude else 0.8)
    # the surface under the view matches the truth within the noise
    xy = cam.pixel_to_ground(np.column_stack([np.linspace(5, W - 5, 50), np.linspace(5, H - 5, 50)]))
    assert np.max(np.abs(fit.z_at(xy) - surface(xy[:, 0], xy[:, 1]))) < 1.5 * NOISE_M
    np.testing.assert_array_equal(soil_z_at(fit, xy), fit.z_at(xy))


def test_quadratic_soil_with_plants_over_most_of_it():
    """Plants of many heights over 64 % of the view: a quadratic soil is still found from the other 36 %."""
    cam = _camera()
    rng = np.random.default_rng(2)
    bumps = [(u, v, 16, float(h)) for (u, v), h in zip(
        [(u, v) for u in range(20, W, 40) for v in range(20, H, 40)], rng.uniform(0.05, 0.2, 48), strict=True)]
    depth = _render(cam, _quadratic, bumps) + rng.normal(0.0, NOISE_M, (H, W))
    pts = cam.depth_to_points(depth)
    for seed in range(3):
        fit = fit_soil(pts, seed=seed)
        assert fit.ok and fit.rms_m < 1.5 * NOISE_M and 0.34 < fit.inlier_fraction < 0.38


@pytest.mark.parametrize("surface", [_plane, _quadratic])
def test_heights_and_plants_not_in_inliers(surface):
    _, depth, pts, plants = _scene(surface)
    fit = fit_soil(pts)
    h = height_above_soil(pts, fit)
    assert h.shape == (H, W)
    assert np.array_equal(np.isnan(h), np.isnan(depth))
    for u, v, half, height in PLANTS:
        core = h[v - half + 2 : v + half - 2, u - half + 2 : u + half - 2]
        assert np.nanmedian(core) == pytest.approx(height, abs=1.5 * NOISE_M)
    soil = ~plants & np.isfinite(depth)
    assert abs(np.nanmedian(h[soil])) < 0.5 * NOISE_M
    inl = soil_inliers(pts, fit, 0.01)
    assert not inl[plants].any()
    assert inl[soil].mean() > 0.99


def test_from_an_rgbd_image():
    cam, depth, _, plants = _scene(_plane)
    img = RGBDImage(np.zeros((H, W, 3), np.uint8), depth.astype(np.float32), cam)
    fit = fit_soil(img.points_m(), plants, model="plane")
    assert fit.ok and fit.rms_m < 1.5 * NOISE_M  # float32 depth: ~0.1 mm rounding only


def test_vegetation_from_height_finds_the_plants():
    _, _, pts, plants = _scene(_quadratic)
    h = height_above_soil(pts, fit_soil(pts))
    veg = vegetation_from_height(h, 0.02, min_area_px=30)
    inter = (veg & plants).sum()
    assert inter / plants.sum() > 0.9  # holes (5 %) are NaN, never vegetation
    assert (veg & ~plants).sum() < 0.01 * plants.sum()
    # the 15 cm plant goes with a 12 cm ceiling, small components go with a large area
    assert not vegetation_from_height(h, 0.02, max_height_m=0.12, min_area_px=30)[195:205, 265:275].any()
    big = vegetation_from_height(h, 0.02, min_area_px=1000)
    assert big[160:180, 150:170].mean() > 0.9 and not big[50:70, 70:90].any()
    assert vegetation_from_height(h, 0.02, open_px=3)[160:180, 150:170].mean() > 0.9


def test_fit_is_seeded():
    _, _, pts, _ = _scene(_quadratic)
    a, b = fit_soil(pts, seed=3, max_points=2000), fit_soil(pts, seed=3, max_points=2000)
    np.testing.assert_array_equal(a.coeffs, b.coeffs)
    c = fit_soil(pts, seed=4, max_points=2000)
    assert not np.array_equal(a.coeffs, c.coeffs)
    assert a.coeffs.flags.writeable is False


@pytest.mark.parametrize(("surface", "model"), [(_plane, "plane"), (_quadratic, "quadratic")])
def test_canopy_over_most_of_the_view_is_not_the_soil(surface, model):
    """A canopy parallel to the soil over 60 % of the view wins RANSAC's count; the soil below it is taken."""
    cam = _camera()
    rng = np.random.default_rng(0)
    depth = _render(cam, surface, [(160, 120, 110, 0.08)]) + rng.normal(0.0, NOISE_M, (H, W))
    pts = cam.depth_to_points(depth)
    fit = fit_soil(pts, model=model)
    assert fit.ok
    h = height_above_soil(pts, fit)
    assert np.median(h[120, 100:200]) == pytest.approx(0.08, abs=2 * NOISE_M)
    assert abs(np.median(h[5, :])) < 2 * NOISE_M


def test_all_nan_fails_with_a_reason():
    pts = _camera().depth_to_points(np.full((H, W), np.nan))
    fit = fit_soil(pts)
    assert not fit.ok and fit.reason == "no valid depth"
    assert np.isnan(fit.coeffs).all() and np.isnan(fit.rms_m) and fit.inlier_fraction == 0.0
    assert np.isnan(height_above_soil(pts, fit)).all()
    assert np.isnan(fit.z_at([[0.0, 0.0]])).all()


def test_too_few_points_fails_with_a_reason():
    _, depth, pts, _ = _scene(_plane, holes=0.0)
    sparse = np.full_like(depth, np.nan)
    sparse[::40, ::40] = depth[::40, ::40]  # 6 × 8 = 48 points
    fit = fit_soil(_camera().depth_to_points(sparse))
    assert not fit.ok and "too few soil points" in fit.reason
    everything = np.ones((H, W), dtype=bool)
    fit = fit_soil(pts, everything)
    assert not fit.ok and "too few soil points" in fit.reason


def test_degenerate_points_fail_with_a_reason():
    pts = np.zeros((10, 10, 3))
    pts[..., 2] = np.random.default_rng(0).normal(size=(10, 10))  # every point above the same x, y
    fit = fit_soil(pts, model="plane")
    assert not fit.ok and "degenerate" in fit.reason


def test_no_consensus_fails_with_a_reason():
    rng = np.random.default_rng(0)
    pts = np.dstack([rng.uniform(-1, 1, (40, 40)), rng.uniform(-1, 1, (40, 40)), rng.uniform(0, 10, (40, 40))])
    fit = fit_soil(pts, model="quadratic", residual_m=0.0005)
    assert not fit.ok and "consensus" in fit.reason


@pytest.mark.parametrize(
    ("args", "kwargs"),
    [
        ((np.zeros((10, 10)),), {}),
        ((np.zeros((10, 10, 2)),), {}),
        ((np.zeros((0, 10, 3)),), {}),
        (("not points",), {}),
        ((np.zeros((10, 10, 3)), np.zeros((10, 11), dtype=bool)), {}),
        ((np.zeros((10, 10, 3)), np.zeros((10, 10), dtype=float)), {}),
        ((np.zeros((10, 10, 3)),), {"model": "cubic"}),
        ((np.zeros((10, 10, 3)),), {"max_points": 5}),
        ((np.zeros((10, 10, 3)),), {"residual_m": 0.0}),
        ((np.zeros((10, 10, 3)),), {"residual_m": float("nan")}),
    ],
)
def test_bad_fit_input_raises(args, kwargs):
    with pytest.raises(InputError):
        fit_soil(*args, **kwargs)


def test_bad_inputs_elsewhere_raise():
    fit = SoilFit.failed("x", "plane")
    with pytest.raises(InputError):
        height_above_soil(np.zeros((4, 4)), fit)
    with pytest.raises(InputError):
        fit.z_at(np.zeros((3, 3)))
    with pytest.raises(InputError):
        SoilFit(True, "", "plane", np.zeros(6), 1.0, 0.0)
    with pytest.raises(InputError):
        SoilFit(True, "", "cubic", np.zeros(3), 1.0, 0.0)
    with pytest.raises(InputError):
        vegetation_from_height(np.zeros((2, 2, 2)))
    with pytest.raises(InputError):
        vegetation_from_height(np.zeros((2, 2)), 0.2, max_height_m=0.1)
    with pytest.raises(InputError):
        fill_depth_holes(np.zeros(4), 3)
    with pytest.raises(InputError):
        fill_depth_holes(np.zeros((4, 4)), -1)


def test_local_soil_z_is_the_median_of_the_annulus():
    cam, _, pts, plants = _scene(_plane)
    u, v, half, _ = PLANTS[2]
    z = local_soil_z(pts, ~plants, (u, v), half * 1.5, half * 2.5)
    x, y = cam.pixel_to_ground([[u, v]])[0]
    assert z == pytest.approx(_plane(x, y), abs=0.001)  # the plane's slope across the ring averages out
    # only soil pixels count: the plant is far higher than the soil
    assert local_soil_z(pts, np.ones((H, W), dtype=bool), (u, v), 0, half) > z + 0.03
    # no soil in the ring, a ring outside the image, too few points → NaN
    assert np.isnan(local_soil_z(pts, ~plants, (u, v), 0, half - 2))
    assert np.isnan(local_soil_z(pts, ~plants, (-100, -100), 0, 10))
    assert np.isnan(local_soil_z(pts, ~plants, (5.0, 5.0), 0, 1.0, min_points=10))
    for bad in [((u, v), 5, 5), ((u, v), -1, 5), ((np.nan, 1), 0, 5), ((1, 2, 3), 0, 5)]:
        with pytest.raises(InputError):
            local_soil_z(pts, ~plants, *bad)


def test_fill_depth_holes_fills_small_holes_only():
    d = np.full((50, 60), 0.5)
    d[10, 10] = np.nan
    d[20:22, 30:32] = 0.0  # a sensor's "no depth"
    d[30:45, 5:25] = np.nan  # a large hole
    d[5, 40] = 0.7
    d[5, 41] = np.nan
    out = fill_depth_holes(d, max_hole_px=10)
    assert out is not d and np.isnan(d[10, 10])  # input untouched
    assert out[10, 10] == 0.5 and np.all(out[20:22, 30:32] == 0.5)
    assert np.isnan(out[30:45, 5:25]).all()
    assert out[5, 41] in (0.5, 0.7)
    assert np.isnan(fill_depth_holes(d, 0)[10, 10])
    assert np.isnan(fill_depth_holes(np.full((4, 4), np.nan), 3)).all()
