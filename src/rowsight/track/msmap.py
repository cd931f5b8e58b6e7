"""An earlier pass's multispectral NDVI map registered to today's plants, and sampled per plant.

The NDVI map (a :class:`~rowsight.core.georaster.GeoRaster` in its own ``map`` frame) comes from another
flight or pass with GNSS-grade georeferencing: a few centimetres off and slightly rotated. It must be
registered before use, and never used silently when it cannot be:

1. :func:`map_blobs` finds the plants in the map: NDVI above Otsu's level (clamped to a vegetation range),
   connected components, small ones dropped; each blob's centroid (map frame) and equivalent radius.
2. :func:`register_map` matches those blobs to the plants' current field positions. Hypotheses are the
   translations that put one blob on one plant (within ``max_offset_m`` of the prior); the one with the most
   plants that find a blob within ``inlier_m`` wins (RANSAC over single correspondences, exhaustive because
   the sets are small), then mutual-nearest matches and :func:`rowsight.track.registration.fit_rigid_2d`
   refine a rotation and translation three times. The result is a :class:`MapRegistration`; ``ok`` is False,
   with a reason, when too few plants match or the residual is too high.
3. :func:`sample_map` gives each plant's NDVI statistics inside its disk in the registered map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.arrays import frozen
from rowsight.core.errors import InputError
from rowsight.core.georaster import GeoRaster
from rowsight.core.transforms import Pose2D
from rowsight.track.registration import fit_rigid_2d
from rowsight.vision.ndvi import ndvi_vegetation


@dataclass(frozen=True)
class MapRegistration:
    """The map frame's pose in the field frame, or why there is none.

    Attributes:
        ok: True when the map may be used.
        reason: ``""`` when ok, else one line (too few matches, residual too high, no blobs).
        T_field_map: Best estimate (the prior when nothing matched).
        residual_m: RMS distance of the matched pairs after the fit, metres (NaN without matches).
        n_matched: Matched plant–blob pairs.
        n_blobs: Plant blobs found in the map.
    """

    ok: bool
    reason: str
    T_field_map: Pose2D
    residual_m: float
    n_matched: int
    n_blobs: int = 0


@dataclass(frozen=True, eq=False)
class MapBlobs:
    """Plant blobs of an NDVI map: ``xy_m`` ``(N, 2)`` centroids (map frame) and ``radius_m`` ``(N,)``."""

    xy_m: NDArray[np.float64]
    radius_m: NDArray[np.float64]
    level: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "xy_m", frozen(np.asarray(self.xy_m, dtype=np.float64).reshape(-1, 2)))
        object.__setattr__(self, "radius_m", frozen(np.asarray(self.radius_m, dtype=np.float64).reshape(-1)))

    def __len__(self) -> int:
        return len(self.radius_m)


def map_blobs(ndvi_map: GeoRaster, min_radius_m: float = 0.03,
              level_range: tuple[float, float] = (0.3, 0.6)) -> MapBlobs:
    """Plant blobs of *ndvi_map* (see the module docstring); blobs with an equivalent radius below
    *min_radius_m* (weeds, noise) are dropped."""
    if not isinstance(ndvi_map, GeoRaster):
        raise InputError("map_blobs", "a GeoRaster", type(ndvi_map).__name__)
    mask, level = ndvi_vegetation(ndvi_map.values, level_range, step=1)
    n, _labels, stats, cents = cv2.connectedComponentsWithStats(mask.view(np.uint8), connectivity=8)
    area_m2 = stats[1:, cv2.CC_STAT_AREA].astype(np.float64) * ndvi_map.m_per_px ** 2
    radius = np.sqrt(area_m2 / math.pi)
    keep = radius >= min_radius_m
    xy = ndvi_map.px_to_xy(cents[1:][keep]) if n > 1 else np.zeros((0, 2))
    return MapBlobs(xy, radius[keep], level)


def _matches(a: NDArray[np.float64], b: NDArray[np.float64], gate_m: float) -> tuple[NDArray[np.int64], ...]:
    """Mutual nearest pairs ``(ia, ib)`` of point sets *a*, *b* closer than *gate_m*."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    jb = np.argmin(d, axis=1)
    ia_back = np.argmin(d, axis=0)
    ia = np.arange(len(a))
    ok = (ia_back[jb] == ia) & (d[ia, jb] < gate_m)
    return ia[ok], jb[ok]


def register_map(ndvi_map: GeoRaster, plants_xy_field_m: ArrayLike, *, prior: Pose2D | None = None,
                 max_offset_m: float = 0.3, inlier_m: float = 0.05, min_matches: int = 3,
                 max_residual_m: float = 0.03, min_match_fraction: float = 0.5,
                 blobs: MapBlobs | None = None) -> MapRegistration:
    """Register the map to the plants' field positions (module docstring).

    Args:
        ndvi_map: The earlier pass's NDVI map.
        plants_xy_field_m: ``(N, 2)`` current plant centres in the field frame, metres.
        prior: Expected ``T_field_map`` (identity: the map's georeference taken as the field's).
        max_offset_m: Largest translation from the prior that is searched.
        inlier_m: A plant and a blob closer than this (after the transform) match.
        min_matches: Fewest matched pairs for ``ok``.
        max_residual_m: Largest RMS residual for ``ok``.
        min_match_fraction: Least fraction of the plants inside the map's extent that must match for ``ok``.
        blobs: Precomputed :func:`map_blobs`, or ``None``.
    """
    plants = np.asarray(plants_xy_field_m, dtype=np.float64).reshape(-1, 2)
    plants = plants[np.isfinite(plants).all(axis=1)]
    T0 = prior if prior is not None else Pose2D.identity()
    bl = blobs if blobs is not None else map_blobs(ndvi_map)
    if len(bl) == 0:
        return MapRegistration(False, "no plant blobs in the map", T0, math.nan, 0, 0)
    src = bl.xy_m
    guess = T0.apply(src)
    # one-correspondence hypotheses: translations that put blob j on plant i
    shifts = (plants[:, None, :] - guess[None, :, :]).reshape(-1, 2)
    shifts = shifts[np.linalg.norm(shifts, axis=1) <= max_offset_m]
    if len(shifts) == 0:
        return MapRegistration(False, f"no plant within {max_offset_m:g} m of a map blob", T0, math.nan, 0, len(bl))
    moved = guess[None, :, :] + shifts[:, None, :]  # (S, B, 2)
    d = np.linalg.norm(plants[None, :, None, :] - moved[:, None, :, :], axis=3).min(axis=2)  # (S, P)
    score = (d < inlier_m).sum(axis=1) - 1e-3 * np.minimum(d, inlier_m).sum(axis=1) / inlier_m
    best = shifts[int(np.argmax(score))]
    T = Pose2D(best[0], best[1], 0.0) @ T0
    ia = ib = np.zeros(0, np.int64)
    for _ in range(3):
        ia, ib = _matches(plants, T.apply(src), inlier_m)
        if len(ia) < 2:
            break
        T = fit_rigid_2d(src[ib], plants[ia], allow_rotation=len(ia) >= 3)
    ia, ib = _matches(plants, T.apply(src), inlier_m)
    residual = float(np.sqrt(np.mean(np.sum((T.apply(src[ib]) - plants[ia]) ** 2, axis=1)))) if len(ia) else math.nan
    if len(ia) < min_matches:
        return MapRegistration(False, f"{len(ia)} plants matched map blobs (fewer than {min_matches})", T, residual,
                               len(ia), len(bl))
    x0, x1, y0, y1 = ndvi_map.extent_xy_m()
    in_map = T.inverse().apply(plants)
    n_in = int(((in_map[:, 0] >= x0) & (in_map[:, 0] <= x1) & (in_map[:, 1] >= y0) & (in_map[:, 1] <= y1)).sum())
    if len(ia) < min_match_fraction * n_in:
        return MapRegistration(False, f"{len(ia)} of the {n_in} plants over the map matched (below "
                               f"{min_match_fraction:g})", T, residual, len(ia), len(bl))
    if not residual <= max_residual_m:
        return MapRegistration(False, f"residual {residual:.3f} m above {max_residual_m:g} m", T, residual, len(ia),
                               len(bl))
    return MapRegistration(True, "", T, residual, len(ia), len(bl))


@dataclass(frozen=True, eq=False)
class MapSample:
    """Per-plant NDVI of the map inside each plant's disk: ``mean``, ``p10`` ``(N,)`` (NaN where no cell with
    data lies inside), ``count`` ``(N,)`` cells used."""

    mean: NDArray[np.float64]
    p10: NDArray[np.float64]
    count: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.count)


def sample_map(ndvi_map: GeoRaster, T_field_map: Pose2D | MapRegistration, xy_field_m: ArrayLike,
               radius_m: ArrayLike) -> MapSample:
    """NDVI statistics of the map cells whose centres lie within each plant's disk.

    Args:
        ndvi_map: The NDVI map (map frame).
        T_field_map: The map's pose in the field, or a :class:`MapRegistration` (refused unless ``ok``).
        xy_field_m: ``(N, 2)`` plant centres, field frame.
        radius_m: ``(N,)`` (or scalar) disk radii, metres.

    Raises:
        InputError: An unregistered map (``MapRegistration.ok`` False), or mismatched shapes.
    """
    if isinstance(T_field_map, MapRegistration):
        if not T_field_map.ok:
            raise InputError("sample_map", "a registered map (MapRegistration.ok)", T_field_map.reason)
        T_field_map = T_field_map.T_field_map
    xy = np.asarray(xy_field_m, dtype=np.float64).reshape(-1, 2)
    r = np.broadcast_to(np.asarray(radius_m, dtype=np.float64), (len(xy),))
    centre_px = ndvi_map.xy_to_px(T_field_map.inverse().apply(xy))
    h, w = ndvi_map.shape
    vals = ndvi_map.values
    mean, p10 = np.full(len(xy), np.nan), np.full(len(xy), np.nan)
    count = np.zeros(len(xy), np.int64)
    for i, ((c, rr), rad) in enumerate(zip(centre_px, r, strict=True)):
        rp = rad / ndvi_map.m_per_px
        if not (np.isfinite(c) and np.isfinite(rr) and np.isfinite(rp)):
            continue
        c0, c1 = max(math.floor(c - rp), 0), min(math.ceil(c + rp) + 1, w)
        r0, r1 = max(math.floor(rr - rp), 0), min(math.ceil(rr + rp) + 1, h)
        if c1 <= c0 or r1 <= r0:
            continue
        cc, rrg = np.meshgrid(np.arange(c0, c1), np.arange(r0, r1))
        inside = (cc - c) ** 2 + (rrg - rr) ** 2 <= rp ** 2
        v = vals[r0:r1, c0:c1][inside]
        v = v[np.isfinite(v)]
        count[i] = v.size
        if v.size:
            mean[i], p10[i] = float(v.mean()), float(np.quantile(v, 0.1))
    return MapSample(frozen(mean), frozen(p10), frozen(count))
