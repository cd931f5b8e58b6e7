"""Random field looks: every look parameter of :class:`TopDownSimConfig` drawn from one seed.

A *look* is what a camera on another robot, in another field, would see differently: the crop's leaf
form and colour, growth stage and size, the soil's palette and texture, the camera's resolution, height
and lens, the number and spacing of rows, weeds, residue and light. :func:`random_look` draws all of it
from a look seed, independent of the run seed (which still draws the plant positions, the motion and
the noise), so ``look seeds × scenarios × run seeds`` is a benchmark grid that cannot be tuned to one
case. The motion, odometry and frame-rate fields are taken from *base* unchanged.

Ranges (uniform unless stated; :data:`LOOK_RANGES` lists them for reports):

* crop: one of :data:`~rowsight.sim.topdown.plants.CROP_SPECIES` (lettuce, cabbage, oakleaf, endive,
  spinach); growth stage 1.2-4, per-plant spread 0.15-0.6, size factor 0.8-1.3; leaf count factor
  0.75-1.35, leaf width factor 0.8-1.2; hue shift ±25°, saturation factor 0.7-1.3, value factor
  0.7-1.2, redrawn until every leaf colour has ``2G − R − B ≥ 40`` and a hue of 65-150°;
* camera: 640×480 … 1920×1080 (eight sizes, landscape 65 %, else portrait), height 0.8-2 m, lens 50-85°
  across the long side; redrawn until the mean crop is at least 24 px across;
* rows: 2, 3 or 4 in view (25/45/30 %; fewer when they do not fit, more when the footprint is wide),
  0.18-0.8 m apart and ≥ 1.05 × the mature diameter, spanning 30-100 % of the footprint width; 30 % of
  fields have one more row on each side when its centre lies outside the image (plants cut by the
  side edges); in-row spacing 1-2.2 × the
  mature diameter (≥ 1.3 × the current mean diameter, ≥ 0.12 m), jitter 5-25 mm, 0-15 % missing;
* weeds: none (15 %) or log-uniform 1-40 per m²; residue: none (65 %) or 10-100 pieces per m²;
* soil: a blend of two of :data:`~rowsight.sim.topdown.texture.SOIL_PALETTES` (loam, sandy, dark,
  reddish, chalk, peat, clay, laterite, silt) times a brightness factor 0.7-1.35 (log-uniform); wet
  (25 %: moisture 0.7-1) or drier (0.05-0.6); clods 12-70 mm, relief 0.1-0.55, grain 0.03-0.13;
  stony (20 %: 250-600 stones per m², 1.2-2.2× larger) or 10-250 per m²; raised-bed ridges (35 %:
  0.04-0.15);
* light: illumination drift 0.03-0.25, shadow strength 0.15-0.7, the robot's shadow (60 %), cloud
  shadows (50 %: 5-45 % of the ground), over-exposure gain 0-0.8 for 0-12 % of the time, vignetting
  0-0.35, exposure 0.5-8 ms, sensor noise σ 0.5-5, plant shadows 0.15-0.5, white-balance error σ
  0-2.5 % (at most the default look's: near-grey soils turn green under a stronger cast).
"""

from __future__ import annotations

import colorsys
import dataclasses
import math
from typing import Any

import numpy as np

from rowsight.sim.topdown.config import TopDownSimConfig
from rowsight.sim.topdown.field import crop_size_m
from rowsight.sim.topdown.plants import CROP_SPECIES, LeafStyle, make_geometry
from rowsight.sim.topdown.texture import SOIL_PALETTES

#: Landscape image sizes a look is drawn from (portrait looks swap them).
RESOLUTIONS: tuple[tuple[int, int], ...] = (
    (640, 480),
    (800, 600),
    (1024, 768),
    (1280, 720),
    (1280, 960),
    (1440, 1080),
    (1600, 900),
    (1920, 1080),
)

#: Human-readable ranges of the drawn parameters (for reports; the module docstring has the details).
LOOK_RANGES: dict[str, str] = {
    "crop": ", ".join(CROP_SPECIES),
    "growth_stage": "1.2-4 (spread 0.15-0.6)",
    "plant_size_scale": "0.8-1.3",
    "leaf colour": "hue ±25°, saturation ×0.7-1.3, value ×0.7-1.2 (2G−R−B ≥ 40, hue 65-150°)",
    "leaf form": "count ×0.75-1.35, width ×0.8-1.2",
    "resolution": "640×480 … 1920×1080, landscape 65 % / portrait",
    "camera_height_m": "0.8-2.0",
    "lens": "50-85° across the long side (crop ≥ 24 px)",
    "rows in view": "2 / 3 / 4 (25/45/30 %), +1 cut row each side in 30 % (centre outside the image)",
    "row spacing": "0.18-0.8 m, ≥ 1.05 × mature diameter, rows span 30-100 % of the footprint",
    "in-row spacing": "1-2.2 × mature diameter, ≥ 1.3 × mean diameter, ≥ 0.12 m",
    "weeds per m²": "0 (15 %) or 1-40 log-uniform",
    "residue per m²": "0 (65 %) or 10-100",
    "soil": "blend of 2 of 9 palettes × brightness 0.7-1.35; wet 25 %; stony 20 %; ridges 35 %",
    "light": "drift, shadows, clouds, over-exposure, vignetting, blur, noise, white balance",
}

#: The config fields :func:`random_look` sets (everything else comes from *base*).
LOOK_FIELDS: tuple[str, ...] = (
    "width_px",
    "height_px",
    "camera_height_m",
    "fx_px",
    "crop",
    "growth_stage",
    "growth_variation",
    "plant_size_scale",
    "leaf_count_scale",
    "leaf_width_scale",
    "leaf_hue_shift_deg",
    "leaf_saturation_scale",
    "leaf_value_scale",
    "rows_per_bed",
    "beds",
    "row_spacing_m",
    "plant_spacing_m",
    "position_jitter_m",
    "missing_rate",
    "weed_density_per_m2",
    "residue_density_per_m2",
    "soil_dry_bgr",
    "soil_moist_bgr",
    "soil_moisture",
    "soil_clod_size_m",
    "soil_clod_relief",
    "soil_grain",
    "stone_density_per_m2",
    "stone_size_scale",
    "soil_ridges",
    "sun_azimuth_rad",
    "illumination_variation",
    "shadow_strength",
    "robot_shadow",
    "cloud_shadows",
    "overexposure",
    "overexposure_fraction",
    "vignetting",
    "exposure_time_s",
    "noise_sigma",
    "plant_shadow_strength",
    "white_balance_spread",
)

_MIN_CROP_PX = 24.0
_MAX_ROW_SPACING_M = 0.8
_MIN_EXG = 40.0


def _exg(bgr: np.ndarray) -> float:
    b, g, r = (float(c) for c in bgr)
    return 2.0 * g - r - b


def leaves_are_green(species: str, style: LeafStyle, min_exg: float = _MIN_EXG) -> bool:
    """Whether every leaf colour of *species* in *style* is green enough for a vegetation index.

    Checks the leaves of three sample plants: the hue must lie between yellow-green and blue-green
    (65-150°) and the excess green ``2G − R − B`` (8-bit) be at least *min_exg*.
    """
    for seed in (1, 2, 3):
        g = make_geometry(species, 3.0, 0.06, 0.0, seed, style)
        for leaf in g.leaves:
            b, gg, r = (float(c) / 255.0 for c in leaf.colour_bgr)
            hue = 360.0 * colorsys.rgb_to_hsv(r, gg, b)[0]
            if _exg(leaf.colour_bgr) < min_exg or not 65.0 <= hue <= 150.0:
                return False
    return True


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _log_u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def random_look(seed: int, base: TopDownSimConfig | None = None) -> TopDownSimConfig:
    """A whole field look drawn from *seed*: crop, camera, rows, soil, weeds and light.

    Args:
        seed: Non-negative look seed; the same seed always gives the same config.
        base: Config the look is drawn on top of (its motion, odometry and frame rate are kept);
            default :class:`TopDownSimConfig`.

    Returns:
        ``base`` with every field of :data:`LOOK_FIELDS` replaced (validated like any config).

    Raises:
        ValueError: A negative or non-integer seed.
    """
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"look seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng([int(seed), 0x100C])
    look: dict[str, Any] = {}

    # ---------------------------------------------------------------- crop
    species = str(CROP_SPECIES[int(rng.integers(len(CROP_SPECIES)))])
    growth = _u(rng, 1.2, 4.0)
    spread = _u(rng, 0.15, 0.6)
    size_scale = _u(rng, 0.8, 1.3)
    count_scale, width_scale = _u(rng, 0.75, 1.35), _u(rng, 0.8, 1.2)
    style = LeafStyle(0.0, 1.0, 1.0, count_scale, width_scale)
    for _ in range(100):
        cand = LeafStyle(_u(rng, -25.0, 25.0), _u(rng, 0.7, 1.3), _u(rng, 0.7, 1.2), count_scale, width_scale)
        if leaves_are_green(species, cand):
            style = cand
            break
    look.update(
        crop=species,
        growth_stage=growth,
        growth_variation=spread,
        plant_size_scale=size_scale,
        leaf_count_scale=count_scale,
        leaf_width_scale=width_scale,
        leaf_hue_shift_deg=style.hue_shift_deg,
        leaf_saturation_scale=style.saturation_scale,
        leaf_value_scale=style.value_scale,
    )
    r_now = crop_size_m(species, growth, size_scale)  # mean leaf extent now
    r_big = crop_size_m(species, min(4.0, growth + 2.0 * spread), size_scale) * 1.07
    d_mature = 2.0 * crop_size_m(species, 4.0, size_scale)

    # ---------------------------------------------------------------- camera and rows
    n_view = int(rng.choice([2, 3, 4], p=[0.25, 0.45, 0.30]))
    extra_rows = bool(rng.random() < 0.3)
    spacing_u = _u(rng, 0.0, 1.0)
    s_min = max(0.18, 1.05 * d_mature)
    for _attempt in range(400):
        w, h = RESOLUTIONS[int(rng.integers(len(RESOLUTIONS)))]
        if rng.random() >= 0.65:
            w, h = h, w
        height = _u(rng, 0.8, 2.0)
        fov = math.radians(_u(rng, 50.0, 85.0))
        fx = (max(w, h) / 2.0) / math.tan(fov / 2.0)
        m_per_px = height / fx
        if 2.0 * r_now / m_per_px < _MIN_CROP_PX:
            continue
        across = w * m_per_px
        n = n_view
        while n > 2 and (n - 1) * s_min > across - r_big:
            n -= 1
        while n < 4 and 0.3 * (across - r_big) / (n - 1) > _MAX_ROW_SPACING_M:
            n += 1  # a very wide footprint sees more rows
        s_max = (across - r_big) / (n - 1)
        if s_max < s_min:
            continue
        n_view = n
        break
    else:  # pragma: no cover - the draws above always find a camera well before this
        w, h, height, fx, n_view, s_min, s_max = 810, 1080, 1.5, 1280.0, 2, 0.3, 0.3
    # Rows span 30-100 % of the footprint width (LettuceMOT: 32 %), at most 0.8 m apart.
    s_hi = max(min(s_max, _MAX_ROW_SPACING_M), s_min)
    s_lo = max(s_min, min(0.3 * s_max, s_hi))
    row_spacing = s_lo + spacing_u * (s_hi - s_lo)
    across_m = w * height / fx
    look.update(
        width_px=int(w),
        height_px=int(h),
        camera_height_m=height,
        fx_px=fx,
        # The extra rows' centres lie outside the image: their plants are at most half visible.
        rows_per_bed=n_view + (2 if extra_rows and (n_view + 1) * row_spacing / 2.0 >= across_m / 2.0 else 0),
        beds=1,
        row_spacing_m=row_spacing,
    )
    mean_gap = max(0.12, 2.6 * r_now, d_mature * _u(rng, 1.0, 2.2))
    half_band = mean_gap * _u(rng, 0.02, 0.1)
    look.update(
        plant_spacing_m=(mean_gap - half_band, mean_gap + half_band),
        position_jitter_m=_u(rng, 0.005, 0.025),
        missing_rate=_u(rng, 0.0, 0.15),
        weed_density_per_m2=0.0 if rng.random() < 0.15 else _log_u(rng, 1.0, 40.0),
        residue_density_per_m2=_u(rng, 10.0, 100.0) if rng.random() < 0.35 else 0.0,
    )

    # ---------------------------------------------------------------- soil
    names = list(SOIL_PALETTES)
    a, b = (names[int(i)] for i in rng.choice(len(names), size=2, replace=False))
    t = _u(rng, 0.0, 0.5)
    gain = _log_u(rng, 0.7, 1.35)

    def blend(k: int) -> tuple[float, float, float]:
        c = ((1.0 - t) * np.asarray(SOIL_PALETTES[a][k]) + t * np.asarray(SOIL_PALETTES[b][k])) * gain
        c = np.clip(c, 0.0, 255.0)
        return (float(c[0]), float(c[1]), float(c[2]))

    wet = bool(rng.random() < 0.25)
    stony = bool(rng.random() < 0.2)
    look.update(
        soil_dry_bgr=blend(0),
        soil_moist_bgr=blend(1),
        soil_moisture=_u(rng, 0.7, 1.0) if wet else _u(rng, 0.05, 0.6),
        soil_clod_size_m=_u(rng, 0.012, 0.07),
        soil_clod_relief=_u(rng, 0.1, 0.55),
        soil_grain=_u(rng, 0.03, 0.13),
        stone_density_per_m2=_u(rng, 250.0, 600.0) if stony else _u(rng, 10.0, 250.0),
        stone_size_scale=_u(rng, 1.2, 2.2) if stony else _u(rng, 0.7, 1.3),
        soil_ridges=_u(rng, 0.04, 0.15) if rng.random() < 0.35 else 0.0,
        sun_azimuth_rad=_u(rng, -math.pi, math.pi),
    )

    # ---------------------------------------------------------------- light
    look.update(
        illumination_variation=_u(rng, 0.03, 0.25),
        shadow_strength=_u(rng, 0.15, 0.7),
        robot_shadow=bool(rng.random() < 0.6),
        cloud_shadows=_u(rng, 0.05, 0.45) if rng.random() < 0.5 else 0.0,
        overexposure=_u(rng, 0.0, 0.8),
        overexposure_fraction=_u(rng, 0.0, 0.12),
        vignetting=_u(rng, 0.0, 0.35),
        exposure_time_s=_u(rng, 0.0005, 0.008),
        noise_sigma=_u(rng, 0.5, 5.0),
        plant_shadow_strength=_u(rng, 0.15, 0.5),
        white_balance_spread=_u(rng, 0.0, 0.025),
    )
    return dataclasses.replace(base or TopDownSimConfig(), **look)


def describe_look(cfg: TopDownSimConfig) -> str:
    """One line naming a config's look: crop and stage, camera, rows, soil, weeds.

    Example: ``endive st2.4 ×1.1 | 640×480 h1.31 m 2.6 mm/px | 3 rows 0.42 m, in-row 0.27 m |
    soil L62 wet stones 310/m² | weeds 12/m²``.
    """
    mpp_mm = 1e3 * cfg.camera_height_m / cfg.fx_px
    n = len(cfg.layout.rows_y_m)
    soil = ""
    if cfg.soil_dry_bgr is not None:
        bb, gg, rr = cfg.soil_dry_bgr
        soil = f"soil L{0.114 * bb + 0.587 * gg + 0.299 * rr:.0f}"
        if (cfg.soil_moisture or 0.0) >= 0.7:
            soil += " wet"
        if cfg.soil_ridges > 0:
            soil += " ridged"
    else:
        soil = "soil (seeded)"
    if cfg.stone_density_per_m2 is not None:
        soil += f" stones {cfg.stone_density_per_m2:.0f}/m²"
    if cfg.residue_density_per_m2 > 0:
        soil += f" residue {cfg.residue_density_per_m2:.0f}/m²"
    gap = sum(cfg.plant_spacing_m) / 2.0
    return (
        f"{cfg.crop} st{cfg.growth_stage:.1f} ×{cfg.plant_size_scale:.2f} | "
        f"{cfg.width_px}×{cfg.height_px} h{cfg.camera_height_m:.2f} m {mpp_mm:.1f} mm/px | "
        f"{n} rows {cfg.row_spacing_m:.2f} m, in-row {gap:.2f} m | {soil} | "
        f"weeds {cfg.weed_density_per_m2:.0f}/m²"
    )
