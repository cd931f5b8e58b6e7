"""Soil fit and plants from real depth (``../shared/data``: ofa_depth, lettuce_rgbd); skipped when absent.

No ground truth: these pin what bench/real_depth.py measured (bench/results/real_depth.md) within margins, so
a change that breaks the fit on real depth shows up.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

import cv2
import numpy as np
import pytest

from rowsight.core.camera import R_ROBOT_CAMERA_NADIR, Camera, CameraIntrinsics
from rowsight.core.transforms import Transform3D
from rowsight.vision.depth import fit_soil, height_above_soil, vegetation_from_height
from tests.conftest import shared_data

pytestmark = pytest.mark.data

BENCH = Path(__file__).resolve().parents[2] / "bench" / "real_depth.py"
STEP = 4  # ofa_depth read at a quarter of its 3840×2160 (every 4th pixel) to keep the test fast


def _bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("real_depth_bench", BENCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["real_depth_bench"] = mod  # dataclasses resolve string annotations through sys.modules
    environ, path = dict(os.environ), list(sys.path)
    try:
        spec.loader.exec_module(mod)
    finally:  # the script sets thread counts and its folder on sys.path for itself: not for the test session
        sys.modules.pop("real_depth_bench", None)
        os.environ.clear()
        os.environ.update(environ)
        sys.path[:] = path
    return mod


def _ofa_points(scene: str) -> tuple[np.ndarray, np.ndarray]:
    raw = cv2.imread(str(shared_data("ofa_depth", scene, "depth16.png")), cv2.IMREAD_UNCHANGED)
    assert raw is not None and raw.shape == (2160, 3840) and raw.dtype == np.uint16
    raw = raw[::STEP, ::STEP]
    depth = np.where(raw > 0, raw * 1e-3, np.nan)
    intr = CameraIntrinsics(3840 // STEP, 2160 // STEP, 2240.592 / STEP, 2239.407 / STEP, 1899.003 / STEP,
                            1080.936 / STEP, (0.079749, -0.110377, -0.000354, 0.000473, 0.046372))
    cam = Camera(intr, Transform3D(R_ROBOT_CAMERA_NADIR, np.array([0.0, 0.0, float(np.nanmedian(depth))])))
    return depth, cam.depth_to_points(depth)


@pytest.mark.parametrize("scene", ["scene1", "scene4"])
def test_ofa_soil_fit_and_plants(scene):
    depth, pts = _ofa_points(scene)
    assert np.isfinite(depth).mean() > 0.99
    fit = fit_soil(pts)
    assert fit.ok, fit.reason
    assert fit.rms_m < 0.008 and fit.inlier_fraction > 0.45  # bench: 0.5–0.6 cm, 0.50–0.72
    h = height_above_soil(pts, fit)
    assert abs(np.nanmedian(h)) < 0.01  # most of the view is soil or low weeds
    veg = vegetation_from_height(h, 0.015, max_height_m=0.4, open_px=1)
    assert 0.02 < veg.mean() < 0.4  # bench: cover 0.04–0.25 at 1.5 cm
    assert fit_soil(pts).coeffs.tolist() == fit.coeffs.tolist()  # seeded


def test_lettuce_tray_leaves_grow_above_the_raft():
    root = shared_data("lettuce_rgbd")
    bench = _bench()
    depths = sorted((root / "depth").glob("*.png"))
    assert len(depths) == 5
    settings = bench.Settings("quadratic", 0.02, 0.03, 10.0, 0.6, 0, 0.3, 15)
    p90 = []
    for p in (depths[0], depths[-1]):
        depth, _ = bench.read_depth(p)
        bgr = cv2.imread(str(root / "rgb" / p.name.replace("depthimg_", "image_")), cv2.IMREAD_COLOR)
        r = bench.tray_frame(depth, bgr, settings, p.stem, 1.0)
        assert r["soil_ok"] and r["soil_rms_m"] < 0.015
        p90.append(r["leaf_pixel_height_p90_m"])
    assert p90[0] < 0.06 and p90[1] > p90[0] + 0.02  # bench: 3.9 cm → 8.0 cm
