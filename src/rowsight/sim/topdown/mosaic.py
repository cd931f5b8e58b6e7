"""The field mosaic: a lazily rendered, tiled top-down image of the ground with all plants on it.

Global mosaic pixel ``(row, col)`` is the field point ``(x_field_m, y_field_m) = (col, row) · m_per_px``
(pixel centres). Tiles of ``tile_px × tile_px`` are rendered on first use (soil, then weeds, then crops)
and kept in a small LRU cache; :meth:`FieldMosaic.window` hands the frame renderer one contiguous array
around the camera footprint and re-assembles it only when the footprint leaves it.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
from numpy.typing import NDArray

from rowsight.sim.topdown.field import PlantTable
from rowsight.sim.topdown.plants import Sprite, composite, render_sprite
from rowsight.sim.topdown.texture import SoilStyle, render_soil


class FieldMosaic:
    """Ground image of a field at *m_per_px*, rendered tile by tile on demand.

    Args:
        plants: The plants to draw.
        soil: The soil's look (also gives the sun direction for shading and plant shadows).
        m_per_px: Resolution in metres per pixel (usually the camera's ground sampling distance).
        tile_px: Tile side in pixels. Larger tiles → fewer, slower renders.
        max_tiles: Tiles kept in memory (each ``tile_px² · 3`` bytes).
        plant_shadow: Darkening of the ground in the plants' own shadows (0 = none).
    """

    def __init__(
        self,
        plants: PlantTable,
        soil: SoilStyle,
        m_per_px: float,
        *,
        tile_px: int = 512,
        max_tiles: int = 64,
        plant_shadow: float = 0.35,
    ) -> None:
        self.plants, self.soil, self.m_per_px = plants, soil, float(m_per_px)
        self.tile_px, self.max_tiles, self.plant_shadow = int(tile_px), int(max_tiles), float(plant_shadow)
        self._tiles: OrderedDict[tuple[int, int], NDArray[np.uint8]] = OrderedDict()
        self._sprites: OrderedDict[int, Sprite] = OrderedDict()
        self._window: tuple[int, int, NDArray[np.uint8]] | None = None
        self.tiles_rendered = 0
        # Which plants touch which tile (sprites reach beyond the leaves by the shadow and blur).
        self._by_tile: dict[tuple[int, int], list[int]] = {}
        order = np.lexsort((plants.ids, -plants.class_ids))  # weeds first (drawn below crops), then by id
        T = self.tile_px
        for i in order:
            r = float(plants.radius_m[i]) / self.m_per_px * 1.6 + 6
            row, col = plants.y_field_m[i] / self.m_per_px, plants.x_field_m[i] / self.m_per_px
            for ti in range(math.floor((row - r) / T), math.floor((row + r) / T) + 1):
                for tj in range(math.floor((col - r) / T), math.floor((col + r) / T) + 1):
                    self._by_tile.setdefault((ti, tj), []).append(int(i))

    def _sprite(self, i: int) -> Sprite:
        sp = self._sprites.get(i)
        if sp is None:
            p = self.plants
            sp = render_sprite(
                p.geometry[i],
                p.y_field_m[i] / self.m_per_px,
                p.x_field_m[i] / self.m_per_px,
                self.m_per_px,
                self.soil.light_dir,
                self.plant_shadow,
            )
            self._sprites[i] = sp
            if len(self._sprites) > 96:
                self._sprites.popitem(last=False)
        else:
            self._sprites.move_to_end(i)
        return sp

    def tile(self, ti: int, tj: int) -> NDArray[np.uint8]:
        """Tile ``(ti, tj)``: global rows ``[ti·T, (ti+1)·T)``, columns ``[tj·T, (tj+1)·T)``; uint8 BGR."""
        key = (ti, tj)
        t = self._tiles.get(key)
        if t is not None:
            self._tiles.move_to_end(key)
            return t
        T = self.tile_px
        canvas = render_soil(self.soil, ti * T, tj * T, T, T, self.m_per_px)
        for i in self._by_tile.get(key, ()):
            composite(canvas, ti * T, tj * T, self._sprite(i))
        t = np.clip(canvas + 0.5, 0.0, 255.0).astype(np.uint8)
        t.setflags(write=False)
        self._tiles[key] = t
        self.tiles_rendered += 1
        if len(self._tiles) > self.max_tiles:
            self._tiles.popitem(last=False)
        return t

    def region(self, r0: int, c0: int, r1: int, c1: int) -> NDArray[np.uint8]:
        """A new array of global rows ``[r0, r1)`` and columns ``[c0, c1)``."""
        T = self.tile_px
        out = np.empty((r1 - r0, c1 - c0, 3), np.uint8)
        for ti in range(math.floor(r0 / T), math.floor((r1 - 1) / T) + 1):
            for tj in range(math.floor(c0 / T), math.floor((c1 - 1) / T) + 1):
                a0, a1 = max(r0, ti * T), min(r1, (ti + 1) * T)
                b0, b1 = max(c0, tj * T), min(c1, (tj + 1) * T)
                out[a0 - r0 : a1 - r0, b0 - c0 : b1 - c0] = self.tile(ti, tj)[
                    a0 - ti * T : a1 - ti * T, b0 - tj * T : b1 - tj * T
                ]
        return out

    def window(self, r0: int, c0: int, r1: int, c1: int) -> tuple[NDArray[np.uint8], int, int]:
        """An array covering global rows ``[r0, r1)`` and columns ``[c0, c1)`` (read-only, maybe larger).

        The array's origin is ``(r0, c0)`` rounded down to the tile grid — a function of the request
        alone, so a frame warps from the same origin (and gives the same bytes) whatever was rendered
        before it. The last window is reused while it has that origin and covers the request.

        Returns:
            ``(array, row0, col0)``: the array and the global pixel of its first element.
        """
        T = self.tile_px
        wr, wc = math.floor(r0 / T) * T, math.floor(c0 / T) * T
        w = self._window
        if w is not None:
            ar, ac, arr = w
            if (ar, ac) == (wr, wc) and r1 <= ar + arr.shape[0] and c1 <= ac + arr.shape[1]:
                return arr, wr, wc
        arr = self.region(wr, wc, math.ceil(r1 / T) * T + T, math.ceil(c1 / T) * T + T)
        arr.setflags(write=False)
        self._window = (wr, wc, arr)
        return arr, wr, wc
