"""Where things stand: strips, rows, plants (species, size, nitrogen status), weeds, and the robot's stops."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rowsight.core.transforms import Pose2D
from rowsight.io.strips_scene import SMALL_DIAMETER_M, SPECIES
from rowsight.sim.strips.config import StripsSceneConfig

#: Margin of soil around the outermost plants, metres.
FIELD_MARGIN_M = 0.35
#: Robot speed between stops (m/s) and the stop's dwell range (s).
DRIVE_SPEED_MPS, DWELL_S = 0.25, (3.0, 6.0)


@dataclass(frozen=True)
class PlantSpec:
    """One plant to build: id, kind, stem position (field metres), canopy radius and height, nitrogen status.

    Attributes:
        id: Instance id (crops 1..N; weeds get ids above the crops' but render as instance 0).
        species: ``"cabbage"``, ``"red_cabbage"`` or ``"weed"``.
        xy_m: The stem on the soil, field metres.
        radius_m: Target canopy radius (the mesh is scaled to it exactly).
        height_m: Target canopy height.
        nitrogen: Nitrogen status in [0, 1] (1 = well fed); < 0.5 needs fertilizer.
        strip: Strip index (-1 for weeds).
        row: Row index over the field (-1 for weeds).
    """

    id: int
    species: str
    xy_m: tuple[float, float]
    radius_m: float
    height_m: float
    nitrogen: float
    strip: int
    row: int

    @property
    def needs_fertilizer(self) -> bool:
        return self.nitrogen < 0.5


@dataclass(frozen=True)
class Layout:
    """The field: strips (species, row ys), the plants, the field's size and the robot's lane (field y)."""

    strips: tuple[dict[str, object], ...]
    row_y_m: tuple[float, ...]
    plants: tuple[PlantSpec, ...]
    weeds: tuple[PlantSpec, ...]
    size_m: tuple[float, float]
    lane_y_m: float


def _strips(rng: np.random.Generator, cfg: StripsSceneConfig) -> tuple[list[dict[str, object]], list[float]]:
    n_rows = int(rng.integers(cfg.rows[0], cfg.rows[1] + 1))
    species = int(rng.integers(0, 2))
    strips: list[dict[str, object]] = []
    ys: list[float] = []
    y = FIELD_MARGIN_M
    while len(ys) < n_rows:
        k = min(int(rng.integers(1, 3)), n_rows - len(ys))
        spacing = float(rng.uniform(*cfg.row_spacing_m))
        rows = list(range(len(ys), len(ys) + k))
        for j in range(k):
            ys.append(y + j * spacing)
        strips.append({"index": len(strips), "species": SPECIES[species], "rows": rows,
                       "row_y_m": [round(ys[r], 6) for r in rows]})
        y = ys[-1] + spacing + float(rng.uniform(*cfg.strip_gap_m))
        species = 1 - species
    return strips, ys


def _radius(rng: np.random.Generator, cfg: StripsSceneConfig, growth: float) -> float:
    lo, hi = cfg.radius_m
    for _ in range(100):
        r = float(np.clip(rng.normal(lo + growth * (hi - lo), 0.3 * (hi - lo)), lo, hi))
        if abs(2 * r - SMALL_DIAMETER_M) >= cfg.threshold_margin_m:
            return r
    return hi


def field_length_m(cfg: StripsSceneConfig, frames: int) -> float:
    """Length of the planted field: the robot's stops plus what its camera sees ahead of the last one."""
    view_ahead = cfg.camera_height_m[1] * math.tan(math.radians(cfg.pitch_deg[1] + 27.0)) + cfg.mount_x_m
    return 0.6 + frames * cfg.stop_spacing_m[1] + max(view_ahead, 0.5) + 0.4


def draw_layout(rng: np.random.Generator, cfg: StripsSceneConfig, frames: int) -> Layout:
    """Strips across the field, plants along every row, weeds scattered, the robot's lane in the middle."""
    strips, ys = _strips(rng, cfg)
    length = field_length_m(cfg, frames)
    plants: list[PlantSpec] = []
    for s in strips:
        for r in s["rows"]:  # type: ignore[attr-defined]
            spacing = float(rng.uniform(*cfg.plant_spacing_m))
            growth = float(rng.uniform(0.25, 0.75))
            x = float(rng.uniform(0.15, 0.15 + spacing))
            wobble = float(rng.normal(0.0, 0.01))
            while x < length - 0.15:
                if rng.random() >= cfg.gap_rate:
                    j = cfg.planting_jitter_m
                    xy = (x + float(rng.uniform(-j, j)), ys[r] + wobble + float(rng.uniform(-j, j) * 0.6))
                    radius = _radius(rng, cfg, growth)
                    height = radius * float(rng.uniform(*cfg.height_fraction))
                    needy = rng.random() < cfg.needy_fraction
                    n = float(rng.uniform(0.05, 0.4) if needy else rng.uniform(0.6, 1.0))
                    plants.append(PlantSpec(len(plants) + 1, str(s["species"]), xy, radius, height, n,
                                            int(s["index"]), r))  # type: ignore[call-overload]
                x += spacing * float(rng.uniform(0.92, 1.08))
    width = ys[-1] + FIELD_MARGIN_M
    weeds: list[PlantSpec] = []
    for _ in range(int(rng.integers(cfg.weeds[0], cfg.weeds[1] + 1))):
        xy = (float(rng.uniform(0.1, length - 0.1)), float(rng.uniform(0.1, width - 0.1)))
        radius = float(rng.uniform(0.015, 0.05))
        weeds.append(PlantSpec(len(plants) + len(weeds) + 1, "weed", xy, radius,
                               radius * float(rng.uniform(0.3, 0.7)), 1.0, -1, -1))
    mid = len(ys) // 2
    lane = ys[mid] if len(ys) % 2 else (ys[mid - 1] + ys[mid]) / 2
    return Layout(tuple(strips), tuple(ys), tuple(plants), tuple(weeds), (length, width), lane)


def robot_stops(rng: np.random.Generator, cfg: StripsSceneConfig, frames: int, lane_y_m: float,
                start_x_m: float = 0.55) -> tuple[list[Pose2D], list[float]]:
    """The robot's pose and time at each stop: driving +x along its lane, a small wander in y and heading."""
    poses: list[Pose2D] = []
    times: list[float] = []
    x, t = start_x_m, 0.0
    dy = float(rng.uniform(-0.5, 0.5) * cfg.lateral_jitter_m)
    yaw_max = math.radians(cfg.yaw_jitter_deg)
    for k in range(frames):
        if k:
            step = float(rng.uniform(*cfg.stop_spacing_m))
            x += step
            t += step / DRIVE_SPEED_MPS + float(rng.uniform(*DWELL_S))
            dy = float(np.clip(dy + rng.normal(0.0, 0.3 * cfg.lateral_jitter_m), -cfg.lateral_jitter_m,
                               cfg.lateral_jitter_m))
        poses.append(Pose2D(x, lane_y_m + dy, float(rng.uniform(-yaw_max, yaw_max))))
        times.append(t)
    return poses, times
