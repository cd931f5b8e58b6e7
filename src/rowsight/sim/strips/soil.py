"""The soil: a reflectance raster over the field (texture, clods, moisture, stones) and the plants' cast shadows."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.sim.strips.plants import PlantMesh

#: Soil raster cell, metres (the camera's pixel on the soil is 1.4-4 mm; image-space grain adds the rest).
SOIL_CELL_M = 0.005


@dataclass(frozen=True, eq=False)
class Light:
    """The scene's light: sun direction (unit, towards the sun, field frame), direct and diffuse shares, lux."""

    sun: NDArray[np.float64]
    direct: float
    diffuse: float
    lux: float

    def horizontal(self) -> float:
        """Irradiance on unshaded horizontal soil (the normalisation of every shading factor)."""
        return self.diffuse + self.direct * float(self.sun[2])


@dataclass(frozen=True, eq=False)
class Soil:
    """Field-frame rasters: cell ``(row, col)`` has its centre at ``(x0 + col·cell, y0 + row·cell)``.

    Attributes:
        x0_m, y0_m, cell_m: The grid.
        layers: ``(H, W, 3)`` float32: brightness, stone share (0..1), light (1 = unshaded, lower in shadow).
        soil_refl: Base soil reflectance (5 channels: linear R, G, B, red band, NIR).
        stone_refl: Stones' reflectance (5 channels).
    """

    x0_m: float
    y0_m: float
    cell_m: float
    layers: NDArray[np.float32]
    soil_refl: NDArray[np.float64]
    stone_refl: NDArray[np.float64]

    def cells(self, xy_m: NDArray[np.float64]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Fractional ``(col, row)`` of field points ``(..., 2)`` (for ``cv2.remap``)."""
        return (((xy_m[..., 0] - self.x0_m) / self.cell_m).astype(np.float32),
                ((xy_m[..., 1] - self.y0_m) / self.cell_m).astype(np.float32))

    def reflectance(self, xy_m: NDArray[np.float64]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Soil reflectance ``(..., 5)`` and light factor ``(...)`` at field points ``(..., 2)``."""
        cx, cy = self.cells(xy_m)
        v = cv2.remap(self.layers, cx, cy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        bright, stone, light = v[..., 0:1], v[..., 1:2], v[..., 2]
        refl = (self.soil_refl.astype(np.float32) * (1 - stone) + self.stone_refl.astype(np.float32) * stone) * bright
        return refl, light


def _noise(rng: np.random.Generator, shape: tuple[int, int], scale_px: float) -> NDArray[np.float32]:
    small = (max(2, int(shape[0] / scale_px) + 2), max(2, int(shape[1] / scale_px) + 2))
    n = rng.standard_normal(small).astype(np.float32)
    return cv2.resize(n, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)


def draw_soil(rng: np.random.Generator, size_m: tuple[float, float], margin_m: float) -> Soil:
    """Soil over the field plus *margin_m* on every side: brightness at several scales, clods, stones."""
    c = SOIL_CELL_M
    x0, y0 = -margin_m, -margin_m
    shape = (math.ceil((size_m[1] + 2 * margin_m) / c), math.ceil((size_m[0] + 2 * margin_m) / c))
    bright = 1.0 + 0.10 * _noise(rng, shape, 0.6 / c) + 0.06 * _noise(rng, shape, 0.12 / c)
    bright += 0.05 * _noise(rng, shape, 0.025 / c) + 0.04 * rng.standard_normal(shape).astype(np.float32)
    clods = _noise(rng, shape, 0.012 / c)
    bright += 0.08 * np.tanh(2.0 * clods)
    stone = np.zeros(shape, np.float32)
    n_stones = int(rng.uniform(8, 30) * size_m[0] * size_m[1])
    for _ in range(n_stones):
        cx, cy = rng.uniform(0, shape[1]), rng.uniform(0, shape[0])
        a = rng.uniform(0.004, 0.025) / c
        cv2.ellipse(stone, ((float(cx), float(cy)), (float(a * 2), float(a * rng.uniform(1.0, 1.8))),
                            float(rng.uniform(0, 180))), float(rng.uniform(0.7, 1.0)), -1, cv2.LINE_AA)
    red = float(rng.uniform(0.15, 0.30))
    nir = float(np.clip(red * rng.uniform(1.1, 1.3), 0.20, 0.35))
    soil = np.array([red * rng.uniform(0.85, 1.0), red * rng.uniform(0.7, 0.8), red * rng.uniform(0.5, 0.65),
                     red, nir])
    g = rng.uniform(0.16, 0.28)
    stone_refl = np.array([g, g * 0.98, g * 0.95, g, g * rng.uniform(1.0, 1.1)])
    layers = np.stack([np.clip(bright, 0.5, 1.5), stone, np.ones(shape, np.float32)], axis=-1).astype(np.float32)
    return Soil(x0, y0, c, layers, soil, stone_refl)


def cast_shadows(soil: Soil, meshes: list[PlantMesh], light: Light) -> Soil:
    """Soil with the plants' shadows: every facet projected along the sun onto the ground, softened a little."""
    shape = soil.layers.shape[:2]
    mask = np.zeros(shape, np.uint8)
    s = light.sun
    shift = 2
    for m in meshes:
        v = m.tris
        g = v[..., :2] - v[..., 2:3] * (s[:2] / s[2])
        px = np.rint(np.stack([(g[..., 0] - soil.x0_m) / soil.cell_m, (g[..., 1] - soil.y0_m) / soil.cell_m],
                              axis=-1) * (1 << shift)).astype(np.int32)
        for tri in px:
            cv2.fillConvexPoly(mask, tri, 255, cv2.LINE_8, shift)
    soft = cv2.GaussianBlur(mask.astype(np.float32) / 255.0, (0, 0), 0.004 / soil.cell_m)
    lit = (light.diffuse + light.direct * float(s[2]) * (1.0 - soft)) / light.horizontal()
    layers = soil.layers.copy()
    layers[..., 2] = lit
    return Soil(soil.x0_m, soil.y0_m, soil.cell_m, layers, soil.soil_refl, soil.stone_refl)


def draw_light(rng: np.random.Generator, lux_range: tuple[float, float],
               elevation_deg: tuple[float, float]) -> Light:
    """The day's light: illuminance (log-uniform), the sun's elevation and azimuth, cloudiness."""
    lux = float(math.exp(rng.uniform(math.log(lux_range[0]), math.log(lux_range[1]))))
    el = math.radians(rng.uniform(*elevation_deg))
    az = rng.uniform(0, 2 * math.pi)
    sun = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    cloud = float(np.clip(1.0 - lux / 100000.0 + rng.normal(0, 0.1), 0.15, 0.95))  # dull days: soft shadows
    return Light(sun, 1.0 - cloud, 0.25 + cloud, lux)
