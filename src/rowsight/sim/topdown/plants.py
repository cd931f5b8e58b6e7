"""Plant geometry (leaves as polygons, in metres) and its rendering into sprites.

A plant is built once as a :class:`PlantGeometry`: leaf outlines, veins and colours in field-frame
metres relative to the plant's centre. The same polygons are rasterised into the mosaic and, through
their convex hull, give the exact ground-truth box in every frame — the box is the axis-aligned bounding
box of the rendered leaves, whatever the robot's heading.

Species: crops ``"lettuce"`` (rosette of obovate, crinkled, light-green leaves with a paler heart, a head
from growth stage 3.4), ``"cabbage"`` (fewer, rounder, bluish-green waxy leaves with pale veins and a
head from stage 2.8), ``"oakleaf"`` (many deeply lobed, bright-green leaves), ``"endive"`` (a dense
rosette of long, narrow, serrated and curved yellow-green leaves around a blanched heart) and
``"spinach"`` (few dark, glossy, ovate leaves on thin stalks); weeds ``"grass"`` (a few thin blades) and
``"broadleaf"`` (cotyledons and small round true leaves). A :class:`LeafStyle` varies a crop's colour,
leaf count and leaf width per field (the neutral style is the species' own look).
"""

from __future__ import annotations

import colorsys
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

CROP_SPECIES: tuple[str, ...] = ("lettuce", "cabbage", "oakleaf", "endive", "spinach")
WEED_SPECIES: tuple[str, ...] = ("grass", "broadleaf")

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Leaf:
    """One leaf (or blade, or head) of a plant, drawn in order (later leaves cover earlier ones).

    Attributes:
        polygon_m: ``(K, 2)`` outline, field-frame metres relative to the plant centre.
        colour_bgr: ``(3,)`` fill colour, BGR 0-255.
        veins_m: Polylines ``(P, 2)`` (metres, like the outline) drawn on the leaf.
        vein_width_m: Line width of the veins in metres.
        vein_bgr: ``(3,)`` vein colour.
        casts_shadow: Darken the leaves below it along its edge (overlap shading).
    """

    polygon_m: F64
    colour_bgr: F32
    veins_m: tuple[F64, ...] = ()
    vein_width_m: float = 0.0
    vein_bgr: F32 | None = None
    casts_shadow: bool = True


@dataclass(frozen=True, eq=False)
class PlantGeometry:
    """Everything needed to draw one plant and to box it.

    Attributes:
        species: One of :data:`CROP_SPECIES` or :data:`WEED_SPECIES`.
        leaves: Leaves in drawing order.
        hull_m: ``(K, 2)`` convex hull of all leaf outlines (metres, relative to the centre).
        radius_m: Largest distance of a leaf point from the centre (the plant's disc).
        centre_bgr: Colour the centre fades to (a paler heart), BGR.
        centre_radius_m: Radius of that fade (Gaussian e-folding radius), metres; 0 for none.
        crinkle: Amplitude of the fine multiplicative leaf texture (0.03 smooth … 0.1 crinkled).
        wax: Strength of the waxy highlights (cabbage bloom), 0 for none.
        seed: Seed of the texture details.
    """

    species: str
    leaves: tuple[Leaf, ...]
    hull_m: F64
    radius_m: float
    centre_bgr: F32
    centre_radius_m: float
    crinkle: float
    wax: float
    seed: int


@dataclass(frozen=True)
class LeafStyle:
    """Per-field variation of a crop's look; the default (neutral) style is the species' own.

    Attributes:
        hue_shift_deg: Hue rotation of every crop colour, degrees (> 0 towards blue-green, < 0
            towards yellow-green).
        saturation_scale: Factor on the colours' HSV saturation (< 1 greyer, > 1 more vivid).
        value_scale: Factor on the colours' HSV value (< 1 darker leaves, > 1 brighter; clipped at white).
        count_scale: Factor on the number of leaves of each layer.
        width_scale: Factor on the leaves' width-to-length ratio (< 1 narrower leaves).
    """

    hue_shift_deg: float = 0.0
    saturation_scale: float = 1.0
    value_scale: float = 1.0
    count_scale: float = 1.0
    width_scale: float = 1.0

    @property
    def recolours(self) -> bool:
        """Whether the style changes colours at all (the neutral style leaves them bit-exact)."""
        return (self.hue_shift_deg, self.saturation_scale, self.value_scale) != (0.0, 1.0, 1.0)

    def colour(self, bgr: tuple[float, float, float]) -> tuple[float, float, float]:
        """*bgr* (0-255) with the hue shift and the saturation and value factors applied."""
        if not self.recolours:
            return bgr
        h, s, v = colorsys.rgb_to_hsv(bgr[2] / 255.0, bgr[1] / 255.0, bgr[0] / 255.0)
        r, g, b = colorsys.hsv_to_rgb(
            (h + self.hue_shift_deg / 360.0) % 1.0,
            min(s * self.saturation_scale, 1.0),
            min(v * self.value_scale, 1.0),
        )
        return (255.0 * b, 255.0 * g, 255.0 * r)


_NEUTRAL = LeafStyle()


# ------------------------------------------------------------------------------------ geometry
def _rot(points: F64, angle: float) -> F64:
    c, s = math.cos(angle), math.sin(angle)
    return points @ np.array([[c, s], [-s, c]])


def _half_width(u: F64, width: float, widest: float) -> F64:
    """Half-width of an obovate leaf at relative positions *u* along it (tapered base, round tip)."""
    u = np.asarray(u, dtype=np.float64)
    return np.where(
        u < widest,
        (np.clip(u, 0.0, None) / widest) ** 0.55,
        np.sqrt(np.clip(1.0 - ((u - widest) / (1.0 - widest)) ** 2, 0.0, 1.0)),
    ) * (width / 2.0)


def _leaf_outline(
    length: float,
    width: float,
    angle: float,
    *,
    base: float = 0.0,
    widest: float = 0.6,
    ruffle: float = 0.0,
    ruffle_waves: float = 5.0,
    phase: float = 0.0,
    n: int = 22,
    lobes: float = 0.0,
    lobe_depth: float = 0.0,
    teeth: float = 0.0,
    teeth_depth: float = 0.0,
    bend: float = 0.0,
    petiole: float = 0.0,
) -> F64:
    """Outline of an obovate leaf from the plant centre outwards along *angle*: ``(2n - 2, 2)`` metres.

    Args:
        length: Base-to-tip length (m).
        width: Largest width (m).
        angle: Direction of the leaf axis (rad, field frame).
        base: Distance of the leaf base from the plant centre (m).
        widest: Position of the widest point along the leaf, ``(0, 1)``; the tip beyond it is
            elliptical (round), the base before it tapers.
        ruffle: Relative amplitude of the wavy margin.
        ruffle_waves: Number of waves along the margin.
        phase: Phase of the waves.
        n: Points per side.
        lobes: Number of rounded lobes along each side (oak-leaf margin); 0 for none.
        lobe_depth: Depth of the sinuses between lobes as a fraction of the half-width, ``[0, 1)``.
        teeth: Number of saw teeth along each side (serrated margin); 0 for none.
        teeth_depth: Depth of the teeth as a fraction of the half-width, ``[0, 1)``.
        bend: Sideways curvature: the tip is displaced by ``bend · length`` (parabolic midrib).
        petiole: Fraction of the length taken by a thin stalk (half-width 4 % of the width) before
            the blade; 0 for a sessile leaf.
    """
    u = np.linspace(0.0, 1.0, n)
    if petiole > 0:
        ub = np.clip((u - petiole) / (1.0 - petiole), 0.0, 1.0)
        blade = _half_width(ub, width, widest)
        half = np.where(u < petiole, 0.04 * width, np.maximum(blade, 0.04 * width))
    else:
        half = _half_width(u, width, widest)
    half = half * (1.0 + ruffle * np.sin(2.0 * math.pi * ruffle_waves * u + phase))
    if lobe_depth > 0 and lobes > 0:
        sinus = (0.5 + 0.5 * np.cos(2.0 * math.pi * lobes * u + phase)) ** 3
        half = half * (1.0 - lobe_depth * sinus * np.clip(4.0 * u, 0.0, 1.0))
    if teeth_depth > 0 and teeth > 0:
        half = half * (1.0 - teeth_depth * ((teeth * u + 0.5 * phase / math.pi) % 1.0))
    x = base + u * length
    mid = bend * length * u * u
    left = np.column_stack([x, mid + half])
    right = np.column_stack([x, mid - half])[::-1]
    return _rot(np.vstack([left, right[1:-1]]), angle)


def _midrib(length: float, angle: float, base: float, start: float = 0.08, end: float = 0.85) -> F64:
    x = base + np.array([start, end]) * length
    return _rot(np.column_stack([x, np.zeros(2)]), angle)


_T5 = np.linspace(0.0, 1.0, 5)


def _laterals(length: float, width: float, angle: float, base: float, pairs: int, widest: float) -> list[F64]:
    """Side veins: slightly curved lines from the midrib towards the margin, kept inside the leaf."""
    if pairs <= 0:
        return []
    u0 = 0.2 + 0.55 * (np.arange(pairs) + 0.5) / pairs
    u1 = np.minimum(u0 + 0.16, 0.97)
    reach = 0.72 * _half_width(u1, width, widest)
    x = base + (u0[:, None] + (u1 - u0)[:, None] * _T5[None, :]) * length  # (pairs, 5)
    y = reach[:, None] * np.sqrt(_T5)[None, :]
    pts = np.stack([np.stack([x, y], axis=-1), np.stack([x, -y], axis=-1)], axis=1).reshape(-1, 2)
    return list(_rot(pts, angle).reshape(2 * pairs, 5, 2))


def _jitter_colour(rng: np.random.Generator, bgr: tuple[float, float, float], amount: float) -> F32:
    c = np.asarray(bgr, dtype=np.float64) * rng.uniform(1.0 - amount, 1.0 + amount)
    c += rng.normal(0.0, amount * 40.0, 3)
    return np.clip(c, 0.0, 255.0).astype(np.float32)


def _head(radius: float, colour: F32, vein: F32, rng: np.random.Generator, folds: int) -> list[Leaf]:
    """A closed head: three nested, slightly offset discs getting paler inwards, with fold lines."""
    out = []
    for k, (scale, light) in enumerate(((1.0, 0.9), (0.72, 1.0), (0.45, 1.08))):
        t = np.linspace(0.0, 2.0 * math.pi, 40, endpoint=False)
        r = radius * scale * (1.0 + 0.04 * np.sin(5 * t + rng.uniform(0, 6.3)))
        off = rng.normal(0.0, radius * 0.04, 2) if k else np.zeros(2)
        poly = np.column_stack([r * np.cos(t), r * np.sin(t)]) + off
        arcs = []
        for _ in range(folds if k < 2 else 0):
            a0 = rng.uniform(0.0, 2.0 * math.pi)
            rr = radius * scale * rng.uniform(0.75, 0.92)
            tt = np.linspace(a0, a0 + rng.uniform(0.8, 1.6), 8)
            arcs.append(np.column_stack([rr * np.cos(tt), rr * np.sin(tt)]) + off)
        c = np.clip(colour * light, 0, 255).astype(np.float32)
        out.append(Leaf(poly, c, tuple(arcs), radius * 0.04, vein, True))
    return out


def _rosette(
    rng: np.random.Generator,
    growth: float,
    size_m: float,
    *,
    n_outer: int,
    width_ratio: tuple[float, float],
    widest: float,
    ruffle: float,
    outer_bgr: tuple[float, float, float],
    inner_bgr: tuple[float, float, float],
    vein_bgr: tuple[float, float, float],
    vein_width: float,
    vein_contrast: float,
    lateral_pairs: int,
    head_from: float,
    head_ratio: float,
    head_bgr: tuple[float, float, float],
    shape: Callable[[np.random.Generator], dict[str, Any]] | None = None,
) -> list[Leaf]:
    """A rosette of leaves in up to three layers (more with growth), and a head from *head_from*.

    *shape*, when given, draws extra :func:`_leaf_outline` arguments per leaf (lobes, teeth, bend,
    petiole) after the leaf's own random draws, so species without it keep their exact leaves.
    """
    layers = 1 + int(growth >= 1.7) + int(growth >= 2.6)
    phase = rng.uniform(0.0, 2.0 * math.pi)
    base_colour = _jitter_colour(rng, outer_bgr, 0.07)
    inner = np.asarray(inner_bgr, dtype=np.float32)
    vein = np.asarray(vein_bgr, dtype=np.float32)
    t = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
    crown = np.column_stack([np.cos(t), np.sin(t)]) * (size_m * 0.12)
    leaves: list[Leaf] = [
        Leaf(crown, (base_colour * 0.6 + inner * 0.4).astype(np.float32), casts_shadow=False)
    ]
    for layer in range(layers):
        n = max(3, round(n_outer * 0.78**layer))
        scale = 0.72**layer
        mix = min(0.3 * layer + rng.uniform(0.0, 0.1), 0.9)
        for i in range(n):
            ang = phase + (i + 0.5 * layer) * 2.0 * math.pi / n + rng.normal(0.0, 0.12)
            length = size_m * scale * rng.uniform(0.9, 1.0) * (0.96 if layer == 0 else 1.0)
            width = length * rng.uniform(*width_ratio)
            base = size_m * 0.04
            length -= base
            poly = _leaf_outline(
                length,
                width,
                ang,
                base=base,
                widest=widest,
                ruffle=ruffle,
                ruffle_waves=rng.uniform(4.0, 7.0),
                phase=rng.uniform(0, 6.3),
                **(shape(rng) if shape is not None else {}),
            )
            colour = np.clip((base_colour * (1.0 - mix) + inner * mix) * rng.uniform(0.93, 1.07), 0, 255)
            veins = [_midrib(length, ang, base), *_laterals(length, width, ang, base, lateral_pairs, widest)]
            vc = (colour * (1.0 - vein_contrast) + vein * vein_contrast).astype(np.float32)
            leaves.append(Leaf(poly, colour.astype(np.float32), tuple(veins), vein_width * width, vc, True))
    if growth >= head_from:
        radius = size_m * head_ratio * min(1.0, 0.75 + 0.25 * (growth - head_from))
        head = _jitter_colour(rng, head_bgr, 0.04)
        leaves += _head(radius, head, (head * 0.7 + vein * 0.3).astype(np.float32), rng, folds=3)
    return leaves


def _grass(rng: np.random.Generator, size_m: float) -> list[Leaf]:
    colour = _jitter_colour(rng, (62.0, 152.0, 92.0), 0.12)
    leaves = []
    for _ in range(int(rng.integers(2, 8))):
        length = size_m * rng.uniform(0.55, 1.0)
        ang = rng.uniform(0.0, 2.0 * math.pi)
        w0 = rng.uniform(0.0015, 0.003)
        bend = rng.normal(0.0, 0.15) * length
        u = np.linspace(0.0, 1.0, 10)
        half = w0 / 2.0 * (1.0 - u) ** 0.6 + 1e-4
        x = u * length
        y = bend * u * u
        poly = np.vstack([np.column_stack([x, y + half]), np.column_stack([x, y - half])[::-1]])
        leaves.append(Leaf(_rot(poly, ang), colour * np.float32(rng.uniform(0.9, 1.1)), casts_shadow=False))
    return leaves


def _broadleaf(rng: np.random.Generator, size_m: float) -> list[Leaf]:
    colour = _jitter_colour(rng, (48.0, 138.0, 80.0), 0.12)
    vein = np.clip(colour * 1.25, 0, 255).astype(np.float32)
    ang = rng.uniform(0.0, 2.0 * math.pi)
    leaves = []
    true_leaves = int(rng.integers(0, 5))
    cot = size_m * (0.6 if true_leaves else 0.95)
    for k in range(2):  # cotyledons
        a = ang + k * math.pi + rng.normal(0.0, 0.1)
        leaves.append(
            Leaf(_leaf_outline(cot, cot * 0.5, a, widest=0.5), colour * np.float32(0.95), casts_shadow=False)
        )
    for k in range(true_leaves):
        a = ang + math.pi / 2 + k * math.pi / max(true_leaves, 1) * 1.0 + rng.normal(0.0, 0.25)
        length = size_m * rng.uniform(0.75, 1.0)
        width = length * rng.uniform(0.6, 0.85)
        leaves.append(
            Leaf(
                _leaf_outline(length, width, a, widest=0.6, ruffle=0.03),
                colour * np.float32(rng.uniform(0.95, 1.1)),
                (_midrib(length, a, 0.0),),
                0.05 * width,
                vein,
                True,
            )
        )
    return leaves


def _oak_lobes(rng: np.random.Generator) -> dict[str, Any]:
    return {"n": 48, "lobes": rng.uniform(2.5, 4.5), "lobe_depth": rng.uniform(0.5, 0.75)}


def _endive_leaf(rng: np.random.Generator) -> dict[str, Any]:
    return {
        "n": 60,
        "lobes": rng.uniform(3.0, 5.0),
        "lobe_depth": rng.uniform(0.15, 0.35),
        "teeth": rng.uniform(8.0, 14.0),
        "teeth_depth": rng.uniform(0.3, 0.55),
        "bend": rng.normal(0.0, 0.12),
    }


def _spinach_leaf(rng: np.random.Generator) -> dict[str, Any]:
    return {"n": 30, "petiole": rng.uniform(0.22, 0.35), "bend": rng.normal(0.0, 0.05)}


@dataclass(frozen=True)
class _RosetteSpec:
    """A rosette species' look (see :func:`_rosette`): leaf count ``n_base + n_per_growth · growth ± n_jitter``,
    leaf width ratio, where the leaf is widest, ruffle, colours (BGR), veins, the head from a growth stage
    (``head_bgr`` ``None``: no head), the leaf outline, and the centre's colour, radius, crinkle and wax."""

    n_base: float
    n_per_growth: float
    n_jitter: float
    width_ratio: tuple[float, float]
    widest: float
    ruffle: float
    outer_bgr: tuple[float, float, float]
    inner_bgr: tuple[float, float, float]
    vein_bgr: tuple[float, float, float]
    vein_width: float
    vein_contrast: float
    lateral_pairs: int
    head_from: float
    head_ratio: float
    head_bgr: tuple[float, float, float] | None
    shape: Callable[[np.random.Generator], dict[str, Any]] | None
    centre_bgr: tuple[float, float, float]
    centre_r: float
    crinkle: float
    wax: float


_ROSETTES: dict[str, _RosetteSpec] = {
    "lettuce": _RosetteSpec(
        n_base=4, n_per_growth=1.8, n_jitter=1, width_ratio=(0.72, 0.92), widest=0.62, ruffle=0.06,
        outer_bgr=(66.0, 156.0, 108.0), inner_bgr=(104.0, 204.0, 166.0), vein_bgr=(125.0, 218.0, 182.0),
        vein_width=0.03, vein_contrast=0.45, lateral_pairs=3, head_from=3.4, head_ratio=0.4,
        head_bgr=(112.0, 218.0, 182.0), shape=None, centre_bgr=(110.0, 208.0, 174.0), centre_r=0.35, crinkle=0.08,
        wax=0.0
    ),
    "cabbage": _RosetteSpec(
        n_base=4, n_per_growth=1.2, n_jitter=0.6, width_ratio=(0.95, 1.15), widest=0.45, ruffle=0.025,
        outer_bgr=(108.0, 140.0, 86.0), inner_bgr=(122.0, 164.0, 112.0), vein_bgr=(168.0, 200.0, 172.0),
        vein_width=0.045, vein_contrast=0.4, lateral_pairs=4, head_from=2.8, head_ratio=0.42,
        head_bgr=(122.0, 184.0, 148.0), shape=None, centre_bgr=(138.0, 198.0, 165.0), centre_r=0.25, crinkle=0.035,
        wax=0.25
    ),
    "oakleaf": _RosetteSpec(
        n_base=5, n_per_growth=2.0, n_jitter=1, width_ratio=(0.5, 0.72), widest=0.6, ruffle=0.04,
        outer_bgr=(58.0, 168.0, 104.0), inner_bgr=(96.0, 206.0, 156.0), vein_bgr=(120.0, 214.0, 176.0),
        vein_width=0.035, vein_contrast=0.3, lateral_pairs=0, head_from=99.0, head_ratio=0.0, head_bgr=None,
        shape=_oak_lobes, centre_bgr=(104.0, 210.0, 168.0), centre_r=0.3, crinkle=0.06, wax=0.0
    ),
    "endive": _RosetteSpec(
        n_base=7, n_per_growth=3.0, n_jitter=1.5, width_ratio=(0.16, 0.28), widest=0.7, ruffle=0.05,
        outer_bgr=(66.0, 172.0, 118.0), inner_bgr=(120.0, 214.0, 186.0), vein_bgr=(150.0, 224.0, 204.0),
        vein_width=0.12, vein_contrast=0.5, lateral_pairs=0, head_from=99.0, head_ratio=0.0, head_bgr=None,
        shape=_endive_leaf, centre_bgr=(146.0, 222.0, 204.0), centre_r=0.45, crinkle=0.1, wax=0.0
    ),
    "spinach": _RosetteSpec(
        n_base=3, n_per_growth=1.5, n_jitter=1, width_ratio=(0.55, 0.75), widest=0.35, ruffle=0.02,
        outer_bgr=(42.0, 104.0, 48.0), inner_bgr=(60.0, 130.0, 66.0), vein_bgr=(96.0, 160.0, 108.0), vein_width=0.04,
        vein_contrast=0.35, lateral_pairs=3, head_from=99.0, head_ratio=0.0, head_bgr=None, shape=_spinach_leaf,
        centre_bgr=(70.0, 140.0, 80.0), centre_r=0.15, crinkle=0.05, wax=0.12
    ),
}


def make_geometry(
    species: str, growth: float, size_m: float, yaw_rad: float, seed: int, style: LeafStyle | None = None
) -> PlantGeometry:
    """Build a plant's leaves.

    Args:
        species: A crop of :data:`CROP_SPECIES` (``"lettuce"``, ``"cabbage"``, ``"oakleaf"``,
            ``"endive"``, ``"spinach"``) or a weed of :data:`WEED_SPECIES` (``"grass"``, ``"broadleaf"``).
        growth: Growth stage, 1 (seedling) … 4 (heading); more leaves, more layers, a head.
        size_m: Target leaf extent (radius) in metres; the measured ``radius_m`` is at most this.
        yaw_rad: Rotation of the whole plant in the field.
        seed: Seed of the random leaf layout and texture.
        style: Colour, leaf-count and leaf-width variation of a crop (ignored for weeds); ``None`` or the
            neutral :class:`LeafStyle` draws the species' own look.

    Raises:
        ValueError: An unknown species.
    """
    rng = np.random.default_rng(seed)
    st = style or _NEUTRAL
    col = st.colour
    ws = st.width_scale
    spec = _ROSETTES.get(species)
    if spec is not None:
        jitter = rng.uniform(-spec.n_jitter, spec.n_jitter)
        n_outer = (spec.n_base + spec.n_per_growth * growth + jitter) * st.count_scale
        leaves = _rosette(
            rng,
            growth,
            size_m,
            n_outer=round(n_outer),
            width_ratio=(spec.width_ratio[0] * ws, spec.width_ratio[1] * ws),
            widest=spec.widest,
            ruffle=spec.ruffle,
            outer_bgr=col(spec.outer_bgr),
            inner_bgr=col(spec.inner_bgr),
            vein_bgr=col(spec.vein_bgr),
            vein_width=spec.vein_width,
            vein_contrast=spec.vein_contrast,
            lateral_pairs=spec.lateral_pairs,
            head_from=spec.head_from,
            head_ratio=spec.head_ratio,
            head_bgr=(0.0, 0.0, 0.0) if spec.head_bgr is None else col(spec.head_bgr),
            shape=spec.shape,
        )
        centre, centre_r, crinkle, wax = col(spec.centre_bgr), spec.centre_r, spec.crinkle, spec.wax
    elif species == "grass":
        leaves = _grass(rng, size_m)
        centre, centre_r, crinkle, wax = (80.0, 170.0, 120.0), 0.0, 0.05, 0.0
    elif species == "broadleaf":
        leaves = _broadleaf(rng, size_m)
        centre, centre_r, crinkle, wax = (80.0, 170.0, 120.0), 0.25, 0.05, 0.0
    else:
        raise ValueError(
            f"unknown plant species {species!r}; known: {', '.join(CROP_SPECIES + WEED_SPECIES)}"
        )
    leaves = [_rotated(leaf, yaw_rad) for leaf in leaves]
    pts = np.vstack([leaf.polygon_m for leaf in leaves]).astype(np.float32)
    hull = cv2.convexHull(pts).reshape(-1, 2).astype(np.float64)
    radius = float(np.max(np.hypot(hull[:, 0], hull[:, 1])))
    return PlantGeometry(
        species,
        tuple(leaves),
        hull,
        radius,
        np.asarray(centre, np.float32),
        centre_r * size_m,
        crinkle,
        wax,
        int(seed),
    )


def _rotated(leaf: Leaf, yaw: float) -> Leaf:
    return Leaf(
        _rot(leaf.polygon_m, yaw),
        leaf.colour_bgr,
        tuple(_rot(v, yaw) for v in leaf.veins_m),
        leaf.vein_width_m,
        leaf.vein_bgr,
        leaf.casts_shadow,
    )


# ------------------------------------------------------------------------------------ sprites
@dataclass(frozen=True, eq=False)
class Sprite:
    """A rendered plant at mosaic resolution, placed at global mosaic pixel ``(top, left)``.

    Attributes:
        top: Global mosaic row of the sprite's first row.
        left: Global mosaic column of the sprite's first column.
        colour: ``(h, w, 3)`` float32 BGR premultiplied by *alpha*.
        alpha: ``(h, w)`` float32 leaf coverage in ``[0, 1]``.
        shadow: ``(h, w)`` float32 darkening of the ground under and beside the plant, ``[0, 1)``.
    """

    top: int
    left: int
    colour: F32
    alpha: F32
    shadow: F32


def render_sprite(
    geom: PlantGeometry,
    row_px: float,
    col_px: float,
    m_per_px: float,
    light_dir: tuple[float, float],
    shadow_strength: float = 0.35,
) -> Sprite:
    """Rasterise *geom* centred at global mosaic pixel ``(row_px, col_px)`` (pixel-centre convention).

    Leaves are drawn with 2× (4× for plants under 8 px) supersampling and area-averaged, so edges are
    anti-aliased and the coverage matches the polygons to a fraction of a pixel.

    Args:
        geom: The plant.
        row_px: Centre row (``y_field_m / m_per_px``).
        col_px: Centre column (``x_field_m / m_per_px``).
        m_per_px: Mosaic resolution.
        light_dir: Unit vector towards the sun in ``(d_col, d_row)``; the plant's shadow falls opposite.
        shadow_strength: Darkening of the ground in the plant's shadow (0 = none).
    """
    r_px = geom.radius_m / m_per_px
    ss = 2 if r_px >= 8 else 4
    lx, ly = light_dir
    sh_off = 0.18 * r_px
    sh_blur = max(0.12 * r_px, 0.7)
    half = math.ceil(r_px + sh_off + 3 * sh_blur) + 2
    top, left = math.floor(row_px) - half, math.floor(col_px) - half
    n = 2 * half + 1
    N = n * ss
    colour = np.zeros((N, N, 3), np.float32)
    alpha = np.zeros((N, N), np.float32)
    f = 16.0  # fixed-point factor for shift=4
    oc = (col_px - left) * ss + 0.5 * (ss - 1)
    orow = (row_px - top) * ss + 0.5 * (ss - 1)
    k = ss / m_per_px

    def to_fixed(points_m: F64, dx: float = 0.0, dy: float = 0.0) -> NDArray[np.int32]:
        pts = np.column_stack([oc + points_m[:, 0] * k + dx, orow + points_m[:, 1] * k + dy])
        return np.round(pts * f).astype(np.int32)

    occl = 0.045 * r_px * ss
    mask = np.zeros((N, N), np.float32)
    for leaf in geom.leaves:
        poly = to_fixed(leaf.polygon_m)
        if leaf.casts_shadow and alpha.any():
            sh = to_fixed(leaf.polygon_m, -lx * occl, -ly * occl)
            x0, y0 = np.maximum(sh.min(axis=0) // 16 - 8, 0)
            x1, y1 = np.minimum(sh.max(axis=0) // 16 + 9, N)
            if x1 > x0 and y1 > y0:
                roi = mask[y0:y1, x0:x1]
                roi[:] = 0.0
                cv2.fillPoly(roi, [sh - np.array([x0 * 16, y0 * 16], np.int32)], 1.0, cv2.LINE_8, 4)
                roi = cv2.GaussianBlur(roi, (0, 0), max(occl * 0.8, 1.0))
                colour[y0:y1, x0:x1] *= (1.0 - 0.38 * roi)[..., None]
        cv2.fillPoly(colour, [poly], tuple(float(c) for c in leaf.colour_bgr), cv2.LINE_8, 4)
        cv2.fillPoly(alpha, [poly], 1.0, cv2.LINE_8, 4)
        if leaf.veins_m and leaf.vein_bgr is not None:
            thick = max(1, round(leaf.vein_width_m * k))
            vc = tuple(float(c) for c in leaf.vein_bgr)
            cv2.polylines(colour, [to_fixed(v) for v in leaf.veins_m], False, vc, thick, cv2.LINE_8, 4)
    rng = np.random.default_rng(geom.seed + 1)
    if geom.centre_radius_m > 0:
        yy, xx = np.ogrid[0:N, 0:N]
        d2 = ((xx - oc) ** 2 + (yy - orow) ** 2) / (geom.centre_radius_m * k) ** 2
        wc = (0.55 * np.exp(-d2)).astype(np.float32)
        colour += (geom.centre_bgr[None, None, :] * alpha[..., None] - colour) * wc[..., None]
    if geom.crinkle > 0:
        tex = cv2.GaussianBlur(rng.standard_normal((N, N)).astype(np.float32), (0, 0), 0.9 * ss)
        tex *= np.float32(geom.crinkle / max(float(tex.std()), 1e-6))
        colour *= (1.0 + tex)[..., None]
    if geom.wax > 0:
        blobs = np.zeros((N, N), np.float32)
        for _ in range(int(6 + 10 * geom.radius_m / 0.06)):
            rr = rng.uniform(0.0, 0.85) * r_px * ss
            th = rng.uniform(0.0, 2.0 * math.pi)
            ax = (
                max(1, round(rng.uniform(0.06, 0.16) * r_px * ss)),
                max(1, round(rng.uniform(0.03, 0.07) * r_px * ss)),
            )
            cv2.ellipse(
                blobs,
                (round(oc + rr * math.cos(th)), round(orow + rr * math.sin(th))),
                ax,
                float(rng.uniform(0, 180)),
                0,
                360,
                float(rng.uniform(0.4, 1.0)),
                -1,
            )
        blobs = cv2.GaussianBlur(blobs, (0, 0), 0.04 * r_px * ss + 0.5) * np.float32(geom.wax)
        colour += ((np.float32(215.0) * alpha)[..., None] - colour) * (blobs * 0.5)[..., None]
    colour *= alpha[..., None]  # premultiplied: nothing outside the leaves
    np.clip(colour, 0.0, 255.0, out=colour)
    colour1 = cv2.resize(colour, (n, n), interpolation=cv2.INTER_AREA)
    alpha1 = cv2.resize(alpha, (n, n), interpolation=cv2.INTER_AREA)
    M = np.float32([[1, 0, -lx * sh_off], [0, 1, -ly * sh_off]])
    shadow = cv2.warpAffine(alpha1, M, (n, n), flags=cv2.INTER_LINEAR, borderValue=0.0)
    shadow = cv2.GaussianBlur(shadow, (0, 0), sh_blur) * np.float32(shadow_strength)
    return Sprite(top, left, colour1, alpha1, shadow)


def composite(canvas: F32, top: int, left: int, sprite: Sprite) -> None:
    """Blend *sprite* into *canvas* (float32 BGR) whose first pixel is global ``(top, left)``; in place."""
    H, W = canvas.shape[:2]
    h, w = sprite.alpha.shape
    r0, c0 = max(sprite.top - top, 0), max(sprite.left - left, 0)
    r1, c1 = min(sprite.top - top + h, H), min(sprite.left - left + w, W)
    if r1 <= r0 or c1 <= c0:
        return
    sr = slice(r0 - (sprite.top - top), r1 - (sprite.top - top))
    sc = slice(c0 - (sprite.left - left), c1 - (sprite.left - left))
    region = canvas[r0:r1, c0:c1]
    region *= (1.0 - sprite.shadow[sr, sc])[..., None]
    region *= (1.0 - sprite.alpha[sr, sc])[..., None]
    region += sprite.colour[sr, sc]
