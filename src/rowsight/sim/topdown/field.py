"""Field layout: crop rows, plant positions, weeds, and the ground-truth boxes of plants in view.

Field frame (see :mod:`rowsight.core.transforms`): x along the rows, y across them, metres. Bed 0 is
centred on ``y = 0``; further beds lie towards ``-y``, so the side ``y > 0`` is free (headland) — the
``leave-reenter`` scenario drives out there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtri
from scipy.stats import poisson

from rowsight.core.arrays import frozen
from rowsight.core.camera import Camera
from rowsight.core.transforms import Pose2D
from rowsight.sim.topdown.noise import hash2, hash_uniform
from rowsight.sim.topdown.plants import CROP_SPECIES, LeafStyle, PlantGeometry, make_geometry

#: ``class_ids`` of the plant table and the frame truth (the :class:`~rowsight.core.detections.Detections`
#: convention: 0 = crop, 1 = weed).
CROP, WEED = 0, 1

# Lettuce leaf extent (radius, metres) at growth stages 1…4 is 0.012 + 0.0155·stage: 2.8, 4.3, 5.9, 7.4 cm
# (LettuceMOT rosette-stage boxes are ≈ 100 px ≈ 0.117 m wide at 1.5 m). Other crops are this times
# their factor (cabbage 1.35).
_SIZE_A, _SIZE_B = 0.012, 0.0155
_SPECIES_SCALE = {"lettuce": 1.0, "cabbage": 1.35, "oakleaf": 1.05, "endive": 1.1, "spinach": 0.85}


def crop_size_m(crop: str, growth: float, size_scale: float = 1.0) -> float:
    """Nominal leaf extent (radius, metres) of a *crop* plant at *growth* stage (1…4).

    Args:
        crop: A crop species (unknown names get the lettuce size).
        growth: Growth stage, 1…4.
        size_scale: Factor on the species' size at every stage (a field of larger or smaller plants).
    """
    base = _SIZE_A + _SIZE_B * float(growth)
    return base * _SPECIES_SCALE.get(crop, 1.0) * size_scale


@dataclass(frozen=True)
class RowLayout:
    """Crop rows parallel to the field x axis, grouped in beds.

    Args:
        rows_per_bed: Rows in each bed (LettuceMOT: 2).
        beds: Number of beds. The robot drives along bed 0.
        row_spacing_m: Distance between neighbouring rows of a bed.
        bed_spacing_m: Distance between the centres of neighbouring beds (towards ``-y``).
    """

    rows_per_bed: int = 2
    beds: int = 1
    row_spacing_m: float = 0.30
    bed_spacing_m: float = 1.5

    @property
    def rows_y_m(self) -> tuple[float, ...]:
        """The y coordinate of every row (metres), bed 0 first."""
        out = []
        for b in range(self.beds):
            yc = -b * self.bed_spacing_m
            for k in range(self.rows_per_bed):
                out.append(yc + (k - (self.rows_per_bed - 1) / 2.0) * self.row_spacing_m)
        return tuple(out)



@dataclass(frozen=True, eq=False)
class PlantTable:
    """All plants of a simulated field as struct-of-arrays (read-only), one row per plant.

    Attributes:
        ids: ``(N,)`` int64 persistent ids (crops first, 1…, in order of x; weeds after them).
        class_ids: ``(N,)`` int64, :data:`CROP` (0) or :data:`WEED` (1).
        species: ``(N,)`` str, e.g. ``"lettuce"`` or ``"grass"``.
        x_field_m: ``(N,)`` float64 centre x in the field frame, metres.
        y_field_m: ``(N,)`` float64 centre y in the field frame, metres.
        radius_m: ``(N,)`` float64 leaf extent: largest distance of a leaf from the centre, metres.
        stage: ``(N,)`` int64 growth stage 1 (seedling) … 4 (heading).
        growth: ``(N,)`` float64 continuous growth stage the plant was drawn with.
        row: ``(N,)`` int64 index into :attr:`RowLayout.rows_y_m`, -1 for weeds.
        hull_m: ``(N, K, 2)`` float64 convex hull of the leaves relative to the centre, metres (padded
            by repeating the last vertex).
        geometry: The leaves of each plant (what is drawn).
    """

    ids: NDArray[np.int64]
    class_ids: NDArray[np.int64]
    species: NDArray[np.str_]
    x_field_m: NDArray[np.float64]
    y_field_m: NDArray[np.float64]
    radius_m: NDArray[np.float64]
    stage: NDArray[np.int64]
    growth: NDArray[np.float64]
    row: NDArray[np.int64]
    hull_m: NDArray[np.float64]
    geometry: tuple[PlantGeometry, ...]

    def __post_init__(self) -> None:
        for name in (
            "ids",
            "class_ids",
            "species",
            "x_field_m",
            "y_field_m",
            "radius_m",
            "stage",
            "growth",
            "row",
            "hull_m",
        ):
            frozen(np.asarray(getattr(self, name)))

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def kind(self) -> NDArray[np.str_]:
        """``(N,)`` ``"crop"`` or ``"weed"``."""
        return np.where(self.class_ids == CROP, "crop", "weed")

    @property
    def xy_field_m(self) -> NDArray[np.float64]:
        """``(N, 2)`` plant centres in the field frame, metres."""
        return np.column_stack([self.x_field_m, self.y_field_m])

    @property
    def is_crop(self) -> NDArray[np.bool_]:
        return self.class_ids == CROP

    def index_of(self, plant_id: int) -> int:
        """Row of the plant with id *plant_id*. Raises ``KeyError`` if there is none."""
        hit = np.flatnonzero(self.ids == plant_id)
        if len(hit) == 0:
            raise KeyError(f"no plant with id {plant_id}")
        return int(hit[0])

    def boxes_in_view(
        self, camera: Camera, T_field_robot: Pose2D, candidates: NDArray[np.int64] | None = None
    ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """Plants visible in the image taken at *T_field_robot*, with their boxes.

        The box of a plant is the axis-aligned bounding box of its leaves (convex hull projected through
        *camera*), in MOTChallenge pixel-edge coordinates (pixel ``i`` spans ``[i, i+1)``), clipped to
        ``[0, W] × [0, H]``. A plant is listed while any part of its leaves is inside the image.

        Args:
            camera: The camera (intrinsics and ``T_robot_camera``).
            T_field_robot: True robot pose.
            candidates: Rows to consider (default all); pass a pre-filtered set for speed.

        Returns:
            ``(rows (n,), xyxy (n, 4), visibility (n,))``: table rows, clipped boxes, and the visible
            fraction of each box (clipped area / unclipped area, in ``(0, 1]``).
        """
        idx = np.arange(len(self)) if candidates is None else np.asarray(candidates, dtype=np.int64)
        if len(idx) == 0:
            return np.zeros(0, np.int64), np.zeros((0, 4)), np.zeros(0)
        hull = self.hull_m[idx] + np.stack([self.x_field_m[idx], self.y_field_m[idx]], axis=1)[:, None, :]
        n, k, _ = hull.shape
        xy_robot = T_field_robot.inverse().apply(hull.reshape(-1, 2))
        uv = camera.ground_to_pixel(xy_robot).reshape(n, k, 2) + 0.5  # pixel centres → pixel edges
        W, H = camera.intrinsics.width_px, camera.intrinsics.height_px
        finite = np.all(np.isfinite(uv), axis=(1, 2))
        uv = np.where(np.isfinite(uv), uv, 0.0)
        inside = (uv[..., 0] > 0) & (uv[..., 0] < W) & (uv[..., 1] > 0) & (uv[..., 1] < H)
        box = np.concatenate([uv.min(axis=1), uv.max(axis=1)], axis=1)
        clipped = box.copy()
        clipped[:, [0, 2]] = np.clip(clipped[:, [0, 2]], 0.0, W)
        clipped[:, [1, 3]] = np.clip(clipped[:, [1, 3]], 0.0, H)
        area = (box[:, 2] - box[:, 0]) * (box[:, 3] - box[:, 1])
        carea = (clipped[:, 2] - clipped[:, 0]) * (clipped[:, 3] - clipped[:, 1])
        keep = finite & inside.any(axis=1) & (carea > 0)
        vis = np.where(area > 0, carea / np.maximum(area, 1e-12), 0.0)
        order = np.argsort(self.ids[idx][keep], kind="stable")
        return idx[keep][order], clipped[keep][order], np.clip(vis[keep][order], 0.0, 1.0)

    def near(self, xy_field_m: Sequence[float], radius_m: float) -> NDArray[np.int64]:
        """Rows of plants whose leaves come within *radius_m* of a field point."""
        d = np.hypot(self.x_field_m - xy_field_m[0], self.y_field_m - xy_field_m[1])
        return np.flatnonzero(d <= radius_m + self.radius_m)


_WEED_CELL_M = 1.0
_MAX_WEEDS_PER_CELL = 64


def _uniforms(seed: int, a: NDArray[np.int64], b: int, streams: int) -> NDArray[np.float64]:
    """``(len(a), streams)`` uniforms in ``(0, 1)`` that depend only on ``(seed, a, b, stream)``."""
    st = np.arange(streams, dtype=np.int64)[None, :]
    u = hash_uniform(np.asarray(a, dtype=np.int64)[:, None], b * 1024 + st, seed).astype(np.float64)
    return np.clip(u + 0.5 / (1 << 24), 1e-9, 1.0 - 1e-9)


def make_field(
    layout: RowLayout,
    x_range_m: tuple[float, float],
    y_range_m: tuple[float, float],
    *,
    crop: str = "lettuce",
    growth_stage: float = 3.0,
    growth_variation: float = 0.4,
    plant_spacing_m: tuple[float, float] = (0.30, 0.35),
    position_jitter_m: float = 0.015,
    missing_rate: float = 0.05,
    weed_density_per_m2: float = 6.0,
    seed: int = 0,
    size_scale: float = 1.0,
    leaf_style: LeafStyle | None = None,
) -> PlantTable:
    """Lay out crops along the rows and scatter weeds over a rectangle of the field.

    The field is a pure function of *seed* and the layout arguments: every plant spot and weed is drawn
    from a hash of its own index, so any rectangle shows the same plants at the same places (two runs
    with one seed drive over the same field, whatever part of it they see). Ids are assigned within the
    rectangle: crops ``1…`` in order of x, then weeds.

    Args:
        layout: The rows.
        x_range_m: Field x extent to fill, metres.
        y_range_m: Field y extent to fill (rows outside it are skipped), metres.
        crop: Crop species, one of :data:`~rowsight.sim.topdown.plants.CROP_SPECIES`.
        growth_stage: Mean growth stage of the crop, 1 (seedling) … 4 (heading).
        growth_variation: Standard deviation of a plant's stage around the mean; larger → more mixed sizes.
        plant_spacing_m: ``(min, max)`` distance between neighbouring plant spots of a row: spots sit at
            the mean spacing, each shifted by up to a quarter of ``max - min``.
        position_jitter_m: Standard deviation of each plant's extra offset from its spot (both axes,
            clipped at 2 σ).
        missing_rate: Probability that a plant spot is empty.
        weed_density_per_m2: Mean number of weeds per m² (Poisson); 0 for none.
        seed: Seed of the field.
        size_scale: Factor on the crops' size at every growth stage (:func:`crop_size_m`).
        leaf_style: Colour, leaf count and leaf width of the crops (``None``: the species' own).

    Raises:
        ValueError: An unknown crop.
    """
    if crop not in CROP_SPECIES:
        raise ValueError(f"unknown crop {crop!r}; known: {', '.join(CROP_SPECIES)}")
    x0, x1 = x_range_m
    y0, y1 = y_range_m
    lo, hi = plant_spacing_m
    mean_gap, amp = (lo + hi) / 2.0, (hi - lo) / 4.0
    max_size = crop_size_m(crop, 4.0, size_scale)
    rows: list[tuple[float, float, float, int, float, float, int]] = []  # x, y, growth, row, size, yaw, seed
    for r, y_row in enumerate(layout.rows_y_m):
        if not (y0 - max_size <= y_row <= y1 + max_size):
            continue
        phase = float(_uniforms(seed + 101, np.array([r]), 0, 1)[0, 0]) * mean_gap
        j = np.arange(
            math.floor((x0 - max_size - phase) / mean_gap) - 2,
            math.ceil((x1 + max_size - phase) / mean_gap) + 3,
        )
        u = _uniforms(seed, j, r, 8)
        jit = np.clip(ndtri(u[:, 1:3]), -2.0, 2.0) * position_jitter_m
        xs = phase + j * mean_gap + amp * (2.0 * u[:, 0] - 1.0) + jit[:, 0]
        ys = y_row + jit[:, 1]
        g = np.clip(growth_stage + growth_variation * ndtri(u[:, 3]), 1.0, 4.0)
        keep = (u[:, 4] >= missing_rate) & (xs >= x0 - max_size) & (xs <= x1 + max_size)
        for k in np.flatnonzero(keep):
            size = crop_size_m(crop, float(g[k]), size_scale) * (0.93 + 0.14 * u[k, 5])
            plant_seed = int(hash2(np.array([j[k]]), np.array([r]), seed + 17)[0])
            rows.append(
                (float(xs[k]), float(ys[k]), float(g[k]), r, size, 2.0 * math.pi * u[k, 6], plant_seed)
            )
    rows.sort(key=lambda p: (p[0], p[1]))
    crops_xy = np.array([(p[0], p[1]) for p in rows]).reshape(-1, 2)
    crops_size = np.array([p[4] for p in rows])

    weeds = []
    if weed_density_per_m2 > 0:
        c = _WEED_CELL_M
        lam = weed_density_per_m2 * c * c
        for ci in range(math.floor(x0 / c), math.floor(x1 / c) + 1):
            for cj in range(math.floor(y0 / c), math.floor(y1 / c) + 1):
                key = np.array([ci * 100003 + cj])
                n = int(min(poisson.ppf(_uniforms(seed + 202, key, 0, 1)[0, 0], lam), _MAX_WEEDS_PER_CELL))
                if n == 0:
                    continue
                u = _uniforms(seed + 303, np.arange(n) + (ci * 100003 + cj) * _MAX_WEEDS_PER_CELL, 0, 5)
                for k in range(n):
                    wx, wy = (ci + u[k, 0]) * c, (cj + u[k, 1]) * c
                    if not (x0 <= wx <= x1 and y0 <= wy <= y1):
                        continue
                    if len(crops_xy) and np.any(
                        np.hypot(crops_xy[:, 0] - wx, crops_xy[:, 1] - wy) < 0.7 * crops_size
                    ):
                        continue  # under a crop: would be hidden
                    size = 0.008 + 0.027 * u[k, 2] ** 2
                    species = "grass" if u[k, 3] < 0.4 else "broadleaf"
                    wseed = int(hash2(key, np.array([k]), seed + 29)[0])
                    weeds.append((wx, wy, species, size, 2.0 * math.pi * u[k, 4], wseed))
    weeds.sort(key=lambda p: (p[0], p[1]))

    geoms: list[PlantGeometry] = []
    species_col: list[str] = []
    xs, ys, growth, stage, row_col, cls = [], [], [], [], [], []
    for x, y, g, r, size, yaw, seed in rows:
        geoms.append(make_geometry(crop, g, size, yaw, seed, leaf_style))
        species_col.append(crop)
        xs.append(x)
        ys.append(y)
        growth.append(g)
        stage.append(round(g))
        row_col.append(r)
        cls.append(CROP)
    for wx, wy, species, size, yaw, seed in weeds:
        geoms.append(make_geometry(species, 1.0, size, yaw, seed))
        species_col.append(species)
        xs.append(wx)
        ys.append(wy)
        st = 1 if size < 0.018 else 2
        growth.append(float(st))
        stage.append(st)
        row_col.append(-1)
        cls.append(WEED)
    k = max((len(g.hull_m) for g in geoms), default=1)
    hull = np.zeros((len(geoms), k, 2))
    for i, g in enumerate(geoms):
        h = g.hull_m
        hull[i, : len(h)] = h
        hull[i, len(h) :] = h[-1]
    n = len(geoms)
    return PlantTable(
        ids=np.arange(1, n + 1, dtype=np.int64),
        class_ids=np.asarray(cls, dtype=np.int64).reshape(n),
        species=np.asarray(species_col, dtype=str).reshape(n),
        x_field_m=np.asarray(xs, dtype=np.float64).reshape(n),
        y_field_m=np.asarray(ys, dtype=np.float64).reshape(n),
        radius_m=np.asarray([g.radius_m for g in geoms], dtype=np.float64).reshape(n),
        stage=np.asarray(stage, dtype=np.int64).reshape(n),
        growth=np.asarray(growth, dtype=np.float64).reshape(n),
        row=np.asarray(row_col, dtype=np.int64).reshape(n),
        hull_m=hull,
        geometry=tuple(geoms),
    )
