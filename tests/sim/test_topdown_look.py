"""Random looks: one seed is one whole, valid, green-crop field look; the ranges are covered; they render."""

from __future__ import annotations

import colorsys
import dataclasses
import math

import numpy as np
import pytest

from rowsight.core.config import from_mapping, to_mapping
from rowsight.sim.registry import SIMULATORS
from rowsight.sim.topdown import LOOK_FIELDS, TopDownSimConfig, TopDownSimulator, describe_look, random_look
from rowsight.sim.topdown.field import crop_size_m
from rowsight.sim.topdown.look import RESOLUTIONS
from rowsight.sim.topdown.plants import CROP_SPECIES, LeafStyle, make_geometry
from rowsight.sim.topdown.texture import SOIL_PALETTES

N_LOOKS = 48


@pytest.fixture(scope="module")
def looks() -> list[TopDownSimConfig]:
    return [random_look(s) for s in range(N_LOOKS)]


def test_a_look_is_a_pure_function_of_its_seed() -> None:
    a, b, c = random_look(11), random_look(11), random_look(12)
    assert a == b and a != c
    assert from_mapping(TopDownSimConfig, to_mapping(a)) == a  # survives sim.yaml / a --config file


def test_a_look_changes_only_look_fields_of_its_base() -> None:
    base = TopDownSimConfig(speed_range_mps=(0.2, 0.3), frame_rate_hz=15.0, odometry_scale_error=0.05)
    cfg = random_look(4, base)
    changed = {f.name for f in dataclasses.fields(cfg) if getattr(cfg, f.name) != getattr(base, f.name)}
    assert changed <= set(LOOK_FIELDS)
    assert (cfg.speed_range_mps, cfg.frame_rate_hz, cfg.odometry_scale_error) == ((0.2, 0.3), 15.0, 0.05)


@pytest.mark.parametrize("seed", [-1, 1.5, True])
def test_bad_look_seeds_are_refused(seed: object) -> None:
    with pytest.raises(ValueError, match="look seed"):
        random_look(seed)  # type: ignore[arg-type]


def _rows_in_view(cfg: TopDownSimConfig) -> int:
    half_across = cfg.width_px * cfg.camera_height_m / cfg.fx_px / 2.0
    return sum(abs(y) <= half_across for y in cfg.layout.rows_y_m)


def _long_side_fov_deg(cfg: TopDownSimConfig) -> float:
    return math.degrees(2.0 * math.atan(max(cfg.width_px, cfg.height_px) / 2.0 / cfg.fx_px))


def _mean_radius_m(cfg: TopDownSimConfig) -> float:
    return crop_size_m(cfg.crop, cfg.growth_stage, cfg.plant_size_scale)


def _luma(bgr: tuple[float, float, float]) -> float:
    return 0.114 * bgr[0] + 0.587 * bgr[1] + 0.299 * bgr[2]


# (what, check over all looks) — each a property the benchmark relies on.
COVERAGE = [
    ("every crop species", lambda cs: {c.crop for c in cs} == set(CROP_SPECIES)),
    ("landscape and portrait", lambda cs: {c.width_px > c.height_px for c in cs} == {True, False}),
    ("640×480 … 1920×1080 only", lambda cs: all(
        tuple(sorted((c.width_px, c.height_px), reverse=True)) in RESOLUTIONS for c in cs)),
    ("smallest and largest sizes drawn", lambda cs: {(640, 480), (1920, 1080)} <= {
        tuple(sorted((c.width_px, c.height_px), reverse=True)) for c in cs}),
    ("camera 0.8-2 m, spread over it", lambda cs: all(0.8 <= c.camera_height_m <= 2.0 for c in cs)
        and max(c.camera_height_m for c in cs) - min(c.camera_height_m for c in cs) > 0.9),
    ("plausible lenses (50-85° across the long side)", lambda cs: all(
        50.0 - 1e-9 <= _long_side_fov_deg(c) <= 85.0 + 1e-9 for c in cs)),
    ("2-4 rows in view, 3 or more often", lambda cs: all(2 <= _rows_in_view(c) <= 4 for c in cs)
        and sum(_rows_in_view(c) >= 3 for c in cs) >= 0.4 * len(cs) and any(_rows_in_view(c) == 2 for c in cs)),
    ("crops at least 24 px across", lambda cs: all(
        2 * _mean_radius_m(c) * c.fx_px / c.camera_height_m >= 24 - 1e-9 for c in cs)),
    ("seedlings and heading plants", lambda cs: min(c.growth_stage for c in cs) < 1.6
        and max(c.growth_stage for c in cs) > 3.6),
    ("much darker and much lighter soil", lambda cs: min(_luma(c.soil_dry_bgr) for c in cs) < 60
        and max(_luma(c.soil_dry_bgr) for c in cs) > 140),
    ("wet, stony, residue and weed-free fields occur", lambda cs: any(c.soil_moisture >= 0.7 for c in cs)
        and any(c.stone_density_per_m2 >= 250 for c in cs) and any(c.residue_density_per_m2 > 0 for c in cs)
        and any(c.weed_density_per_m2 == 0 for c in cs)),
    ("plants of mean size never touch in a row", lambda cs: all(
        sum(c.plant_spacing_m) / 2 >= 2.6 * _mean_radius_m(c) - 1e-9 for c in cs)),
]


@pytest.mark.parametrize(("what", "check"), COVERAGE, ids=[w for w, _ in COVERAGE])
def test_looks_cover_the_documented_ranges(looks: list[TopDownSimConfig], what: str, check) -> None:
    assert check(looks), what


def test_every_look_has_green_leaves(looks: list[TopDownSimConfig]) -> None:
    """What a vegetation index must see: excess green ≥ 40 and a hue between yellow- and blue-green."""
    for cfg in looks[:16]:
        geom = make_geometry(cfg.crop, cfg.growth_stage, 0.06, 0.0, 7, cfg.leaf_style)
        for leaf in geom.leaves:
            b, g, r = (float(v) for v in leaf.colour_bgr)
            assert 2 * g - r - b >= 40, describe_look(cfg)
            assert 65 <= 360 * colorsys.rgb_to_hsv(r / 255, g / 255, b / 255)[0] <= 150, describe_look(cfg)


@pytest.mark.parametrize(
    ("style", "expect_h_deg", "expect_s", "expect_v"),
    [
        (LeafStyle(), 0.0, 1.0, 1.0),
        (LeafStyle(hue_shift_deg=20.0), 20.0, 1.0, 1.0),
        (LeafStyle(hue_shift_deg=-15.0, saturation_scale=0.5), -15.0, 0.5, 1.0),
        (LeafStyle(value_scale=0.8), 0.0, 1.0, 0.8),
    ],
)
def test_leaf_style_shifts_hue_and_scales_saturation_and_value(
    style: LeafStyle, expect_h_deg: float, expect_s: float, expect_v: float
) -> None:
    bgr = (66.0, 156.0, 108.0)
    h0, s0, v0 = colorsys.rgb_to_hsv(bgr[2] / 255, bgr[1] / 255, bgr[0] / 255)
    b, g, r = style.colour(bgr)
    h1, s1, v1 = colorsys.rgb_to_hsv(r / 255, g / 255, b / 255)
    assert 360 * (h1 - h0) == pytest.approx(expect_h_deg, abs=1e-6)
    assert s1 == pytest.approx(s0 * expect_s) and v1 == pytest.approx(v0 * expect_v)
    assert (style.colour(bgr) is bgr) == (not style.recolours)  # neutral: untouched, bit for bit


def _leaf_shape(species: str, style: LeafStyle | None = None) -> tuple[float, float, int]:
    """Median width/length and solidity (area / hull area) of the outer leaves, and the leaf count."""
    import cv2

    g = make_geometry(species, 3.0, 0.07, 0.0, 3, style)
    aspects, solidity = [], []
    for leaf in g.leaves[1:9]:  # outer layer (leaf 0 is the crown disc)
        pts = leaf.polygon_m
        axis = pts.mean(axis=0) / np.linalg.norm(pts.mean(axis=0))  # leaves point away from the centre
        along, across = pts @ axis, pts @ np.array([-axis[1], axis[0]])
        aspects.append(float(np.ptp(across) / np.ptp(along)))
        p32 = leaf.polygon_m.astype(np.float32)
        solidity.append(cv2.contourArea(p32) / max(cv2.contourArea(cv2.convexHull(p32)), 1e-12))
    return float(np.median(aspects)), float(np.median(solidity)), len(g.leaves)


@pytest.mark.parametrize(
    ("species", "max_aspect", "max_solidity"),
    [("endive", 0.3, 0.99), ("oakleaf", 0.6, 0.88), ("spinach", 0.6, 0.92)],
)
def test_new_leaf_forms_differ_from_lettuce(species: str, max_aspect: float, max_solidity: float) -> None:
    aspect, solidity, _ = _leaf_shape(species)
    l_aspect, l_solidity, _ = _leaf_shape("lettuce")
    assert aspect <= max_aspect < l_aspect or solidity <= max_solidity < l_solidity


@pytest.mark.parametrize("species", CROP_SPECIES)
def test_crop_geometry_is_bounded_and_leaf_count_scales(species: str) -> None:
    g = make_geometry(species, 3.0, 0.07, 0.4, 5)
    pts = np.vstack([leaf.polygon_m for leaf in g.leaves])
    assert g.radius_m <= 0.07 * 1.05 and np.hypot(*pts.T).max() <= g.radius_m + 1e-6
    few = _leaf_shape(species, LeafStyle(count_scale=0.75))[2]
    many = _leaf_shape(species, LeafStyle(count_scale=1.35))[2]
    assert many > few
    narrow = _leaf_shape(species, LeafStyle(width_scale=0.8))[0]
    wide = _leaf_shape(species, LeafStyle(width_scale=1.2))[0]
    assert narrow < wide


# A tiny camera (101×135 px, the default footprint) keeps the rendering tests quick.
TINY = {"width_px": 101, "height_px": 135, "fx_px": 160.0}
_TINY_BASE: dict[str, np.ndarray] = {}


def _tiny_render(**overrides: object) -> np.ndarray:
    return TopDownSimulator(**{**TINY, **overrides}).run("straight", seed=2, frames=2).render(1)  # type: ignore[arg-type]


def _tiny_base() -> np.ndarray:
    if "img" not in _TINY_BASE:
        _TINY_BASE["img"] = _tiny_render()
    return _TINY_BASE["img"]


def test_explicit_soil_fields_equal_to_the_seeded_ones_render_the_same_bytes() -> None:
    s = TopDownSimulator(**TINY).run("straight", seed=2, frames=2).soil  # type: ignore[arg-type]
    pinned = _tiny_render(
        soil_dry_bgr=s.dry_bgr,
        soil_moist_bgr=s.moist_bgr,
        soil_moisture=s.moisture,
        soil_clod_size_m=s.clod_size_m,
        soil_clod_relief=s.clod_relief,
        soil_grain=s.grain,
        stone_density_per_m2=s.stone_density_per_m2,
        sun_azimuth_rad=s.sun_azimuth_rad,
    )
    np.testing.assert_array_equal(pinned, _tiny_base())


@pytest.mark.parametrize(
    "change",
    [
        {"stone_size_scale": 2.0},
        {"soil_ridges": 0.3},
        {"soil_dry_bgr": SOIL_PALETTES["peat"][0]},
        {"leaf_hue_shift_deg": 25.0, "leaf_value_scale": 0.7},
        {"plant_size_scale": 1.3},
        {"crop": "endive"},
    ],
    ids=lambda c: ",".join(c),
)
def test_each_look_field_changes_the_image(change: dict) -> None:
    assert np.abs(_tiny_render(**change).astype(int) - _tiny_base().astype(int)).mean() > 0.05


@pytest.mark.parametrize("look", [1, 6])
def test_a_random_look_renders_green_crops_inside_their_boxes(look: int) -> None:
    cfg = random_look(look)
    run = SIMULATORS.build("topdown", cfg).run("straight", seed=1, frames=4)
    img = run.render(2)
    assert img.shape == (cfg.height_px, cfg.width_px, 3)
    t = run.truth(2)
    crops = t.crops()
    assert len(crops) >= 3
    exg = 2 * img[..., 1].astype(int) - img[..., 2] - img[..., 0]
    green = exg > 50  # leaves are drawn with 2G − R − B ≥ 40 before light; soil sits near 0 (± casts, noise)
    inside = np.zeros(green.shape, bool)
    for x0, y0, x1, y1 in t.xyxy:  # crops and weeds
        inside[int(y0) : math.ceil(y1), int(x0) : math.ceil(x1)] = True
    assert green[inside].mean() > 0.2 and green[~inside].mean() < 0.02
    for x0, y0, x1, y1 in crops.xyxy[crops.visibility == 1.0]:  # every full crop box holds green
        assert green[int(y0) : math.ceil(y1), int(x0) : math.ceil(x1)].mean() > 0.2
