"""The simulated world: a raster over the gantry frame (soil, stones, light) plus one 3-D sprite per plant.

Cell ``(row, col)`` is centred at gantry ``(x0 + col · cell_m, y0 + row · cell_m)``. The composite (what a
camera sees from above) holds for every cell the top surface's colour, height (gantry z, metres), owner
(instance id, 0 = soil) and material. Removing a plant re-composites its window from the soil and the other
sprites, so whatever it covered shows again. ``world.npz`` holds the soil layers, the sprites and a JSON
header with the grid and the lighting; it is written with fixed zip timestamps (byte-identical per seed).
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.sim.topdown.noise import fbm
from rowsight.sim.topdown.texture import SoilStyle, render_soil
from rowsight.sim.weeding.plants import GREEN, STONE, Sprite3D

WORLD_FORMAT = "rowsight-weeding-world"
WORLD_VERSION = 1
_SPRITE_KEYS = ("rgb", "height_m", "material", "shade")
#: Soil heights are stored in this unit (int16: ±3.2 m), and quantised to it when drawn.
SOIL_Z_UNIT_M = 1e-4


def quantised_soil_z(z_m: NDArray[np.floating]) -> NDArray[np.int16]:
    """Soil heights in :data:`SOIL_Z_UNIT_M` units."""
    return np.clip(np.rint(np.asarray(z_m, np.float64) / SOIL_Z_UNIT_M), -32767, 32767).astype(np.int16)


def soil_z_from_units(q: NDArray[np.int16]) -> NDArray[np.float32]:
    """Soil heights in metres from :data:`SOIL_Z_UNIT_M` units (the one conversion, for drawing and loading)."""
    return q.astype(np.float32) * np.float32(SOIL_Z_UNIT_M)


@dataclass(frozen=True)
class Grid:
    """The world raster's placement: cell ``(0, 0)`` centred at ``(x0_m, y0_m)``, ``shape`` = (rows, cols)."""

    x0_m: float
    y0_m: float
    cell_m: float
    shape: tuple[int, int]

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """``(row, col)`` of the cell holding gantry ``(x, y)`` (may be outside the grid)."""
        return round((y_m - self.y0_m) / self.cell_m), round((x_m - self.x0_m) / self.cell_m)


@dataclass(eq=False)
class World:
    """Soil layers, sprites and the current composite.

    Attributes:
        grid: Raster placement.
        soil_rgb: ``(H, W, 3)`` uint8 soil albedo (RGB).
        soil_z_m: ``(H, W)`` float32 soil height, gantry z metres.
        soil_material: ``(H, W)`` uint8 0 soil, 3 stone.
        light: ``(H, W)`` uint8 direct light reaching each cell (255 full sun; the gantry's shadow band lower).
        sprites: Plants in drawing order (higher surfaces win).
        header: Lighting and sensor parameters of the scene (JSON-able).
        rgb, z_m, owner, material, shade: The composite ``(H, W[, 3])``: albedo (uint8 RGB), top surface height
            (float32 gantry z), instance id (uint16, 0 = soil), material (uint8), plant shadow on what is below
            (float32 0-1).
    """

    grid: Grid
    soil_rgb: NDArray[np.uint8]
    soil_z_m: NDArray[np.float32]
    soil_material: NDArray[np.uint8]
    light: NDArray[np.uint8]
    sprites: list[Sprite3D]
    header: dict[str, Any] = field(default_factory=dict)
    rgb: NDArray[np.uint8] = field(init=False)
    z_m: NDArray[np.float32] = field(init=False)
    owner: NDArray[np.uint16] = field(init=False)
    material: NDArray[np.uint8] = field(init=False)
    shade: NDArray[np.float32] = field(init=False)

    def __post_init__(self) -> None:
        self.rgb = self.soil_rgb.copy()
        self.z_m = self.soil_z_m.copy()
        self.owner = np.zeros(self.grid.shape, np.uint16)
        self.material = self.soil_material.copy()
        self.shade = np.zeros(self.grid.shape, np.float32)
        self._composite((0, self.grid.shape[0], 0, self.grid.shape[1]))

    def _composite(self, win: tuple[int, int, int, int]) -> None:
        r0, r1, c0, c1 = win
        sl = (slice(r0, r1), slice(c0, c1))
        self.rgb[sl] = self.soil_rgb[sl]
        self.z_m[sl] = self.soil_z_m[sl]
        self.owner[sl] = 0
        self.material[sl] = self.soil_material[sl]
        self.shade[sl] = 0
        for sp in self.sprites:
            h, w = sp.material.shape
            a0, a1, b0, b1 = max(sp.top, r0), min(sp.top + h, r1), max(sp.left, c0), min(sp.left + w, c1)
            if a1 <= a0 or b1 <= b0:
                continue
            ss = (slice(a0 - sp.top, a1 - sp.top), slice(b0 - sp.left, b1 - sp.left))
            ws = (slice(a0, a1), slice(b0, b1))
            self.shade[ws] = 1 - (1 - self.shade[ws]) * (1 - sp.shade[ss].astype(np.float32) / 255)
            z = self.soil_z_m[ws] + sp.height_m[ss]
            m = (sp.material[ss] > 0) & (z > self.z_m[ws])
            self.rgb[ws][m] = sp.rgb[ss][m]
            self.z_m[ws][m] = z[m]
            self.owner[ws][m] = sp.plant_id
            self.material[ws][m] = sp.material[ss][m]

    def remove(self, plant_id: int) -> bool:
        """Take a plant out (its window is re-composited); ``False`` when it is not (or no longer) there."""
        idx = [i for i, sp in enumerate(self.sprites) if sp.plant_id == plant_id]
        if not idx:
            return False
        sp = self.sprites.pop(idx[0])
        h, w = sp.material.shape
        H, W = self.grid.shape
        win = (max(sp.top, 0), min(sp.top + h, H), max(sp.left, 0), min(sp.left + w, W))
        if win[1] > win[0] and win[3] > win[2]:
            self._composite(win)
        return True

    @property
    def plant_ids(self) -> tuple[int, ...]:
        return tuple(sp.plant_id for sp in self.sprites)

    def green_owner(self) -> NDArray[np.uint16]:
        """``(H, W)`` owner where the surface is green leaf tissue, else 0 (what the GT instance map marks)."""
        return np.where(self.material == GREEN, self.owner, 0).astype(np.uint16)

    def lit_rgb(self) -> NDArray[np.float32]:
        """``(H, W, 3)`` float32 radiance under the scene's light, 0-255 at full sun on a white cell."""
        k = (self.light.astype(np.float32) / 255) * (1 - 0.8 * self.shade)
        leaf = self.owner > 0
        # plants' own cast shadows fall on what is below them, not on their top leaves
        k = np.where(leaf, self.light.astype(np.float32) / 255, k)
        return self.rgb.astype(np.float32) * k[..., None]

    def soil_radiance(self) -> NDArray[np.float32]:
        """``(H, W, 3)`` float32 radiance of the soil itself (under the plants: in their shade)."""
        k = (self.light.astype(np.float32) / 255) * (1 - 0.8 * self.shade)
        k = np.where(self.owner > 0, k * 0.5, k)
        return self.soil_rgb.astype(np.float32) * k[..., None]

    # -------------------------------------------------------------------------------------------- files
    def save(self, path: str | Path) -> Path:
        """Write ``world.npz`` (deterministic bytes)."""
        arrays: dict[str, NDArray[Any]] = {"soil_rgb": self.soil_rgb, "soil_z": quantised_soil_z(self.soil_z_m),
                                           "soil_material": self.soil_material, "light": self.light}
        boxes = np.array([[sp.plant_id, sp.top, sp.left, *sp.material.shape] for sp in self.sprites],
                         dtype=np.int64).reshape(-1, 5)
        arrays["sprite_boxes"] = boxes
        for key in _SPRITE_KEYS:
            parts = [getattr(sp, key).reshape(-1, 3) if key == "rgb" else getattr(sp, key).ravel()
                     for sp in self.sprites]
            arrays[f"sprite_{key}"] = np.concatenate(parts) if parts else np.zeros((0, 3) if key == "rgb" else 0)
        g = self.grid
        head = {"format": WORLD_FORMAT, "version": WORLD_VERSION, "x0_m": g.x0_m, "y0_m": g.y0_m,
                "cell_m": g.cell_m, **self.header}
        arrays["header"] = np.frombuffer(json.dumps(head, sort_keys=True).encode(), dtype=np.uint8)
        p = Path(path)
        with zipfile.ZipFile(p, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
            for name, arr in arrays.items():
                buf = io.BytesIO()
                np.lib.format.write_array(buf, np.ascontiguousarray(arr), allow_pickle=False)
                zf.writestr(zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0)), buf.getvalue(),
                            compress_type=zipfile.ZIP_DEFLATED, compresslevel=1)
        return p

    @staticmethod
    def load(path: str | Path) -> World:
        """Read ``world.npz``.

        Raises:
            InputError: Not a world file of this version, or inconsistent arrays (naming the file).
        """
        p = Path(path)
        try:
            with np.load(p, allow_pickle=False) as z:
                a = {k: z[k] for k in z.files}
            head = json.loads(a["header"].tobytes().decode())
            if head.get("format") != WORLD_FORMAT or head.get("version") != WORLD_VERSION:
                raise InputError(p, f"a {WORLD_FORMAT} file, version {WORLD_VERSION}", repr(head.get("format")))
            shape = a["soil_z"].shape
            grid = Grid(float(head["x0_m"]), float(head["y0_m"]), float(head["cell_m"]), (shape[0], shape[1]))
            sprites = _unpack_sprites(a)
        except InputError:
            raise
        except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
            raise InputError(p, "a readable world.npz", f"{type(exc).__name__}: {exc}"[:100]) from None
        extra = {k: v for k, v in head.items() if k not in ("format", "version", "x0_m", "y0_m", "cell_m")}
        return World(grid, a["soil_rgb"], soil_z_from_units(a["soil_z"]), a["soil_material"], a["light"], sprites,
                     extra)


def _unpack_sprites(a: Mapping[str, NDArray[Any]]) -> list[Sprite3D]:
    out: list[Sprite3D] = []
    offset = 0
    for pid, top, left, h, w in a["sprite_boxes"].tolist():
        n = h * w
        parts = {k: a[f"sprite_{k}"][offset:offset + n] for k in _SPRITE_KEYS}
        if any(len(v) != n for v in parts.values()):
            raise ValueError("sprite arrays shorter than their boxes")
        out.append(Sprite3D(int(pid), int(top), int(left), parts["rgb"].reshape(h, w, 3).astype(np.uint8),
                            parts["height_m"].reshape(h, w).astype(np.float32),
                            parts["material"].reshape(h, w).astype(np.uint8),
                            parts["shade"].reshape(h, w).astype(np.uint8)))
        offset += n
    return out


# ------------------------------------------------------------------------------------------------ soil
def soil_layers(
    rng: np.random.Generator, grid: Grid, undulation_m: float, clod_m: float, stones_per_m2: float,
    residue_per_m2: float,
) -> tuple[NDArray[np.uint8], NDArray[np.float32], NDArray[np.uint8], float]:
    """Soil albedo (RGB), height (gantry z) and material (stones), and the sun azimuth in the world grid.

    The albedo is the top-down simulator's soil (a random palette blend, clods, grain, residue); the height
    is a low-frequency undulation of amplitude *undulation_m* (decimetre scale), clods of *clod_m* and
    raised stones (3-12 mm radius) that are also drawn in the albedo.
    """
    H, W = grid.shape
    cell = grid.cell_m
    style = SoilStyle.random(rng, residue_density_per_m2=residue_per_m2)
    style = SoilStyle(**{**style.__dict__, "stone_density_per_m2": 0.0})
    bgr = render_soil(style, 0, 0, H, W, cell)
    seed = int(rng.integers(2**31 - 1))
    und = fbm(0, 0, H, W, (0.45 / cell, 0.2 / cell), (0.7, 0.3), seed, step=8)
    clods = fbm(0, 0, H, W, (0.03 / cell, 0.012 / cell), (0.6, 0.4), seed + 1, step=1)
    z = (undulation_m * und / max(float(np.abs(und).max()), 1e-6)
         + clod_m * clods / max(float(np.abs(clods).max()), 1e-6))
    material = np.zeros((H, W), np.uint8)
    n = int(rng.poisson(stones_per_m2 * H * W * cell * cell))
    for _ in range(n):
        r, c = rng.uniform(0, H), rng.uniform(0, W)
        a = rng.uniform(0.003, 0.012) / cell
        b = a * rng.uniform(0.5, 0.9)
        ang = rng.uniform(0, 180)
        half = math.ceil(a) + 2
        r0, c0 = max(int(r) - half, 0), max(int(c) - half, 0)
        r1, c1 = min(int(r) + half + 1, H), min(int(c) + half + 1, W)
        if r1 <= r0 or c1 <= c0:
            continue
        yy, xx = np.mgrid[r0:r1, c0:c1]
        ca, sa = math.cos(math.radians(ang)), math.sin(math.radians(ang))
        u, v = (xx - c) * ca + (yy - r) * sa, -(xx - c) * sa + (yy - r) * ca
        q = 1 - (u / a) ** 2 - (v / b) ** 2
        m = q > 0
        grey = np.array([rng.uniform(95, 165)] * 3) * rng.uniform(0.96, 1.04, 3)
        lit = 1 + 0.3 * (u * style.light_dir[0] + v * style.light_dir[1]) / a
        bgr[r0:r1, c0:c1][m] = (grey[None, :] * np.clip(lit[m], 0.7, 1.3)[:, None])[:, ::-1]
        z[r0:r1, c0:c1][m] += (b * cell * 0.8 * np.sqrt(q[m])).astype(np.float32)
        material[r0:r1, c0:c1][m] = STONE
    rgb = np.clip(bgr[:, :, ::-1], 0, 255).astype(np.uint8)
    return rgb, soil_z_from_units(quantised_soil_z(z)), material, style.sun_azimuth_rad


def shadow_band(rng: np.random.Generator, grid: Grid, patch_m: Sequence[float]) -> tuple[NDArray[np.uint8], str]:
    """Direct light per cell with the gantry frame's shadow: a soft band along a gantry axis across the patch.

    Returns the ``(H, W)`` uint8 light (255 full sun, the band's core 0.3-0.55 of it) and a description.
    """
    H, W = grid.shape
    along_x = bool(rng.random() < 0.5)
    pos = rng.uniform(0.1, 0.7) * (patch_m[1] if along_x else patch_m[0])
    width, pen = rng.uniform(0.03, 0.07), rng.uniform(0.008, 0.025)
    tilt = math.radians(rng.normal(0, 3))
    ambient = rng.uniform(0.3, 0.55)
    xs = grid.x0_m + np.arange(W, dtype=np.float32) * grid.cell_m
    ys = grid.y0_m + np.arange(H, dtype=np.float32) * grid.cell_m
    xx, yy = np.meshgrid(xs, ys)
    d = (yy - pos - math.tan(tilt) * xx) if along_x else (xx - pos - math.tan(tilt) * yy)
    inside = np.clip((width / 2 - np.abs(d)) / pen + 0.5, 0, 1)
    light = 1 - (1 - ambient) * inside
    what = f"shadow band along {'x' if along_x else 'y'} at {pos:.2f} m"
    return np.clip(np.rint(light * 255), 0, 255).astype(np.uint8), what

