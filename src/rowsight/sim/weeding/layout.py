"""Where the plants of a weeding scene stand: crop rows on a jittered 250 mm grid and weeds of several kinds."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from rowsight.sim.weeding.config import WeedingSceneConfig

#: Weed kinds and how often each is drawn.
WEED_KINDS: tuple[str, ...] = ("broadleaf", "grass", "purslane", "seedling")
_WEED_P = (0.3, 0.25, 0.2, 0.25)
#: Kinds that fall apart into several pieces in the top view (thin pale blades, non-green stems).
FRAGMENTING_KINDS: frozenset[str] = frozenset({"grass", "purslane"})
#: ``kind → ((min, max) radius, (min, max) height)`` of the weeds, metres.
WEED_SIZES: Mapping[str, tuple[tuple[float, float], tuple[float, float]]] = MappingProxyType({
    "broadleaf": ((0.015, 0.05), (0.015, 0.11)),
    "grass": ((0.035, 0.08), (0.03, 0.15)),
    "purslane": ((0.03, 0.06), (0.012, 0.04)),
    "seedling": ((0.007, 0.015), (0.008, 0.03)),
})


@dataclass(frozen=True)
class PlantSpec:
    """One plant to draw.

    Attributes:
        id: Instance id (1, 2, ...: crops first, then weeds).
        plant_class: ``"crop"`` or ``"weed"``.
        kind: Crop species or one of :data:`WEED_KINDS`.
        xy_m: Stem position, gantry metres.
        size_m: Target leaf radius, metres (the drawn radius is at most about this).
        height_m: Height of the highest leaf above the soil, metres.
        yaw_rad: Rotation of the plant.
        seed: Seed of its leaves.
        hue_shift_deg, saturation_scale, value_scale: Tint of a crop (per plant variety).
    """

    id: int
    plant_class: str
    kind: str
    xy_m: tuple[float, float]
    size_m: float
    height_m: float
    yaw_rad: float
    seed: int
    hue_shift_deg: float = 0.0
    saturation_scale: float = 1.0
    value_scale: float = 1.0


def _crops(rng: np.random.Generator, cfg: WeedingSceneConfig, patch_m: tuple[float, float],
           x_range: tuple[float, float]) -> list[PlantSpec]:
    cx = patch_m[0] / 2 + rng.uniform(-1, 1) * cfg.row_offset_m
    cy = patch_m[1] / 2 + rng.uniform(-1, 1) * cfg.row_offset_m
    a = math.radians(rng.uniform(-1, 1) * cfg.row_angle_deg)
    ca, sa = math.cos(a), math.sin(a)
    out: list[PlantSpec] = []
    n_along = math.ceil((x_range[1] - x_range[0]) / cfg.plant_spacing_m) + 2
    for r in range(cfg.rows):
        v = (r - (cfg.rows - 1) / 2) * cfg.row_spacing_m
        for k in range(-n_along, n_along):
            u = (k + 0.5) * cfg.plant_spacing_m
            rr, th = cfg.planting_jitter_m * math.sqrt(rng.random()), rng.uniform(0, 2 * math.pi)
            x = cx + u * ca - v * sa + rr * math.cos(th)
            y = cy + u * sa + v * ca + rr * math.sin(th)
            d = rng.uniform(*cfg.crop_diameter_m)
            t = (d - cfg.crop_diameter_m[0]) / max(cfg.crop_diameter_m[1] - cfg.crop_diameter_m[0], 1e-9)
            h = cfg.crop_height_m[0] + (cfg.crop_height_m[1] - cfg.crop_height_m[0]) * float(
                np.clip(t + rng.normal(0, 0.25), 0, 1))
            tint = (rng.uniform(-8, 8), rng.uniform(0.85, 1.15), rng.uniform(0.9, 1.1))
            yaw, seed, missing = rng.uniform(0, 2 * math.pi), int(rng.integers(2**31 - 1)), rng.random()
            if missing < cfg.missing_rate or not x_range[0] - d / 2 < x < x_range[1] + d / 2:
                continue
            out.append(PlantSpec(len(out) + 1, "crop", cfg.crop, (x, y), d / 2, h, yaw, seed, *tint))
    return out


def _in_workspace(xy: tuple[float, float], patch_m: tuple[float, float]) -> bool:
    return 0.0 <= xy[0] <= patch_m[0] and 0.0 <= xy[1] <= patch_m[1]


def _weed_xy(rng: np.random.Generator, cfg: WeedingSceneConfig, crops: list[PlantSpec], radius: float,
             patch_m: tuple[float, float]) -> tuple[float, float]:
    """A weed position: near a crop (intra-row), near the workspace border, or anywhere between the crops."""
    u = rng.random()
    inside = [c for c in crops if _in_workspace(c.xy_m, patch_m)]
    if u < cfg.intra_row_weed_fraction and inside:
        c = inside[int(rng.integers(len(inside)))]
        ang = rng.choice([0.0, math.pi]) + rng.normal(0.0, 0.5)
        dist = c.size_m + 0.5 * radius + rng.uniform(0.015, 0.045)
        return c.xy_m[0] + dist * math.cos(ang), c.xy_m[1] + dist * math.sin(ang)
    if u < cfg.intra_row_weed_fraction + cfg.border_weed_fraction:
        side, along, off = int(rng.integers(4)), rng.uniform(0.0, 1.0), rng.uniform(-0.06, 0.06)
        x = along * patch_m[0] if side < 2 else (off if side == 2 else patch_m[0] - off)
        y = along * patch_m[1] if side >= 2 else (off if side == 0 else patch_m[1] - off)
        return x, y
    xy = (0.4, 0.4)
    for _ in range(30):
        xy = (rng.uniform(0.03, patch_m[0] - 0.03), rng.uniform(0.03, patch_m[1] - 0.03))
        if all(math.dist(xy, c.xy_m) > c.size_m + 0.5 * radius for c in crops):
            break
    return xy


def draw_layout(rng: np.random.Generator, cfg: WeedingSceneConfig, patch_m: tuple[float, float],
                x_range: tuple[float, float]) -> list[PlantSpec]:
    """Crops (rows along gantry x, continuing over *x_range*) then weeds, ids 1, 2, ...

    Every scene with four or more weeds has at least one grass and one purslane-like weed.
    """
    crops = _crops(rng, cfg, patch_m, x_range)
    n = int(rng.integers(cfg.weeds[0], cfg.weeds[1] + 1))
    kinds = list(rng.choice(WEED_KINDS, size=n, p=_WEED_P))
    if n >= 4:
        kinds[0], kinds[1] = "grass", "purslane"
        rng.shuffle(kinds)
    out = list(crops)
    for kind in kinds:
        (r0, r1), (h0, h1) = WEED_SIZES[str(kind)]
        radius, height = rng.uniform(r0, r1), rng.uniform(h0, h1)
        xy = _weed_xy(rng, cfg, crops, radius, patch_m)
        out.append(PlantSpec(len(out) + 1, "weed", str(kind), (float(xy[0]), float(xy[1])), radius, height,
                             rng.uniform(0, 2 * math.pi), int(rng.integers(2**31 - 1))))
    return out
