"""The learned radius correction: its features, the shipped model's clip and provenance, the characterizer's use."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.detect.characterize import CharacterizerConfig, PlantCharacterizer
from rowsight.detect.radius_model import (
    RADIUS_FEATURES,
    RadiusModel,
    radius_features,
    read_radius_info,
    shipped_radius_model,
)
from rowsight.train.radius import RESERVED_SEEDS

RELATIVE = ("r_vis", "feret", "q90", "r_all", "r_fit", "footprint", "height", "centre_sd")


def make_parts(n: int, **over: float) -> dict[str, np.ndarray]:
    base = {"r_vis": 0.11, "feret": 0.1, "q90": 0.095, "r_all": 0.12, "r_fit": 0.09, "occluded": 0.25,
            "footprint": 0.002, "cos_view": 0.8, "height": 0.05, "centre_sd": 0.001, "sectors": 0.9}
    base.update(over)
    return {k: np.full(n, v) for k, v in base.items()}


def test_features_are_ratios_to_the_radius_and_shares_as_given():
    f = radius_features(np.array([0.1, 0.2]), make_parts(2))
    assert f.shape == (2, len(RADIUS_FEATURES)) and f.dtype == np.float32
    col = {k: i for i, k in enumerate(RADIUS_FEATURES)}
    np.testing.assert_allclose(f[:, col["q90"]], [0.95, 0.475], rtol=1e-6)
    np.testing.assert_allclose(f[:, col["footprint"]], [0.02, 0.01], rtol=1e-6)
    for k in ("occluded", "cos_view", "sectors"):  # not scaled
        np.testing.assert_allclose(f[:, col[k]], make_parts(1)[k][0], rtol=1e-6)
    np.testing.assert_allclose(f[:, col["radius_m"]], [0.1, 0.2], rtol=1e-6)
    assert set(RELATIVE) | {"occluded", "cos_view", "sectors", "radius_m"} == set(RADIUS_FEATURES)
    assert radius_features(np.zeros(0), make_parts(0)).shape == (0, len(RADIUS_FEATURES))


def test_the_shipped_model_is_there_with_its_provenance_and_never_saw_a_bench_seed():
    path = shipped_radius_model()
    assert path is not None and path.stat().st_size < 2_000_000
    info = read_radius_info(path)
    assert info.features == RADIUS_FEATURES and 0 < info.max_change <= 0.2
    seeds = info.meta["seeds"]
    lo, hi = (int(v) for v in seeds.split("-"))
    assert not set(range(lo, hi + 1)) & RESERVED_SEEDS
    cv = info.meta["cross_validation"]
    assert cv["after"]["e_R_pct"] < cv["before"]["e_R_pct"]  # the correction earns its place out of fold
    assert info.meta["command"].startswith("rowsight train radius")


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_the_ratio_stays_within_its_clip_whatever_the_features(scale):
    model = RadiusModel()
    c = model.info.max_change
    rng = np.random.default_rng(0)
    x = (rng.random((50, len(RADIUS_FEATURES))) * scale).astype(np.float32)
    k = model.ratio(x)
    assert k.shape == (50,) and np.all(k >= 1 - c - 1e-12) and np.all(k <= 1 + c + 1e-12)


def test_rows_with_unknown_features_are_left_alone():
    model = RadiusModel()
    x = radius_features(np.array([0.1, 0.1]), make_parts(2))
    x[1, RADIUS_FEATURES.index("height")] = np.nan
    k = model.ratio(x)
    assert k[1] == 1.0 and np.isfinite(k[0])
    assert model.ratio(np.zeros((0, len(RADIUS_FEATURES)), np.float32)).shape == (0,)


def test_a_missing_model_or_bad_metadata_is_one_clear_error(tmp_path):
    with pytest.raises(InputError, match="radius model"):
        PlantCharacterizer(CharacterizerConfig(radius_model=str(tmp_path / "nope.onnx")))
    onnx = tmp_path / "m.onnx"
    shutil.copy(shipped_radius_model(), onnx)
    with pytest.raises(InputError, match="metadata"):
        RadiusModel(onnx)  # no JSON beside it
    meta = json.loads(shipped_radius_model().with_suffix(".json").read_text())
    (tmp_path / "m.json").write_text(json.dumps({**meta, "features": ["q90"]}))
    with pytest.raises(InputError, match="features"):
        RadiusModel(onnx)
    (tmp_path / "m.json").write_text(json.dumps({**meta, "max_change": 2}))
    with pytest.raises(InputError, match="max_change"):
        RadiusModel(onnx)
    (tmp_path / "m.json").write_text(json.dumps(meta))
    assert RadiusModel(onnx).info.max_change == meta["max_change"]


@pytest.fixture(scope="module")
def strips_frame(tmp_path_factory):
    from rowsight.sim.strips import simulate_strips

    scene = simulate_strips(300, out=tmp_path_factory.mktemp("strips") / "s", frames=1)
    return scene, scene.load(0)


def test_the_correction_moves_radii_within_its_clip_and_leaves_centres_and_classes_alone(strips_frame):
    scene, img = strips_frame
    on = PlantCharacterizer().characterize_full(img.rgb, scene.camera, nir=img.nir, red=img.red,
                                                depth_m=img.depth_m)
    off = PlantCharacterizer(replace(CharacterizerConfig(), radius_model="none")).characterize_full(
        img.rgb, scene.camera, nir=img.nir, red=img.red, depth_m=img.depth_m)
    assert len(on.plants) == len(off.plants) > 3
    np.testing.assert_array_equal(on.plants.xyz_m, off.plants.xyz_m)
    np.testing.assert_array_equal(on.radius_features, off.radius_features)  # features come before the correction
    assert np.isfinite(on.radius_features).all()
    k = np.asarray(on.plants.data["radius_m"]) / np.asarray(off.plants.data["radius_m"])
    c = RadiusModel().info.max_change
    assert np.all(np.abs(k - 1) <= c + 1e-9) and np.any(k != 1.0)
    sd_ratio = np.asarray(on.plants.data["radius_sd_m"]) / np.asarray(off.plants.data["radius_sd_m"])
    assert np.all(np.abs(sd_ratio - 1) <= c + 1e-9)


def test_without_depth_the_radius_is_not_corrected(strips_frame):
    scene, img = strips_frame
    on = PlantCharacterizer().characterize_full(img.rgb, scene.camera, nir=img.nir, red=img.red)
    off = PlantCharacterizer(replace(CharacterizerConfig(), radius_model="none")).characterize_full(
        img.rgb, scene.camera, nir=img.nir, red=img.red)
    assert len(on.plants) > 0
    np.testing.assert_array_equal(on.plants.data["radius_m"], off.plants.data["radius_m"])
