"""Per-plant geometry from a label map: centre of mass, ellipse diameters, box and area, in pixels and metres.

Paper 002 (§2.6, Fig. 3B) measures each plant's mask by its centre of mass ``W_c`` and the minimum and
maximum diameters ``W_d``, ``W_b`` of "the ellipsoid" of the mask. rowsight's reading: the ellipse with the
mask's second moments. A filled ellipse of semi-axes ``a ≥ b`` has variances ``a²/4`` and ``b²/4`` along its
axes, so the diameters are ``4·√λ`` of the covariance's eigenvalues ``λ``. The covariance is that of the
pixel *squares* (the centres' covariance plus ``1/12`` px² per axis), so a disk of diameter 40 px measures
40 px, not 39.9.

**Metric versions** (with a :class:`~rowsight.core.camera.Camera`; all geometry goes through it):

* every plant pixel is back-projected (:meth:`Camera.backproject`) at its own depth, or — where depth is
  missing — at the median depth of its plant's valid pixels, or — with no depth at all — intersected with
  the ground plane ``z = 0`` (:meth:`Camera.pixel_to_ground`);
* a pixel's **ground footprint** is the area of the quadrilateral its four corners project to (horizontal
  ``(x, y)`` components, shoelace formula); ``area_m2`` is the sum over the plant's pixels;
* ``centre_xy_m`` is the footprint-weighted mean of the pixel centres' ``(x, y)`` (the centre of mass on the
  ground, in the camera's robot frame — the gantry frame in the weeding app);
* the metric diameters come from the footprint-weighted covariance of those points (plus each footprint's
  own ``A/12``), as in pixels.

Everything is vectorised with ``np.bincount`` over the labelled pixels; the cost is linear in the number of
plant pixels (four back-projections each for the metric columns).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rowsight.core.arrays import frozen
from rowsight.core.camera import Camera
from rowsight.core.errors import InputError


@dataclass(frozen=True, eq=False)
class PlantGeometry:
    """Geometry of every labelled plant, one row each (rows in increasing label order).

    Attributes:
        label: ``(N,)`` int64 label value of each row in the label map.
        centre_px: ``(N, 2)`` float64 centre of mass ``(u, v)``, pixels.
        min_diameter_px, max_diameter_px: ``(N,)`` minor and major diameter of the moment ellipse, pixels.
        angle_rad: ``(N,)`` direction of the major axis in the image, radians from +u towards +v.
        xyxy: ``(N, 4)`` float64 boxes on pixel edges, ``[x1, y1, x2, y2]``.
        area_px: ``(N,)`` float64 pixel counts.
        area_m2: ``(N,)`` area on the ground, m² (NaN without a camera).
        min_diameter_m, max_diameter_m: ``(N,)`` moment-ellipse diameters on the ground, metres (NaN without a
            camera).
        centre_xy_m: ``(N, 2)`` centre of mass on the ground in the camera's robot frame, metres (NaN without).
        depth_source: ``(N,)`` str: ``"depth"`` (every pixel had depth), ``"partial"`` (missing pixels at the
            plant's median depth), ``"ground"`` (no depth: the ground plane) or ``"none"`` (no camera).
    """

    label: NDArray[np.int64]
    centre_px: NDArray[np.float64]
    min_diameter_px: NDArray[np.float64]
    max_diameter_px: NDArray[np.float64]
    angle_rad: NDArray[np.float64]
    xyxy: NDArray[np.float64]
    area_px: NDArray[np.float64]
    area_m2: NDArray[np.float64]
    min_diameter_m: NDArray[np.float64]
    max_diameter_m: NDArray[np.float64]
    centre_xy_m: NDArray[np.float64]
    depth_source: NDArray[np.str_]

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            object.__setattr__(self, name, frozen(np.array(getattr(self, name))))

    def __len__(self) -> int:
        return len(self.label)


def _ellipse(sw: NDArray[np.float64], mx: NDArray[np.float64], my: NDArray[np.float64],
             sxx: NDArray[np.float64], syy: NDArray[np.float64], sxy: NDArray[np.float64],
             extra: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Minor and major diameters and major-axis angle from weighted sums (``extra``: per-axis variance added)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        cxx = sxx / sw - mx * mx + extra
        cyy = syy / sw - my * my + extra
        cxy = sxy / sw - mx * my
    tr, det = cxx + cyy, cxx * cyy - cxy * cxy
    disc = np.sqrt(np.maximum(tr * tr / 4 - det, 0.0))
    l1, l2 = tr / 2 + disc, np.maximum(tr / 2 - disc, 0.0)
    angle = 0.5 * np.arctan2(2 * cxy, cxx - cyy)
    return 4 * np.sqrt(l2), 4 * np.sqrt(l1), angle


def _check(labels: NDArray[np.generic], camera: Camera | None, depth_m: NDArray[np.generic] | None
           ) -> NDArray[np.int64]:
    lab = np.asarray(labels)
    if lab.ndim != 2 or not np.issubdtype(lab.dtype, np.integer):
        raise InputError("plant_geometry", "an (H, W) integer label map", f"{lab.dtype} of shape {lab.shape}")
    if lab.size and lab.min() < 0:
        raise InputError("plant_geometry", "labels >= 0 (0 = soil)", f"minimum {lab.min()}")
    if camera is not None:
        w, h = camera.intrinsics.size
        if lab.shape != (h, w):
            raise InputError("plant_geometry", f"a label map of the camera's size {w}x{h} px",
                             f"{lab.shape[1]}x{lab.shape[0]} px")
    if depth_m is not None and np.shape(depth_m) != lab.shape:
        raise InputError("plant_geometry", f"a depth image of the labels' shape {lab.shape}",
                         f"shape {np.shape(depth_m)}")
    return lab.astype(np.int64, copy=False)


def plant_geometry(labels: NDArray[np.integer], camera: Camera | None = None,
                   depth_m: NDArray[np.floating] | None = None) -> PlantGeometry:
    """The :class:`PlantGeometry` of every non-zero label of *labels*.

    Args:
        labels: ``(H, W)`` integer label map, 0 = soil.
        camera: The camera of the image (for the metric columns), or ``None``.
        depth_m: ``(H, W)`` z-depth in metres aligned to the labels (NaN = hole), or ``None`` (the ground plane).

    Returns:
        One row per label present.

    Raises:
        InputError: Not a 2-D non-negative integer map, or sizes that differ from the camera's or the depth's.
    """
    lab = _check(labels, camera, depth_m)
    w = lab.shape[1]
    flat = lab.ravel()
    idx = np.flatnonzero(flat)
    present, inv = np.unique(flat[idx], return_inverse=True)
    n = len(present)
    u = (idx % w).astype(np.float64)
    v = (idx // w).astype(np.float64)
    ones = np.bincount(inv, minlength=n).astype(np.float64)

    def s(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.bincount(inv, weights=x, minlength=n)

    mu, mv = s(u) / np.maximum(ones, 1), s(v) / np.maximum(ones, 1)
    dmin, dmax, ang = _ellipse(ones, mu, mv, s(u * u), s(v * v), s(u * v), np.full(n, 1 / 12))
    xyxy = np.empty((n, 4))
    for k, (fn, arr, off) in enumerate(((np.minimum, u, 0), (np.minimum, v, 0), (np.maximum, u, 1),
                                        (np.maximum, v, 1))):
        col = np.full(n, np.inf if fn is np.minimum else -np.inf)
        fn.at(col, inv, arr)
        xyxy[:, k] = col + off
    nan = np.full(n, np.nan)
    metric = (nan, nan.copy(), nan.copy(), np.full((n, 2), np.nan), np.full(n, "none"))
    if camera is not None and n:
        metric = _metric(camera, depth_m, idx, inv, u, v, n)
    return PlantGeometry(present.astype(np.int64), np.column_stack([mu, mv]).reshape(-1, 2), dmin, dmax, ang,
                         xyxy.reshape(-1, 4), ones, *metric)


def _metric(camera: Camera, depth_m: NDArray[np.floating] | None, idx: NDArray[np.int64], inv: NDArray[np.int64],
            u: NDArray[np.float64], v: NDArray[np.float64], n: int
            ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                       NDArray[np.str_]]:
    """Area, diameters, centre (metres) and depth source of each plant (see the module docstring)."""
    source = np.full(n, "ground")
    d = np.full(len(idx), np.nan)
    if depth_m is not None:
        raw = np.asarray(depth_m, dtype=np.float64).ravel()[idx]
        ok = np.isfinite(raw) & (raw > 0)
        d[ok] = raw[ok]
        n_ok = np.bincount(inv, weights=ok, minlength=n)
        med = np.full(n, np.nan)
        for k in np.flatnonzero(n_ok):
            med[k] = np.median(raw[ok & (inv == k)])
        d = np.where(ok, d, med[inv])
        total = np.bincount(inv, minlength=n)
        source = np.where(n_ok == total, "depth", np.where(n_ok > 0, "partial", "ground"))
    offs = ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5))
    uv = np.column_stack([u, v])
    has = np.isfinite(d)

    def project(points_uv: NDArray[np.float64]) -> NDArray[np.float64]:
        xy = np.full((len(points_uv), 2), np.nan)
        if has.any():
            xy[has] = camera.backproject(points_uv[has], d[has])[:, :2]
        if (~has).any():
            xy[~has] = camera.pixel_to_ground(points_uv[~has])
        return xy

    centre = project(uv)
    corners = [project(uv + np.array(o)) for o in offs]
    area = np.zeros(len(idx))
    for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
        area += a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
    area = np.abs(area) / 2
    good = np.isfinite(area) & np.isfinite(centre).all(axis=1)
    wgt = np.where(good, area, 0.0)
    cx, cy = np.where(good, centre[:, 0], 0.0), np.where(good, centre[:, 1], 0.0)

    def s(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.bincount(inv, weights=x, minlength=n)

    sw = s(wgt)
    with np.errstate(invalid="ignore", divide="ignore"):
        mx, my = s(wgt * cx) / sw, s(wgt * cy) / sw
        extra = s(wgt * wgt) / sw / 12.0
    dmin, dmax, _ = _ellipse(sw, mx, my, s(wgt * cx * cx), s(wgt * cy * cy), s(wgt * cx * cy), extra)
    bad = sw <= 0
    area_m2 = np.where(bad, np.nan, sw)
    dmin, dmax = np.where(bad, np.nan, dmin), np.where(bad, np.nan, dmax)
    return area_m2, dmin, dmax, np.column_stack([np.where(bad, np.nan, mx), np.where(bad, np.nan, my)]), source


__all__ = ["PlantGeometry", "plant_geometry"]
