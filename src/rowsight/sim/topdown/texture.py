"""Procedural soil: colour patches, clods with sun shading, grain, stones and optional crop residue.

The soil is rendered on the global mosaic pixel grid (see :mod:`rowsight.sim.topdown.noise`): pixel
``(row, col)`` is the ground point ``(x_field_m, y_field_m) = (col, row) · m_per_px``. Rendering any
rectangle gives the same pixels as rendering a larger one and cropping it, so tiles never show seams.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.sim.topdown.noise import fbm, hash_uniform, pixel_noise

BGR = tuple[float, float, float]

#: Named (dry, moist) soil colours, BGR 0-255. :meth:`SoilStyle.random` (the default look) blends two of
#: the first four; :func:`rowsight.sim.topdown.look.random_look` draws from all of them.
SOIL_PALETTES: dict[str, tuple[BGR, BGR]] = {
    "loam": ((88.0, 108.0, 134.0), (58.0, 71.0, 92.0)),
    "sandy": ((112.0, 134.0, 156.0), (78.0, 95.0, 116.0)),
    "dark": ((64.0, 74.0, 88.0), (44.0, 52.0, 63.0)),
    "reddish": ((72.0, 94.0, 132.0), (50.0, 64.0, 93.0)),
    "chalk": ((158.0, 170.0, 178.0), (112.0, 124.0, 134.0)),
    "peat": ((40.0, 45.0, 54.0), (24.0, 27.0, 33.0)),
    "clay": ((98.0, 106.0, 112.0), (66.0, 72.0, 78.0)),
    "laterite": ((58.0, 92.0, 150.0), (40.0, 62.0, 104.0)),
    "silt": ((120.0, 130.0, 138.0), (82.0, 90.0, 98.0)),
}
_PALETTES: tuple[tuple[BGR, BGR], ...] = tuple(SOIL_PALETTES[k] for k in ("loam", "sandy", "dark", "reddish"))

_STONE_CELL_M = 0.10
_STONE_SLOTS = 6
_RESIDUE_CELL_M = 0.15
_RESIDUE_SLOTS = 4


@dataclass(frozen=True)
class SoilStyle:
    """The look of one field's soil.

    Attributes:
        dry_bgr: Colour of dry soil, BGR 0-255.
        moist_bgr: Colour of the darker, moister patches, BGR 0-255.
        moisture: How much of the moist colour the patches reach, ``[0, 1]``; 0 = uniform colour.
        clod_size_m: Typical clod diameter in metres; larger → coarser, lumpier soil.
        clod_relief: Strength of the sun shading on clods (0 = flat soil, 0.5 = strong relief).
        grain: Amplitude of per-pixel grain (relative brightness).
        stone_density_per_m2: Mean number of visible stones per m² (radius 1.5-9 mm times
            ``stone_size_scale``; at most 600 per m²).
        residue_density_per_m2: Mean number of straw pieces / dead-leaf bits per m² (0 = none).
        sun_azimuth_rad: Direction towards the sun in the field frame (from +x towards +y); clods are
            lit from there and stones and plants cast their shadows away from it.
        seed: Seed of all noise and objects.
        stone_size_scale: Factor on every stone's radius (> 1: coarser, stonier ground).
        ridge_amplitude: Relative brightness modulation across the rows (raised beds: lighter ridges
            under the rows, darker furrows between them); 0 = flat.
        ridge_period_m: Distance between ridge crests across the rows (usually the row spacing).
        ridge_offset_m: Field y of one ridge crest (usually a row).
    """

    dry_bgr: BGR = _PALETTES[0][0]
    moist_bgr: BGR = _PALETTES[0][1]
    moisture: float = 0.4
    clod_size_m: float = 0.03
    clod_relief: float = 0.35
    grain: float = 0.07
    stone_density_per_m2: float = 120.0
    residue_density_per_m2: float = 0.0
    sun_azimuth_rad: float = 0.8
    seed: int = 0
    stone_size_scale: float = 1.0
    ridge_amplitude: float = 0.0
    ridge_period_m: float = 0.3
    ridge_offset_m: float = 0.0

    @staticmethod
    def random(rng: np.random.Generator, residue_density_per_m2: float = 0.0) -> SoilStyle:
        """A random but plausible soil (palette blend, clod size, stones, sun direction)."""
        a, b = rng.choice(len(_PALETTES), size=2, replace=False)
        t = float(rng.uniform(0.0, 0.5))
        gain = float(rng.uniform(0.9, 1.1))

        def blend(k: int) -> BGR:
            ca, cb = np.asarray(_PALETTES[a][k]), np.asarray(_PALETTES[b][k])
            c = ((1 - t) * ca + t * cb) * gain
            return (float(c[0]), float(c[1]), float(c[2]))

        return SoilStyle(
            dry_bgr=blend(0),
            moist_bgr=blend(1),
            moisture=float(rng.uniform(0.2, 0.6)),
            clod_size_m=float(rng.uniform(0.02, 0.045)),
            clod_relief=float(rng.uniform(0.25, 0.45)),
            grain=float(rng.uniform(0.05, 0.09)),
            stone_density_per_m2=float(rng.uniform(40.0, 250.0)),
            residue_density_per_m2=residue_density_per_m2,
            sun_azimuth_rad=float(rng.uniform(-math.pi, math.pi)),
            seed=int(rng.integers(0, 2**31 - 1)),
        )

    @property
    def light_dir(self) -> tuple[float, float]:
        """Unit vector towards the sun in mosaic pixel axes ``(d_col, d_row)`` (= field ``(x, y)``)."""
        return (math.cos(self.sun_azimuth_rad), math.sin(self.sun_azimuth_rad))


def _smoothstep(x: NDArray[np.float32]) -> NDArray[np.float32]:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def render_soil(style: SoilStyle, r0: int, c0: int, h: int, w: int, m_per_px: float) -> NDArray[np.float32]:
    """Soil colour ``(h, w, 3)`` float32 BGR (0-255) of global mosaic pixels ``[r0, r0+h) × [c0, c0+w)``.

    Args:
        style: The soil's look.
        r0: Global mosaic row of the first output row.
        c0: Global mosaic column of the first output column.
        h: Output height in pixels.
        w: Output width in pixels.
        m_per_px: Mosaic resolution in metres per pixel (sets the size of every feature).
    """

    def px(m: float) -> float:
        return m / m_per_px

    cs = style.clod_size_m
    sigmas = (px(cs) / 4.0, px(cs) / 8.0, px(cs) / 16.0)
    mg = math.ceil(4.0 * max(sigmas[0], 0.5)) + 2  # Gaussian support + the 3×3 Sobel
    R0, C0, H, W = r0 - mg, c0 - mg, h + 2 * mg, w + 2 * mg
    s = style.seed
    coarse = max(1, min(8, int(px(0.22) / 8)))
    big = fbm(R0, C0, H, W, (px(1.2), px(0.5), px(0.22)), (0.5, 0.3, 0.2), s + 1, step=coarse)
    wet = _smoothstep(0.5 + 1.8 * big) * np.float32(style.moisture)
    mid = fbm(R0, C0, H, W, (px(0.09), px(0.04)), (0.6, 0.4), s + 2, step=max(1, min(4, int(px(0.04) / 8))))
    # Clod relief: isotropic blurred white noise at three scales (no lattice artefacts), soft-clamped
    # into lumps, lit from the sun.
    white = pixel_noise(R0, C0, H, W, s + 30)
    height = np.zeros((H, W), np.float32)
    for sigma, wgt in zip(sigmas, (0.6, 0.3, 0.15), strict=True):
        if sigma < 0.4:
            continue
        n = cv2.GaussianBlur(white, (0, 0), sigma)
        height += np.float32(wgt * 2.0 * math.sqrt(3.0 * math.pi) * sigma) * n  # unit std per scale
    height = np.tanh(0.9 * height)
    gx = cv2.Sobel(height, cv2.CV_32F, 1, 0, ksize=3) * np.float32(0.125)
    gy = cv2.Sobel(height, cv2.CV_32F, 0, 1, ksize=3) * np.float32(0.125)
    lx, ly = style.light_dir
    slope = (gx * lx + gy * ly) * np.float32(max(sigmas[0], 1.0) * 1.2)
    shade = 1.0 - style.clod_relief * np.clip(slope, -1.5, 1.5)
    sl = (slice(mg, mg + h), slice(mg, mg + w))
    grain = pixel_noise(r0, c0, h, w, s + 4)
    lum = (1.0 + 0.07 * mid[sl]) * shade[sl] * (0.92 + 0.08 * height[sl]) * (1.0 + style.grain * grain)
    if style.ridge_amplitude > 0:
        y_m = (np.arange(r0, r0 + h, dtype=np.float64) * m_per_px - style.ridge_offset_m) / style.ridge_period_m
        ridge = 1.0 + style.ridge_amplitude * np.cos(2.0 * math.pi * y_m)
        lum = lum * ridge.astype(np.float32)[:, None]
    wet = wet[sl]
    out = cv2.merge([(d + (m - d) * wet) * lum for d, m in zip(style.dry_bgr, style.moist_bgr, strict=True)])
    if style.stone_density_per_m2 > 0:
        _draw_stones(out, style, r0, c0, m_per_px)
    if style.residue_density_per_m2 > 0:
        _draw_residue(out, style, r0, c0, m_per_px)
    return out


# ----------------------------------------------------------------------------------------- objects
def _cell_objects(
    r0: int, c0: int, h: int, w: int, cell_px: float, ext_px: float, slots: int, p_slot: float, seed: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float32]]:
    """Objects scattered on a global grid of cells: centres (rows, cols) and 5 uniforms each.

    Only objects whose centre lies within *ext_px* of the rectangle are returned, in a fixed order.
    """
    i0 = math.floor((r0 - ext_px) / cell_px)
    i1 = math.floor((r0 + h + ext_px) / cell_px)
    j0 = math.floor((c0 - ext_px) / cell_px)
    j1 = math.floor((c0 + w + ext_px) / cell_px)
    ci = np.arange(i0, i1 + 1, dtype=np.int64)[:, None, None]
    cj = np.arange(j0, j1 + 1, dtype=np.int64)[None, :, None]
    slot = np.arange(slots, dtype=np.int64)[None, None, :]
    key = cj * 1000003 + slot * 7
    u = [hash_uniform(key, ci, seed * 31 + k) for k in range(8)]
    exists = u[0] < p_slot
    rows = (ci + u[1]) * cell_px
    cols = (cj + u[2]) * cell_px
    rows_b = np.broadcast_to(rows, exists.shape)[exists].astype(np.float64)
    cols_b = np.broadcast_to(cols, exists.shape)[exists].astype(np.float64)
    params = np.stack([uu[exists] for uu in u[3:]], axis=1)
    inside = (
        (rows_b >= r0 - ext_px)
        & (rows_b < r0 + h + ext_px)
        & (cols_b >= c0 - ext_px)
        & (cols_b < c0 + w + ext_px)
    )
    return rows_b[inside], cols_b[inside], params[inside]


def _blend_patch(
    canvas: NDArray[np.float32], top: int, left: int, colour: NDArray[np.float32], alpha: NDArray[np.float32]
) -> None:
    """``canvas = canvas·(1-α) + colour`` on the overlap of a patch placed at (top, left); premultiplied."""
    H, W = canvas.shape[:2]
    h, w = alpha.shape
    r0, c0 = max(top, 0), max(left, 0)
    r1, c1 = min(top + h, H), min(left + w, W)
    if r1 <= r0 or c1 <= c0:
        return
    ps = (slice(r0 - top, r1 - top), slice(c0 - left, c1 - left))
    a = alpha[ps][..., None]
    region = canvas[r0:r1, c0:c1]
    region *= 1.0 - a
    region += colour[ps]


def _draw_stones(canvas: NDArray[np.float32], style: SoilStyle, r0: int, c0: int, m_per_px: float) -> None:
    h, w = canvas.shape[:2]
    cell = _STONE_CELL_M / m_per_px
    size = style.stone_size_scale
    r_max = 0.009 * size / m_per_px
    lam = style.stone_density_per_m2 * _STONE_CELL_M**2
    rows, cols, par = _cell_objects(
        r0, c0, h, w, cell, r_max * 1.6 + 3, _STONE_SLOTS, min(lam / _STONE_SLOTS, 1.0), style.seed + 11
    )
    lx, ly = style.light_dir
    grey = np.array([128.0, 130.0, 132.0], dtype=np.float32)
    dry = np.asarray(style.dry_bgr, dtype=np.float32)
    for rr, cc, (ur, ua, ut, uc, ub) in zip(rows, cols, par, strict=True):
        radius = 0.0015 * size / m_per_px * (6.0 ** (ur * ur))
        if radius < 0.8:
            continue
        b = radius * (0.55 + 0.45 * ua)
        angle = float(ut) * 180.0
        col = (dry + (grey - dry) * (0.2 + 0.5 * uc)) * (0.8 + 0.5 * ub)
        _stone(canvas, rr - r0, cc - c0, radius, b, angle, col, (lx, ly))


def _stone(
    canvas: NDArray[np.float32],
    r: float,
    c: float,
    a: float,
    b: float,
    angle: float,
    colour: NDArray[np.float32],
    light: tuple[float, float],
) -> None:
    ss = 2
    half = math.ceil(a * 1.6) + 2
    top, left = math.floor(r) - half, math.floor(c) - half
    n = 2 * half + 1
    big = np.zeros((n * ss, n * ss), dtype=np.float32)
    shadow = np.zeros_like(big)
    cy, cx = (r - top) * ss + 0.5 * (ss - 1), (c - left) * ss + 0.5 * (ss - 1)
    lx, ly = light
    f = 16

    def ell(img: NDArray[np.float32], x: float, y: float) -> None:
        cv2.ellipse(
            img,
            (round(x * f), round(y * f)),
            (round(a * ss * f), round(b * ss * f)),
            angle,
            0,
            360,
            1.0,
            -1,
            cv2.LINE_8,
            4,
        )

    ell(shadow, cx - lx * a * ss * 0.45, cy - ly * a * ss * 0.45)
    ell(big, cx, cy)
    alpha = cv2.resize(big, (n, n), interpolation=cv2.INTER_AREA)
    sh = cv2.GaussianBlur(
        cv2.resize(shadow, (n, n), interpolation=cv2.INTER_AREA), (0, 0), max(a * 0.25, 0.6)
    )
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float32)
    lit = 1.0 + 0.35 * ((xx - (c - left)) * lx + (yy - (r - top)) * ly) / max(a, 1.0)
    colour_p = colour[None, None, :] * np.clip(lit, 0.6, 1.4)[..., None] * alpha[..., None]
    _blend_patch(canvas, top, left, np.zeros((n, n, 3), np.float32), sh * 0.45)
    _blend_patch(canvas, top, left, colour_p.astype(np.float32), alpha)


def _draw_residue(canvas: NDArray[np.float32], style: SoilStyle, r0: int, c0: int, m_per_px: float) -> None:
    h, w = canvas.shape[:2]
    cell = _RESIDUE_CELL_M / m_per_px
    max_len = 0.06 / m_per_px
    lam = style.residue_density_per_m2 * _RESIDUE_CELL_M**2
    rows, cols, par = _cell_objects(
        r0, c0, h, w, cell, max_len * 0.6 + 3, _RESIDUE_SLOTS, min(lam / _RESIDUE_SLOTS, 1.0), style.seed + 23
    )
    lx, ly = style.light_dir
    for rr, cc, (ul, ua, uw, uc, uk) in zip(rows, cols, par, strict=True):
        length = (0.015 + 0.045 * ul) / m_per_px
        theta = float(ua) * math.pi
        if uk < 0.7:  # straw: thin light stick
            width = max((0.001 + 0.0015 * uw) / m_per_px, 0.6)
            colour = np.array([135.0, 178.0, 205.0], np.float32) * (0.8 + 0.3 * uc)
        else:  # dead leaf fragment: short, wide, brown
            length *= 0.35
            width = max(length * (0.4 + 0.4 * uw), 0.8)
            colour = np.array([58.0, 82.0, 112.0], np.float32) * (0.8 + 0.4 * uc)
        _stick(canvas, rr - r0, cc - c0, length, width, theta, colour, (lx, ly))


def _stick(
    canvas: NDArray[np.float32],
    r: float,
    c: float,
    length: float,
    width: float,
    theta: float,
    colour: NDArray[np.float32],
    light: tuple[float, float],
) -> None:
    ss = 2
    half = math.ceil(length / 2 + width) + 3
    top, left = math.floor(r) - half, math.floor(c) - half
    n = 2 * half + 1
    body = np.zeros((n * ss, n * ss), dtype=np.float32)
    shadow = np.zeros_like(body)
    cy, cx = (r - top) * ss + 0.5, (c - left) * ss + 0.5
    dx, dy = math.cos(theta) * length * ss / 2, math.sin(theta) * length * ss / 2
    nx, ny = -math.sin(theta) * width * ss / 2, math.cos(theta) * width * ss / 2
    quad = np.array(
        [
            [cx - dx - nx, cy - dy - ny],
            [cx + dx - nx, cy + dy - ny],
            [cx + dx + nx, cy + dy + ny],
            [cx - dx + nx, cy - dy + ny],
        ]
    )
    f = 16
    off = np.array(light) * width * ss * 0.8
    cv2.fillPoly(shadow, [np.round((quad - off) * f).astype(np.int32)], 1.0, cv2.LINE_8, 4)
    cv2.fillPoly(body, [np.round(quad * f).astype(np.int32)], 1.0, cv2.LINE_8, 4)
    alpha = cv2.resize(body, (n, n), interpolation=cv2.INTER_AREA)
    sh = cv2.GaussianBlur(cv2.resize(shadow, (n, n), interpolation=cv2.INTER_AREA), (0, 0), 0.8)
    _blend_patch(canvas, top, left, np.zeros((n, n, 3), np.float32), sh * 0.35)
    _blend_patch(canvas, top, left, (colour[None, None, :] * alpha[..., None]).astype(np.float32), alpha)
