"""Plants as 3-D raster sprites on the world grid: colour, height above the soil, material, ground shading.

Rosettes (the crop, broadleaf weeds, seedlings) reuse the top-down simulator's leaf geometry and sprite
renderer (:mod:`rowsight.sim.topdown.plants`) for their colour and outline; their height is a dome over the
outline. Grasses and purslane-like weeds are drawn here, because what matters about them is what is *not*
green: a grass is a few thin blades from one base whose lower part is a pale sheath, so from above only the
green blade ends show as separate pieces; a purslane is fleshy leaf clusters on reddish-brown prostrate stems
raised a few millimetres above the soil, so the clusters look like separate plants in colour but the stems
show in depth.

Materials: :data:`SOIL` (0, not part of the plant), :data:`GREEN` (leaf tissue: what colour segmentation
should find, and what ``gt/instances.png`` marks), :data:`NON_GREEN` (sheaths, stems), :data:`STONE` (soil).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.sim.topdown.plants import LeafStyle, make_geometry, render_sprite
from rowsight.sim.weeding.layout import PlantSpec

SOIL, GREEN, NON_GREEN, STONE = 0, 1, 2, 3
_FIX = 16  # fixed-point factor of cv2 drawing with shift=4


@dataclass(frozen=True, eq=False)
class Sprite3D:
    """One plant rasterised at world cells ``[top, top+h) × [left, left+w)`` (rows along y, columns along x).

    Attributes:
        plant_id: The plant's instance id.
        top: First world row.
        left: First world column.
        rgb: ``(h, w, 3)`` uint8 albedo (RGB) where ``material > 0``.
        height_m: ``(h, w)`` float32 height above the local soil, metres, where ``material > 0``.
        material: ``(h, w)`` uint8 :data:`GREEN`, :data:`NON_GREEN`, or 0 outside the plant.
        shade: ``(h, w)`` uint8 darkening of what lies under and beside the plant (its cast shadow), 0-255.
    """

    plant_id: int
    top: int
    left: int
    rgb: NDArray[np.uint8]
    height_m: NDArray[np.float32]
    material: NDArray[np.uint8]
    shade: NDArray[np.uint8]


def _centre(spec: PlantSpec, x0: float, y0: float, cell: float) -> tuple[float, float]:
    """The stem in world pixel coordinates ``(row, col)``."""
    return (spec.xy_m[1] - y0) / cell, (spec.xy_m[0] - x0) / cell


def _rosette(spec: PlantSpec, x0: float, y0: float, cell: float, light: tuple[float, float]) -> Sprite3D:
    species = spec.kind if spec.plant_class == "crop" else "broadleaf"
    growth = float(np.clip(1.5 + 2.5 * (spec.size_m - 0.025) / 0.05, 1.0, 4.0)) if spec.plant_class == "crop" else 2.0
    style = LeafStyle(spec.hue_shift_deg, spec.saturation_scale, spec.value_scale)
    geom = make_geometry(species, growth, spec.size_m, spec.yaw_rad, spec.seed, style)
    row, col = _centre(spec, x0, y0, cell)
    sp = render_sprite(geom, row, col, cell, light, shadow_strength=0.3)
    alpha = sp.alpha
    inside = alpha > 0.5
    bgr = sp.colour / np.maximum(alpha, 1e-3)[..., None]
    h, w = alpha.shape
    yy, xx = np.mgrid[0:h, 0:w]
    r = np.hypot(yy + sp.top - row, xx + sp.left - col) * cell / max(geom.radius_m, 1e-6)
    base = 0.15 if spec.plant_class == "crop" else 0.3
    # a dome from the outer leaf tips (base · height) to the heart; smooth at the cell scale, so a camera beside
    # the plant sees a closed surface
    height = spec.height_m * (base + (1 - base) * (1 - np.clip(r, 0, 1) ** 2))
    return Sprite3D(spec.id, sp.top, sp.left, np.clip(bgr[..., ::-1], 0, 255).astype(np.uint8),
                    np.where(inside, height, 0).astype(np.float32), inside.astype(np.uint8) * GREEN,
                    np.clip(sp.shadow * 255, 0, 255).astype(np.uint8))


class _Canvas:
    """A square sprite canvas around a stem; strokes are max-height composited."""

    def __init__(self, spec: PlantSpec, x0: float, y0: float, cell: float) -> None:
        self.cell = cell
        self.row, self.col = _centre(spec, x0, y0, cell)
        half = math.ceil(spec.size_m * 1.1 / cell) + 4
        self.top, self.left = math.floor(self.row) - half, math.floor(self.col) - half
        n = 2 * half + 1
        self.rgb = np.zeros((n, n, 3), np.uint8)
        self.height = np.zeros((n, n), np.float32)
        self.material = np.zeros((n, n), np.uint8)
        self._mask = np.zeros((n, n), np.uint8)

    def px(self, xy_m: NDArray[np.float64]) -> NDArray[np.int32]:
        """Metres relative to the stem → fixed-point canvas ``(x, y)``."""
        pts = np.column_stack([self.col - self.left + xy_m[:, 0] / self.cell,
                               self.row - self.top + xy_m[:, 1] / self.cell])
        return np.round(pts * _FIX).astype(np.int32)

    def fill(self, poly_m: NDArray[np.float64], rgb: NDArray[np.float64], height_m: float, material: int) -> None:
        self._mask[:] = 0
        cv2.fillPoly(self._mask, [self.px(poly_m)], 1, cv2.LINE_8, 4)
        m = (self._mask > 0) & (self.height <= height_m)
        self.rgb[m] = np.clip(rgb, 0, 255).astype(np.uint8)
        self.height[m] = height_m
        self.material[m] = material

    def sprite(self, plant_id: int, light: tuple[float, float]) -> Sprite3D:
        occ = (self.material > 0).astype(np.float32)
        lx, ly = light
        M = np.float32([[1, 0, -lx * 2.0], [0, 1, -ly * 2.0]])
        shade = cv2.GaussianBlur(cv2.warpAffine(occ, M, occ.shape[::-1]), (0, 0), 1.5) * 0.3
        return Sprite3D(plant_id, self.top, self.left, self.rgb, self.height, self.material,
                        np.clip(shade * 255, 0, 255).astype(np.uint8))


def _strip(length: float, w0: float, w1: float, u0: float, u1: float, bend: float, ang: float) -> NDArray[np.float64]:
    """Quad of a blade between relative positions *u0* and *u1* (widths taper from *w0* to *w1*)."""
    u = np.array([u0, u1])
    x, y = u * length, bend * length * u * u
    half = (w0 + (w1 - w0) * u) / 2
    pts = np.array([[x[0], y[0] - half[0]], [x[1], y[1] - half[1]], [x[1], y[1] + half[1]], [x[0], y[0] + half[0]]])
    c, s = math.cos(ang), math.sin(ang)
    return pts @ np.array([[c, s], [-s, c]])


def _grass(spec: PlantSpec, x0: float, y0: float, cell: float, light: tuple[float, float]) -> Sprite3D:
    rng = np.random.default_rng(spec.seed)
    cv = _Canvas(spec, x0, y0, cell)
    green = np.array([rng.uniform(60, 105), rng.uniform(135, 175), rng.uniform(45, 80)])
    pale = np.array([205.0, 198.0, 160.0]) * rng.uniform(0.85, 1.0)
    n = int(rng.integers(3, 8))
    phase = rng.uniform(0, 2 * math.pi)
    segs = 12
    for k in range(n):
        ang = phase + 2 * math.pi * k / n + rng.normal(0, 0.25)
        length = spec.size_m * rng.uniform(0.75, 1.0)
        w0, bend = rng.uniform(0.0035, 0.005), rng.normal(0.0, 0.12)
        u_pale = rng.uniform(0.3, 0.45)
        tint = rng.uniform(0.9, 1.1)
        for i in range(segs):
            u0, u1 = i / segs, (i + 1) / segs
            um = (u0 + u1) / 2
            h = spec.height_m * math.sin(0.8 * math.pi * um) / math.sin(0.8 * math.pi * 0.625)
            poly = _strip(length, w0, w0 * 0.5, u0, u1 + 0.02, bend, ang)
            is_pale = um < u_pale
            cv.fill(poly, pale if is_pale else green * tint, min(h, spec.height_m), NON_GREEN if is_pale else GREEN)
    t = np.linspace(0, 2 * math.pi, 12, endpoint=False)
    cv.fill(np.column_stack([np.cos(t), np.sin(t)]) * 0.003, pale * 0.9, spec.height_m * 0.15, NON_GREEN)
    return cv.sprite(spec.id, light)


def _purslane(spec: PlantSpec, x0: float, y0: float, cell: float, light: tuple[float, float]) -> Sprite3D:
    rng = np.random.default_rng(spec.seed)
    cv = _Canvas(spec, x0, y0, cell)
    stem_rgb = np.array([rng.uniform(110, 140), rng.uniform(45, 65), rng.uniform(35, 50)])
    leaf_rgb = np.array([rng.uniform(55, 90), rng.uniform(115, 150), rng.uniform(35, 65)])
    n = int(rng.integers(3, 6))
    phase = rng.uniform(0, 2 * math.pi)
    stem_h = rng.uniform(0.003, 0.008)
    leaf_len = min(0.012, spec.size_m * 0.3)
    for k in range(n):
        ang = phase + 2 * math.pi * k / n + rng.normal(0, 0.2)
        reach = spec.size_m - leaf_len * 0.9
        end, bend = reach * rng.uniform(0.75, 1.0), rng.normal(0, 0.1)
        cv.fill(_strip(end, 0.0028, 0.002, 0.0, 1.0, bend, ang), stem_rgb, stem_h, NON_GREEN)
        c, s = math.cos(ang), math.sin(ang)
        cxy = np.array([end * c - bend * end * s, end * s + bend * end * c])  # the bent stem's tip
        for j in range(int(rng.integers(4, 8))):
            la = rng.uniform(0, 2 * math.pi)
            ll = leaf_len * rng.uniform(0.6, 1.0)
            t = np.linspace(0, 2 * math.pi, 14, endpoint=False)
            leaf = np.column_stack([ll * (0.5 + 0.5 * np.cos(t)), 0.3 * ll * np.sin(t)])
            c, s = math.cos(la), math.sin(la)
            poly = leaf @ np.array([[c, s], [-s, c]]) + cxy
            top = spec.height_m * rng.uniform(0.6, 1.0) if j else spec.height_m
            cv.fill(poly, leaf_rgb * rng.uniform(0.9, 1.12), max(top, stem_h + 0.002), GREEN)
    return cv.sprite(spec.id, light)


def make_sprite(spec: PlantSpec, x0: float, y0: float, cell: float, light: tuple[float, float]) -> Sprite3D:
    """Rasterise *spec* on the world grid (cell ``(0, 0)`` centred at gantry ``(x0, y0)``, *cell* metres).

    Args:
        spec: The plant.
        x0: Gantry x of the centre of world column 0, metres.
        y0: Gantry y of the centre of world row 0, metres.
        cell: World cell size, metres.
        light: Unit vector towards the sun in world ``(column, row)`` axes (shadows fall opposite).
    """
    if spec.kind == "grass":
        return _grass(spec, x0, y0, cell, light)
    if spec.kind == "purslane":
        return _purslane(spec, x0, y0, cell, light)
    return _rosette(spec, x0, y0, cell, light)
