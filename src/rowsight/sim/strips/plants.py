"""3-D plants: cabbage rosettes of curved, cupped leaves as triangle meshes with per-facet reflectance.

Each leaf is a surface over (s along the midrib, t across it): the midrib rises from the stem and droops
towards the tip, the blade widens to an obovate outline and its edges curl up. Outer (older) leaves spread
low and reach the canopy radius; inner (younger) ones stand steeper and shorter, closing into a head. The
mesh is scaled so its largest horizontal distance from the stem is the drawn radius exactly and its highest
point is the drawn height. Reflectance per facet: five channels (linear R, G, B; red band; NIR) from the
species' palette, the plant's nitrogen status, the leaf's age and a little facet-to-facet mottling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rowsight.io.strips_scene import WEED_CODE, class_code, plant_class
from rowsight.sim.strips.layout import PlantSpec

#: Facets along and across a leaf.
LEAF_STEPS_S, LEAF_STEPS_T = 6, 4
#: Channels of a facet's reflectance.
R, G, B, RED, NIR = range(5)


@dataclass(frozen=True)
class Palette:
    """One species' reflectances: well fed and nitrogen-deficient (5 channels each), and its waxy gloss."""

    healthy: NDArray[np.float64]
    needy: NDArray[np.float64]
    gloss: float


@dataclass(frozen=True)
class Look:
    """The seed's plant look: palettes, leaf outline and cupping, leaf counts."""

    palettes: dict[str, Palette]
    leaf_width: tuple[float, float]
    cup: tuple[float, float]
    leaves: tuple[int, int]
    midrib_gain: float


def draw_look(rng: np.random.Generator) -> Look:
    """Colours and shapes for this seed (so a pipeline tuned on some seeds meets new looks on others)."""
    j = lambda a, s=0.12: np.asarray(a) * rng.uniform(1 - s, 1 + s, len(a))  # noqa: E731
    green_h = j([0.075, 0.140, 0.125, 0.055, 0.48])  # glaucous blue-green: waxy bloom lifts blue
    green_n = j([0.150, 0.185, 0.080, 0.115, 0.36])  # yellowish, pale
    red_h = j([0.095, 0.045, 0.110, 0.070, 0.47])  # purple: green absorbed by anthocyanins
    red_n = j([0.140, 0.090, 0.115, 0.120, 0.35])
    for a in (green_h, red_h):
        a[NIR] = np.clip(a[NIR], 0.40, 0.55)
        a[RED] = np.clip(a[RED], 0.04, 0.085)
    for a in (green_n, red_n):
        a[NIR] = np.clip(a[NIR], 0.30, 0.40)
    red_h[RED] = max(red_h[RED], green_h[RED] + 0.008)
    return Look(
        palettes={"cabbage": Palette(green_h, green_n, float(rng.uniform(0.03, 0.08))),
                  "red_cabbage": Palette(red_h, red_n, float(rng.uniform(0.015, 0.05))),
                  "weed": Palette(j([0.06, 0.16, 0.04, 0.05, 0.45]), j([0.09, 0.17, 0.05, 0.08, 0.40]), 0.01)},
        leaf_width=(float(rng.uniform(0.38, 0.5)), float(rng.uniform(0.55, 0.75))),
        cup=(float(rng.uniform(0.05, 0.2)), float(rng.uniform(0.3, 0.55))),
        leaves=(int(rng.integers(7, 10)), int(rng.integers(12, 17))),
        midrib_gain=float(rng.uniform(1.1, 1.35)),
    )


@dataclass(frozen=True, eq=False)
class PlantMesh:
    """One plant's triangles in the field frame and what each facet is.

    Attributes:
        spec: The plant.
        tris: ``(T, 3, 3)`` float64 vertices, field metres.
        normals: ``(T, 3)`` unit normals (pointing up).
        refl: ``(T, 5)`` reflectance (linear R, G, B, red band, NIR).
        gloss: ``(T,)`` specular strength.
        relative_height: ``(T,)`` facet centre height / plant height (0 soil .. 1 top).
        radius_m: The true canopy radius (largest horizontal vertex distance from the stem).
        height_m: The true height (highest vertex).
        ndvi: Area-weighted (seen from above) mean NDVI of the facets.
        instance: Instance id (0 for weeds).
        code: ``gt/classes`` code.
    """

    spec: PlantSpec
    tris: NDArray[np.float64]
    normals: NDArray[np.float64]
    refl: NDArray[np.float64]
    gloss: NDArray[np.float64]
    relative_height: NDArray[np.float64]
    radius_m: float
    height_m: float
    ndvi: float
    instance: int
    code: int


def _leaf_grid(rng: np.random.Generator, look: Look, age: float, weed: bool) -> NDArray[np.float64]:
    """One leaf's vertices ``(S+1, T+1, 3)`` in a local frame: x along the midrib (horizontal), z up."""
    s = np.linspace(0.0, 1.0, LEAF_STEPS_S + 1)[:, None]
    t = np.linspace(-1.0, 1.0, LEAF_STEPS_T + 1)[None, :]
    reach = 0.5 + 0.5 * age ** 0.7  # outer leaves reach the radius, inner ones half of it
    elev = math.radians(15 + (1 - age) * 55 + rng.uniform(-8, 8))  # inner leaves stand steeper
    width = rng.uniform(*look.leaf_width) * (0.5 if weed else 1.0)
    droop = rng.uniform(0.1, 0.35) * age
    rho = reach * s
    z = np.tan(elev) * reach * (s - droop * s ** 2 / max(1e-6, 1.0)) * 0.6
    # obovate blade: narrow at the petiole, widest past the middle, a blunt rounded tip
    half = width * reach * np.sqrt(np.clip(1 - ((s - 0.62) / 0.64) ** 2, 0, 1)) * (0.4 + 0.6 * np.sqrt(s))
    cup = rng.uniform(*look.cup) * (1.2 - age)
    wave = 0.08 * half * np.sin(9.0 * s + rng.uniform(0, 6.28)) * np.abs(t)
    x = rho - (0.12 + 0.45 * s ** 4) * half * t ** 2  # curled edges pull in; the tip rounds off
    y = half * t
    zz = z + cup * half * t ** 2 + wave
    return np.stack(np.broadcast_arrays(x, y, zz), axis=-1)


def _triangles(grid: NDArray[np.float64]) -> NDArray[np.float64]:
    a, b = grid[:-1, :-1], grid[1:, :-1]
    c, d = grid[1:, 1:], grid[:-1, 1:]
    t1 = np.stack([a, b, c], axis=-2).reshape(-1, 3, 3)
    t2 = np.stack([a, c, d], axis=-2).reshape(-1, 3, 3)
    return np.concatenate([t1, t2])


def _facet_uv(n_tris: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Each triangle's (s, |t|) at its centre, in the order :func:`_triangles` emits them."""
    s = (np.arange(LEAF_STEPS_S)[:, None] + 0.5) / LEAF_STEPS_S
    t = np.abs((np.arange(LEAF_STEPS_T)[None, :] + 0.5) / LEAF_STEPS_T * 2 - 1)
    s, t = np.broadcast_arrays(s, t)
    return np.tile(s.reshape(-1), 2)[:n_tris], np.tile(t.reshape(-1), 2)[:n_tris]


def build_plant(rng: np.random.Generator, spec: PlantSpec, look: Look) -> PlantMesh:
    """The rosette of *spec*: leaves at golden-angle azimuths, scaled to its radius and height exactly."""
    weed = spec.species == "weed"
    lo, hi = look.leaves
    n_leaves = int(rng.integers(4, 8)) if weed else round(lo + (hi - lo) * min(1.0, spec.radius_m / 0.2))
    phase = rng.uniform(0, 2 * math.pi)
    tris, ages, s_all, t_all = [], [], [], []
    for k in range(n_leaves):
        age = 1.0 - k / max(1, n_leaves - 1) if n_leaves > 1 else 1.0
        phi = phase + k * math.radians(137.5) + rng.normal(0, 0.12)
        g = _leaf_grid(rng, look, age, weed)
        c, s = math.cos(phi), math.sin(phi)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        tri = _triangles(g @ rot.T)
        tris.append(tri)
        ages.append(np.full(len(tri), age))
        fs, ft = _facet_uv(len(tri))
        s_all.append(fs)
        t_all.append(ft)
    v = np.concatenate(tris)
    v[..., 2] -= min(0.0, float(v[..., 2].min()))
    r_now = float(np.hypot(v[..., 0], v[..., 1]).max())
    h_now = float(v[..., 2].max())
    v[..., :2] *= spec.radius_m / r_now
    v[..., 2] *= spec.height_m / max(h_now, 1e-9)
    v[..., 0] += spec.xy_m[0]
    v[..., 1] += spec.xy_m[1]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    n *= np.where(n[:, 2:3] < 0, -1.0, 1.0)
    area_xy = 0.5 * np.abs(n[:, 2])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    age = np.concatenate(ages)
    fs, ft = np.concatenate(s_all), np.concatenate(t_all)
    refl = _reflectance(rng, look, spec, age, fs, ft)
    ndvi_f = (refl[:, NIR] - refl[:, RED]) / (refl[:, NIR] + refl[:, RED])
    ndvi = float((ndvi_f * area_xy).sum() / max(area_xy.sum(), 1e-12))
    zc = v[..., 2].mean(axis=1)
    if weed:
        instance, code = 0, WEED_CODE
    else:
        instance, code = spec.id, class_code(plant_class(spec.species, spec.radius_m))
    gloss = look.palettes[spec.species].gloss * (0.5 + age) * rng.uniform(0.7, 1.3, len(v))
    return PlantMesh(spec, v, n, refl, gloss, zc / max(spec.height_m, 1e-9),
                     float(np.hypot(v[..., 0] - spec.xy_m[0], v[..., 1] - spec.xy_m[1]).max()),
                     float(v[..., 2].max()), ndvi, instance, code)


def _reflectance(rng: np.random.Generator, look: Look, spec: PlantSpec, age: NDArray[np.float64],
                 s: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    pal = look.palettes[spec.species]
    deficit = np.clip(1.0 - spec.nitrogen, 0.0, 1.0)
    # older (outer) leaves show a deficit first; the youngest keep most of their colour
    d = np.clip(np.clip(1.6 * (deficit - 0.3), 0.0, 1.0) * (0.6 + 0.5 * age), 0.0, 1.0)[:, None]
    refl = pal.healthy[None, :] * (1 - d) + pal.needy[None, :] * d
    rib = (t < 0.3) & (s < 0.85)
    gain = np.where(rib, look.midrib_gain, 1.0)[:, None] * np.ones((1, 5))
    gain[rib, RED] = 1.0 + 0.2 * (look.midrib_gain - 1.0)  # the midrib is paler in the visible, not in the bands
    gain[rib, NIR] = 1.0
    mottle = rng.normal(1.0, 0.04, (len(refl), 1)) * rng.normal(1.0, 0.02, (len(refl), 5))
    return np.clip(refl * gain * mottle, 0.005, 0.95)


__all__ = ["Look", "Palette", "PlantMesh", "build_plant", "draw_look"]
