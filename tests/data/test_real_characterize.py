"""The plant characterizer on real images (``../shared/data``: lettuce_rgbd, cwfid); skipped when absent.

No ground truth on the tray: these pin the camera pose recovered from the depth and what
``bench/real_characterize.py`` measured (``bench/results/real_characterize.md``) within margins, so a change
that breaks characterization on real images shows up. On CWFID the polygons are the reference.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from tests.conftest import shared_data

pytestmark = pytest.mark.data

BENCH = Path(__file__).resolve().parents[2] / "bench" / "real_characterize.py"
FIRST, SECOND, LAST = "2024-03-13_14_17_28", "2024-03-16_14_48_15", "2024-03-24_14_18_55"


def _bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("real_characterize_bench", BENCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["real_characterize_bench"] = mod  # dataclasses resolve string annotations through sys.modules
    environ, path = dict(os.environ), list(sys.path)
    try:
        spec.loader.exec_module(mod)
    finally:  # the scripts set thread counts and their folder on sys.path for themselves, not for the session
        sys.modules.pop("real_characterize_bench", None)
        sys.modules.pop("real_depth", None)
        os.environ.clear()
        os.environ.update(environ)
        sys.path[:] = path
    return mod


@pytest.fixture(scope="module")
def bench() -> ModuleType:
    pytest.importorskip("rowsight.detect.characterize")
    return _bench()


@pytest.fixture(scope="module")
def characterizer():
    from rowsight.detect.characterize import CharacterizerConfig, PlantCharacterizer

    return PlantCharacterizer(CharacterizerConfig())


def _tray(bench: ModuleType, stamp: str) -> tuple[np.ndarray, np.ndarray]:
    root = shared_data("lettuce_rgbd")
    bgr, _ = bench.read_bgr(root / "rgb" / f"image_{stamp}.png")
    raw, _ = bench.read_depth_mm(root / "depth" / f"depthimg_{stamp}.png")
    return bgr, raw


@pytest.mark.parametrize("stamp", [FIRST, LAST])
def test_tray_camera_pose_from_depth_is_near_nadir_at_two_metres(bench, stamp):
    _, raw = _tray(bench, stamp)
    pose = bench.tray_pose(bench.depth_m_of(raw))
    assert 2.0 < pose.height_m < 2.2  # measured 2.04-2.11 m
    assert 0.5 < pose.tilt_deg < 4.0  # measured 1.9-2.3°: not exactly nadir
    assert pose.plane_rms_m < 0.015 and pose.plane_inliers > 0.35
    # the raft plane is z = 0 of the robot frame the pose defines
    pts = pose.camera.depth_to_points(bench.depth_m_of(raw))
    assert abs(np.nanmedian(pts[..., 2][np.abs(pts[..., 2]) < 0.02])) < 0.005


def test_tray_reference_holds_the_red_and_green_halves(bench):
    bgr, raw = _tray(bench, FIRST)
    ref = bench.tray_reference(bgr, bench.depth_m_of(raw))
    whole = ~ref.cut
    assert 38 <= whole.sum() <= 46
    red_u, green_u = ref.uv_px[whole & ref.red, 0], ref.uv_px[whole & ~ref.red, 0]
    assert len(red_u) >= 18 and len(green_u) >= 18
    assert np.median(red_u) < 320 < np.median(green_u)  # red-leaf lettuces on the left boards


def test_tray_characterizer_finds_most_plants_and_they_grow(bench, characterizer):
    """From the second date (03-16) to the fourth (03-24) the plants are found and their radii grow. The first
    date is not compared: its small plants sit on the cyan foam raft, which the colour mask still takes in
    (radii are inflated there — a known failure the bench reports)."""
    bgr0, raw0 = _tray(bench, FIRST)
    ref = bench.tray_reference(bgr0, bench.depth_m_of(raw0))
    bgr1, raw1 = _tray(bench, SECOND)
    early = bench.tray_date(characterizer, bgr1, raw1, ref, None)
    bgr2, raw2 = _tray(bench, LAST)
    last = bench.tray_date(characterizer, bgr2, raw2, ref, None)
    assert early["found_whole"] >= 25 and last["found_whole"] >= 25  # measured 34 and 32 of 42
    assert last["found_whole_red"] >= 10 and last["found_whole_green"] >= 10
    assert last["radius_m"]["median"] > 0.12  # measured 0.178 m
    assert last["radius_m"]["median"] > early["radius_m"]["median"] + 0.03  # measured 0.115 → 0.178 m


def test_cwfid_crop_radii_against_the_polygons(bench):
    from rowsight.detect.characterize import CharacterizerConfig, PlantCharacterizer

    root = shared_data("cwfid")
    overrides = bench.CWFID_VARIANTS["seedling priors (lengths / 10)"]
    ch = PlantCharacterizer(CharacterizerConfig(**overrides))
    per = []
    for name in ("002", "005", "006", "007", "008"):
        img = root / "images" / f"{name}_image.png"
        ann = root / "annotations" / f"{name}_annotation.yaml"
        if img.is_file() and ann.is_file():
            per.append(bench.cwfid_image(ch, img, ann, 0.2))
    assert per, "no CWFID images"
    cat = [np.concatenate([p[k][p["crop"]] for p in per]) for k in ("ref_r_px", "det_r_px", "centre_err_px")]
    s = bench.relative_errors(*cat)
    assert s["matched_fraction"] >= 0.5
    assert s["radius_pooled_rel"] < 0.6
    assert s["centre_rel_median"] < 0.5


@pytest.mark.parametrize(("poly", "centre", "radius"), [
    (np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]), (1.0, 1.0), np.sqrt(2.0)),
    (np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 3.0]]), (4.0 / 3.0, 1.0), np.hypot(8.0 / 3.0, 1.0)),
])
def test_polygon_centre_is_the_area_centroid_and_radius_the_farthest_vertex(poly, centre, radius):
    pytest.importorskip("rowsight.detect.characterize")
    bench = _bench()
    c, r = bench.polygon_centre_radius(poly)
    np.testing.assert_allclose(c, centre, atol=1e-9)
    assert r == pytest.approx(radius)
