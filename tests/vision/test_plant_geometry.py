"""Per-plant geometry on synthetic ellipses: diameters, areas and centres in pixels and through a nadir camera."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.camera import Camera
from rowsight.core.errors import InputError
from rowsight.vision.plant_geometry import plant_geometry

W, H, F = 640, 480, 600.0


def ellipse_labels(specs: list[tuple[float, float, float, float, float]], shape: tuple[int, int] = (H, W)
                   ) -> np.ndarray:
    """Labels 1…N of filled ellipses ``(cu, cv, a, b, angle_deg)`` (semi-axes in px), sampled at pixel centres."""
    vv, uu = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64)
    lab = np.zeros(shape, np.int32)
    for i, (cu, cv, a, b, deg) in enumerate(specs):
        t = np.radians(deg)
        x = (uu - cu) * np.cos(t) + (vv - cv) * np.sin(t)
        y = -(uu - cu) * np.sin(t) + (vv - cv) * np.cos(t)
        lab[(x / a) ** 2 + (y / b) ** 2 <= 1] = i + 1
    return lab


@pytest.mark.parametrize(("a", "b", "deg"), [(40, 40, 0), (60, 20, 30), (80, 25, -70), (15, 6, 90)])
def test_pixel_diameters_area_and_axis_of_an_ellipse(a: float, b: float, deg: float) -> None:
    lab = ellipse_labels([(300.3, 220.7, a, b, deg)])
    g = plant_geometry(lab)
    assert len(g) == 1 and g.label.tolist() == [1]
    assert g.max_diameter_px[0] == pytest.approx(2 * a, rel=0.02)
    assert g.min_diameter_px[0] == pytest.approx(2 * b, rel=0.03)
    assert g.area_px[0] == pytest.approx(np.pi * a * b, rel=0.02)
    np.testing.assert_allclose(g.centre_px[0], [300.3, 220.7], atol=0.15)
    if a > b:
        assert np.cos(g.angle_rad[0] - np.radians(deg)) ** 2 == pytest.approx(1.0, abs=1e-3)
    vv, uu = np.nonzero(lab)
    assert g.xyxy[0].tolist() == [uu.min(), vv.min(), uu.max() + 1, vv.max() + 1]  # on pixel edges


@pytest.mark.parametrize("height_m", [0.5, 1.0, 1.5])
def test_metric_geometry_through_a_nadir_camera(height_m: float) -> None:
    cam = Camera.nadir(height_m=height_m, width_px=W, height_px=H, fx_px=F)
    gsd = height_m / F
    g = plant_geometry(ellipse_labels([(200.0, 150.0, 60, 30, 20), (450.0, 350.0, 25, 25, 0)]), cam)
    assert g.depth_source.tolist() == ["ground", "ground"]
    np.testing.assert_allclose(g.area_m2, g.area_px * gsd**2, rtol=1e-6)
    np.testing.assert_allclose(g.max_diameter_m, g.max_diameter_px * gsd, rtol=1e-3)
    np.testing.assert_allclose(g.min_diameter_m, g.min_diameter_px * gsd, rtol=1e-3)
    np.testing.assert_allclose(g.centre_xy_m, cam.pixel_to_ground(g.centre_px), atol=1e-9)


@pytest.mark.parametrize("depth", [0.6, 0.9])
def test_depth_puts_the_leaves_at_their_height(depth: float) -> None:
    cam = Camera.nadir(height_m=1.0, width_px=W, height_px=H, fx_px=F)
    lab = ellipse_labels([(320.0, 240.0, 50, 50, 0)])
    d = np.full((H, W), depth, np.float32)
    d[240, 300:340] = np.nan  # a few holes take the plant's median depth
    g = plant_geometry(lab, cam, d)
    assert g.depth_source.tolist() == ["partial"]
    assert g.area_m2[0] == pytest.approx(g.area_px[0] * (depth / F) ** 2, rel=1e-6)
    assert g.max_diameter_m[0] == pytest.approx(100 * depth / F, rel=0.02)
    assert plant_geometry(lab, cam, np.full((H, W), np.nan)).depth_source.tolist() == ["ground"]


def test_missing_labels_are_skipped_and_an_empty_map_is_empty() -> None:
    lab = ellipse_labels([(100.0, 100.0, 10, 10, 0)]) * 7
    g = plant_geometry(lab)
    assert g.label.tolist() == [7]
    e = plant_geometry(np.zeros((10, 10), np.int32), Camera.nadir(width_px=10, height_px=10))
    assert len(e) == 0 and e.centre_xy_m.shape == (0, 2)
    with pytest.raises(ValueError):
        g.area_px[0] = 1.0  # read-only


@pytest.mark.parametrize(("labels", "camera", "depth"), [
    (np.zeros((H, W), np.float32), None, None),
    (np.zeros((H, W, 1), np.int32), None, None),
    (np.full((H, W), -1, np.int32), None, None),
    (np.zeros((10, 10), np.int32), Camera.nadir(width_px=W, height_px=H, fx_px=F), None),
    (np.zeros((H, W), np.int32), None, np.zeros((5, 5))),
])
def test_bad_input_is_one_line(labels: np.ndarray, camera: Camera | None, depth: np.ndarray | None) -> None:
    with pytest.raises(InputError) as exc:
        plant_geometry(labels, camera, depth)
    assert "\n" not in str(exc.value)
