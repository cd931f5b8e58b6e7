"""The simulated weeding scene: determinism, ground truth that agrees with the images, depth, fragments, rows."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowsight.core.config import from_mapping
from rowsight.core.errors import ConfigError
from rowsight.io.weeding_scene import CROP_CLASS, SOIL_CLASS, WEED_CLASS, WeedingScene
from rowsight.sim.weeding import FRAGMENTING_KINDS, WeedingSceneConfig, simulate_weeding
from rowsight.sim.weeding.plants import GREEN, NON_GREEN
from rowsight.sim.weeding.world import World


@pytest.fixture(scope="module")
def scenes(tmp_path_factory) -> dict[str, WeedingScene]:
    root = tmp_path_factory.mktemp("weeding")
    return {name: simulate_weeding(seed, out=root / name) for name, seed in (("a", 3), ("b", 3), ("c", 4))}


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_the_same_seed_gives_byte_identical_files(scenes):
    a, b = _files(scenes["a"].path), _files(scenes["b"].path)
    assert set(a) == {"scene.json", "world.npz", "top/rgb.png", "top/depth.png", "gt/plants.json",
                      "gt/instances.png", "gt/classes.png"}
    assert a == b


def test_different_seeds_give_different_scenes(scenes):
    a, c = scenes["a"], scenes["c"]
    assert not np.array_equal(a.top.rgb, c.top.rgb)
    assert [p.stem_xy_m for p in a.ground_truth] != [p.stem_xy_m for p in c.ground_truth]
    assert a.top.camera.T_robot_camera.matrix().tolist() != c.top.camera.T_robot_camera.matrix().tolist()


@pytest.mark.parametrize(
    "mapping, fragment",
    [
        ({"weeds_total": 3}, "unknown key"),
        ({"weeds": [9, 2]}, "min <= max"),
        ({"cell_m": 0.0001}, "cell_m"),
        ({"illuminance_lux": [10.0, 1000.0]}, "illuminance_lux"),
        ({"crop": "tomato"}, "crop"),
        ({"intra_row_weed_fraction": 0.8, "border_weed_fraction": 0.5}, "<= 1"),
    ],
)
def test_config_refuses_unknown_keys_and_values_out_of_range(mapping, fragment):
    with pytest.raises(ConfigError, match=fragment):
        from_mapping(WeedingSceneConfig, mapping, where="cfg.yaml")


@pytest.mark.parametrize("name", ["a", "c"])
def test_instances_classes_and_plants_agree(scenes, name):
    sc = scenes[name]
    gt = {p.id: p for p in sc.ground_truth}
    ids, counts = np.unique(sc.instances, return_counts=True)
    seen = dict(zip(ids.tolist(), counts.tolist(), strict=True))
    seen.pop(0, None)
    assert set(seen) <= set(gt)
    for pid, plant in gt.items():
        assert plant.pixels == seen.get(pid, 0)
        mask = (sc.instances == pid).astype(np.uint8)
        assert plant.fragments == (cv2.connectedComponents(mask, connectivity=8)[0] - 1 if plant.pixels else 0)
    lut = np.zeros(max(gt) + 1, np.uint8)
    for p in gt.values():
        lut[p.id] = CROP_CLASS if p.is_crop else WEED_CLASS
    np.testing.assert_array_equal(sc.classes, lut[sc.instances])
    assert set(np.unique(sc.classes).tolist()) == {SOIL_CLASS, WEED_CLASS, CROP_CLASS}


def _inside(p, margin: float = 0.0) -> bool:
    return -margin <= p.stem_xy_m[0] <= 0.8 + margin and -margin <= p.stem_xy_m[1] <= 0.8 + margin


@pytest.mark.parametrize("name", ["a", "c"])
def test_crops_stand_in_three_rows_250_mm_apart(scenes, name):
    crops = [p for p in scenes[name].ground_truth if p.is_crop]
    inside = [p for p in crops if _inside(p)]
    assert 9 <= len(inside) <= 14
    xy = np.array(sorted(p.stem_xy_m for p in crops), dtype=float)
    # rows run along gantry x, a few degrees off: group the crops by y, then fit a line per row
    order = np.argsort(xy[:, 1])
    breaks = np.nonzero(np.diff(xy[order, 1]) > 0.1)[0] + 1
    rows = [xy[idx] for idx in np.split(order, breaks)]
    assert len(rows) == 3
    fits = [np.polyfit(r[:, 0], r[:, 1], 1) for r in rows]
    slopes = [f[0] for f in fits]
    assert max(abs(math.degrees(math.atan(a))) for a in slopes) < 4 and np.ptp(slopes) < 0.05
    for r, f in zip(rows, fits, strict=True):
        assert np.abs(r[:, 1] - np.polyval(f, r[:, 0])).max() < 0.03  # planting jitter ±15 mm
        steps = np.diff(np.sort(r[:, 0])) * math.cos(math.atan(f[0])) / 0.25
        assert np.all(np.abs(steps - np.round(steps)) < 0.2) and np.all(np.round(steps) >= 1)
    centre_x = 0.4
    spacing = np.diff([np.polyval(f, centre_x) for f in fits])
    np.testing.assert_allclose(spacing, 0.25, atol=0.02)


@pytest.mark.parametrize("name", ["a", "c"])
def test_weeds_of_every_kind_near_crops_low_and_at_the_border(scenes, name):
    gt = scenes[name].ground_truth
    weeds = [p for p in gt if not p.is_crop]
    crops = [p for p in gt if p.is_crop]
    assert 6 <= len(weeds) <= 20
    assert {"grass", "purslane"} <= {p.kind for p in weeds}
    assert any(p.height_m < 0.05 for p in weeds)
    near = [w for w in weeds if any(math.dist(w.stem_xy_m, c.stem_xy_m) < c.radius_m + 0.05 for c in crops)]
    assert near
    assert all(_inside(p, 0.15) for p in weeds) and any(not _inside(p, -0.06) for p in weeds)
    for p in gt:
        assert p.radius_m > 0 and p.height_m > 0 and abs(p.soil_z_m) < 0.03


def test_grass_and_purslane_fall_apart_into_pieces_in_the_top_view(scenes):
    frag = [p for name in ("a", "c") for p in scenes[name].ground_truth if p.kind in FRAGMENTING_KINDS and p.pixels]
    assert len(frag) >= 4
    assert sum(p.fragments >= 2 for p in frag) >= 0.8 * len(frag)
    rosettes = [p for name in ("a", "c") for p in scenes[name].ground_truth
                if p.kind in ("lettuce", "broadleaf") and p.pixels > 200]
    assert sum(p.fragments == 1 for p in rosettes) >= 0.9 * len(rosettes)


@pytest.mark.parametrize("name", ["a", "c"])
def test_soil_depth_backprojects_to_the_soil_height(scenes, name):
    sc = scenes[name]
    world = World.load(sc.world_path)
    soil = cv2.erode((sc.classes == SOIL_CLASS).astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    soil &= np.isfinite(sc.top.depth_m)
    vv, uu = np.nonzero(soil)
    pick = np.random.default_rng(0).choice(len(uu), 4000, replace=False)
    uv = np.column_stack([uu[pick], vv[pick]]).astype(float)
    pts = sc.top.camera.backproject(uv, sc.top.depth_m[vv[pick], uu[pick]])
    g = world.grid
    cols = np.rint((pts[:, 0] - g.x0_m) / g.cell_m).astype(int)
    rows = np.rint((pts[:, 1] - g.y0_m) / g.cell_m).astype(int)
    err = pts[:, 2] - world.z_m[rows, cols]
    # σ ≈ 2.5 mm at 1 m plus the 1 mm quantisation; stones and clod edges give a few larger errors
    assert abs(np.median(err)) < 0.001 and np.percentile(np.abs(err), 50) < 0.003
    assert np.percentile(np.abs(err), 95) < 0.008


@pytest.mark.parametrize("name", ["a", "c"])
def test_depth_has_holes_but_mostly_valid_values_in_range(scenes, name):
    d = scenes[name].top.depth_m
    valid = np.isfinite(d)
    assert 0.85 < valid.mean() < 0.999
    assert 0.8 < np.nanmin(d) and np.nanmax(d) < 1.6
    # the stereo occlusion band: holes just left of the tallest crops' tops
    crops = [p for p in scenes[name].ground_truth if p.is_crop and p.pixels > 2000 and p.height_m > 0.06]
    near_edges = 0
    for p in crops:
        mask = (scenes[name].instances == p.id).astype(np.uint8)
        ring = cv2.dilate(mask, np.ones((1, 9), np.uint8), anchor=(8, 0)) & (1 - mask)
        near_edges += int((~valid & (ring > 0)).sum())
    assert not crops or near_edges > 0


def test_purslane_stems_are_not_green_but_raised_above_the_soil(scenes):
    world = World.load(scenes["a"].world_path)
    purslane = [p.id for p in scenes["a"].ground_truth if p.kind == "purslane"]
    sprites = [s for s in world.sprites if s.plant_id in purslane]
    assert sprites
    for s in sprites:
        stems = s.material == NON_GREEN
        assert stems.sum() > 20 and (s.material == GREEN).sum() > 20
        assert 0.003 <= s.height_m[stems].min() and s.height_m[stems].max() <= 0.008
        rgb = s.rgb[stems].astype(int)
        assert np.all(rgb[:, 0] > rgb[:, 1])  # reddish-brown: never green
    green = world.green_owner()
    assert not np.isin(green[world.material == NON_GREEN], purslane).any()
