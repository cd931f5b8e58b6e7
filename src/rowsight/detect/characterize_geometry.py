"""Metric geometry of one plant's full-resolution outline for :mod:`rowsight.detect.characterize`.

:func:`outline_geometry` turns the outer contour of a plant's mask into its canopy centre and radius in the
robot frame — from depth when there is depth, else from the outline rays cut by a horizontal plane at an
assumed leaf-tip height (the assumption and its spread are explicit parameters, and the spread is propagated
into the 1-sigma outputs). :func:`soil_plane` fits the soil plane ``z = a·x + b·y + c`` to the depth of the
pixels off the vegetation mask.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.vision.circles import angular_extremes, fit_circle

#: Least fraction of outline pixels with a valid depth for the depth path.
MIN_DEPTH_FRACTION = 0.5


@dataclass(frozen=True)
class OutlineGeometry:
    """One plant's metric geometry (robot frame, metres) and image footprint (full-resolution pixels)."""

    cx_m: float
    cy_m: float
    radius_m: float
    radius_sd_m: float
    centre_sd_m: float
    soil_z_m: float
    top_z_m: float
    height_m: float
    min_diameter_m: float
    max_diameter_m: float
    area_m2: float
    xyxy_px: tuple[float, float, float, float]
    centroid_px: tuple[float, float]
    area_px: int
    depth_used: bool
    border_cut: bool = False
    #: ``(F,)`` float32 features of the learned radius correction (:mod:`rowsight.detect.radius_model`; before
    #: the correction), or ``None`` where not computed.
    radius_features: NDArray[np.float32] | None = field(default=None, compare=False, repr=False)

    def cut(self) -> OutlineGeometry:
        """The same geometry marked as cut by the image border."""
        return replace(self, border_cut=True)


def pixel_rays_robot(camera: Camera, cols: NDArray[np.integer], rows: NDArray[np.integer]) -> NDArray[np.float64]:
    """``(N, 3)`` robot-frame directions of the unit-z camera rays through integer pixels ``(cols, rows)``, from
    the intrinsics' cached table of undistorted rays (no per-call undistortion)."""
    w = camera.intrinsics.width_px
    xn = camera.intrinsics.pixel_rays[np.asarray(rows, np.int64) * w + np.asarray(cols, np.int64)]
    R = camera.T_robot_camera.R
    return xn @ R[:, :2].T + R[:, 2]


def backproject_px(camera: Camera, cols: NDArray[np.integer], rows: NDArray[np.integer],
                   depth_m: NDArray[np.floating]) -> NDArray[np.float64]:
    """``(N, 3)`` robot-frame points of integer pixels with their z-depths (NaN rows for a missing depth)."""
    d = np.asarray(depth_m, dtype=np.float64).copy()
    d[~(d > 0)] = np.nan
    return camera.T_robot_camera.t_m + d[:, None] * pixel_rays_robot(camera, cols, rows)


def soil_plane(camera: Camera, depth_m: NDArray[np.floating] | None, vegetation: NDArray[np.bool_],
               step: int = 8) -> tuple[float, float, float] | None:
    """``(a, b, c)`` of the soil plane ``z = a·x + b·y + c`` (robot frame) from every *step*-th pixel off the
    vegetation with a depth; one robust re-fit without residuals above 3 robust sigmas. ``None`` with fewer
    than 50 such pixels."""
    if depth_m is None:
        return None
    d = np.asarray(depth_m)[::step, ::step]
    veg = np.asarray(vegetation)[::step, ::step]
    ok = np.isfinite(d) & (d > 0) & ~veg
    if int(ok.sum()) < 50:
        return None
    rows, cols = np.nonzero(ok)
    p = backproject_px(camera, cols * step, rows * step, d[ok])
    return robust_plane(p[:, 0], p[:, 1], p[:, 2])


def robust_plane(x: NDArray[np.float64], y: NDArray[np.float64], z: NDArray[np.float64]
                 ) -> tuple[float, float, float]:
    """``(a, b, c)`` of ``z = a·x + b·y + c`` fitted to ``(N,)`` points, then re-fitted once without the
    residuals above 3 robust sigmas (when at least 20 points remain)."""
    a, b, c = _plane_fit(x, y, z)
    res = z - (a * x + b * y + c)
    s = 1.4826 * float(np.median(np.abs(res - np.median(res)))) + 1e-6
    good = np.abs(res) < 3 * s
    if int(good.sum()) >= 20:
        a, b, c = _plane_fit(x[good], y[good], z[good])
    return a, b, c


def _plane_fit(x: NDArray[np.float64], y: NDArray[np.float64], z: NDArray[np.float64]) -> tuple[float, float, float]:
    """Least-squares ``z = a·x + b·y + c`` by the 3×3 normal equations about the points' mean (well conditioned
    there; an SVD of the ``(N, 3)`` design costs 10× more for the same plane to ~1e-15)."""
    mx, my, mz = float(x.mean()), float(y.mean()), float(z.mean())
    dx, dy, dz = x - mx, y - my, z - mz
    sxx, sxy, syy = float(dx @ dx), float(dx @ dy), float(dy @ dy)
    det = sxx * syy - sxy * sxy
    if not det > 1e-18 * max(sxx * syy, 1e-300):
        return 0.0, 0.0, mz  # the points lie on a line: a level plane through them
    sxz, syz = float(dx @ dz), float(dy @ dz)
    a = (syy * sxz - sxy * syz) / det
    b = (sxx * syz - sxy * sxz) / det
    return a, b, mz - a * mx - b * my


def _rays(camera: Camera, uv: NDArray[np.float64]) -> NDArray[np.float64]:
    """Robot-frame directions ``(N, 3)`` of the unit-z camera rays through the integer pixels *uv*."""
    return pixel_rays_robot(camera, uv[:, 0].astype(np.int64), uv[:, 1].astype(np.int64))


def _on_plane(camera: Camera, rays_r: NDArray[np.float64], z_m: float) -> NDArray[np.float64]:
    """Robot-frame points where the rays meet the horizontal plane ``z = z_m``."""
    o = camera.T_robot_camera.t_m
    lam = (z_m - o[2]) / np.where(np.abs(rays_r[:, 2]) > 1e-12, rays_r[:, 2], np.nan)
    lam = np.where(lam > 0, lam, np.nan)
    return o + lam[:, None] * rays_r


def _footprint_m(camera: Camera, points: NDArray[np.float64], rays_r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Mean size of one pixel on a horizontal surface at each point: range/f · (1 + 1/cos θ)/2 (θ from vertical)."""
    rng = np.linalg.norm(points - camera.T_robot_camera.t_m, axis=1)
    cos_t = np.clip(-rays_r[:, 2] / np.linalg.norm(rays_r, axis=1), 0.05, 1.0)
    f = 0.5 * (camera.intrinsics.fx_px + camera.intrinsics.fy_px)
    return rng / f * 0.5 * (1.0 + 1.0 / cos_t)


def _disk(xy: NDArray[np.float64], foot: NDArray[np.float64], bins: int, edge_offset_px: float,
          max_tip_ratio: float = 0.0) -> tuple[float, float, float, float]:
    """``(cx, cy, R, fit_sd_centre)``: circle fit to the angular extremes, R the farthest point (+ edge offset).

    With *max_tip_ratio* > 0 the sectors whose extreme lies farther than that many times the median extreme
    distance are dropped (and the circle refitted without them): a rosette's leaf tips stay near one circle, so
    such a sector holds a neighbour's leaves or a weed given to this plant, not one of its own tips.
    """
    ok = np.isfinite(xy).all(axis=1)
    xy, foot = xy[ok], foot[ok]
    c = np.median(xy, axis=0)
    ext = angular_extremes(xy, c, bins)
    fit = fit_circle(ext, iterations=5)
    if fit.ok:  # re-bin around the fitted centre once (the median is pulled by a dense side)
        ext = angular_extremes(xy, np.array([fit.cx, fit.cy]), bins)
        fit = fit_circle(ext, iterations=5)
    if fit.ok:
        c = np.array([fit.cx, fit.cy])
    d = np.linalg.norm(xy - c, axis=1)
    if max_tip_ratio > 0 and fit.ok and len(ext) >= 8:
        de = np.linalg.norm(ext - c, axis=1)
        good = de <= max_tip_ratio * float(np.median(de))
        if 8 <= int(good.sum()) < len(ext):
            fit2 = fit_circle(ext[good], iterations=5)
            if fit2.ok:
                fit, c = fit2, np.array([fit2.cx, fit2.cy])
                d = np.linalg.norm(xy - c, axis=1)
                de = np.linalg.norm(ext - c, axis=1)
                good = de <= max_tip_ratio * float(np.median(de))
            lim = float(de[good].max()) if good.any() else float(d.max())
            d = np.where(d <= lim + 1e-9, d, -np.inf)
    j = int(np.argmax(d))
    sd_c = fit.sd_centre if fit.ok and math.isfinite(fit.sd_centre) else float(d[j]) / 2
    return float(c[0]), float(c[1]), float(d[j] + edge_offset_px * foot[j]), sd_c


def _outline(crop: NDArray[np.bool_], offset: tuple[int, int]) -> NDArray[np.float64] | None:
    contours, _ = cv2.findContours(crop.view(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    pts = np.vstack([c.reshape(-1, 2) for c in contours]).astype(np.float64)
    return pts + np.asarray(offset, dtype=np.float64)


def _depth_points(camera: Camera, crop: NDArray[np.bool_], depth: NDArray[np.floating], uv: NDArray[np.float64],
                  offset: tuple[int, int], rays_r: NDArray[np.float64], window_px: int = 7) -> NDArray[np.float64]:
    """Outline points at the local leaf height: each outline ray cut by the plane at the mean z of the mask's
    interior pixels (2 px inside the edge) within a *window_px* square around it (NaN rows: none there).

    An edge pixel's own depth may be the soil's behind the leaf (a mixed pixel): further on the far side, nearer
    on the near side; the interior's height next to it is the leaf's, and a leaf is smooth over a few pixels.
    """
    h, w = crop.shape
    interior = cv2.erode(crop.view(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    interior &= np.isfinite(depth) & (depth > 0)
    rows, cols = np.nonzero(interior)
    z = np.zeros((h, w), np.float32)
    if len(rows):
        z[rows, cols] = backproject_px(camera, cols + offset[0], rows + offset[1], np.asarray(depth)[rows, cols])[:, 2]
    k = (window_px, window_px)
    zs = cv2.boxFilter(z, -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    ns = cv2.boxFilter(interior.astype(np.float32), -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    cu = uv[:, 0].astype(np.int64) - offset[0]
    ru = uv[:, 1].astype(np.int64) - offset[1]
    n = ns[ru, cu]
    zl = np.where(n > 0, zs[ru, cu] / np.maximum(n, 1), np.nan)
    o = camera.T_robot_camera.t_m
    lam = (zl - o[2]) / np.where(np.abs(rays_r[:, 2]) > 1e-12, rays_r[:, 2], np.nan)
    return o + np.where(lam > 0, lam, np.nan)[:, None] * rays_r


def _top_z(camera: Camera, crop: NDArray[np.bool_], depth: NDArray[np.floating], offset: tuple[int, int]) -> float:
    """Robust top (95th percentile z) of every other mask pixel with a depth; NaN without any."""
    sub_m = crop[::2, ::2]
    sub_d = np.asarray(depth)[::2, ::2]
    ok = sub_m & np.isfinite(sub_d) & (sub_d > 0)
    if not ok.any():
        return math.nan
    rows, cols = np.nonzero(ok)
    return float(np.quantile(backproject_px(camera, cols * 2 + offset[0], rows * 2 + offset[1], sub_d[ok])[:, 2], 0.95))


def outline_geometry(crop: NDArray[np.bool_], offset: tuple[int, int], camera: Camera,
                     depth: NDArray[np.floating] | None, soil: tuple[float, float, float] | None, *, bins: int = 72,
                     edge_offset_px: float = 0.5, edge_height_ratio: float = 0.15,
                     edge_height_ratio_sd: float = 0.1, max_tip_ratio: float = 0.0) -> OutlineGeometry | None:
    """Centre, radius and footprint of the plant whose full-resolution mask is *crop* (its top-left at *offset*).

    Args:
        crop: ``(h, w)`` bool mask of the plant in a full-resolution window.
        offset: ``(col, row)`` of the window's top-left pixel in the image.
        camera: The camera (full resolution).
        depth: ``(h, w)`` z-depth of the window, metres (NaN none), or ``None``.
        soil: The soil plane from :func:`soil_plane`, or ``None`` (flat soil at ``z = 0``).
        bins: Angular sectors of the circle fit.
        edge_offset_px: Outward radius correction, in pixel footprints.
        edge_height_ratio: Without depth: the outline's height above the soil as a fraction of R.
        edge_height_ratio_sd: Its 1-sigma, propagated.
        max_tip_ratio: Sectors farther than this times the median tip distance are not the plant's (0: off).

    Returns:
        The geometry, or ``None`` when the window holds no outline.
    """
    uv = _outline(crop, offset)
    if uv is None or len(uv) < 3:
        return None
    rays_r = _rays(camera, uv)
    pts = None
    if depth is not None:
        p = _depth_points(camera, crop, depth, uv, offset, rays_r)
        if np.isfinite(p[:, 0]).mean() >= MIN_DEPTH_FRACTION:
            pts = p
    soil_at = (lambda x, y: soil[0] * x + soil[1] * y + soil[2]) if soil is not None else (lambda x, y: 0.0)
    extra_r = extra_c = 0.0
    used_depth = pts is not None
    if pts is not None:
        cx, cy, r, sd_c = _disk(pts[:, :2], _footprint_m(camera, pts, rays_r), bins, edge_offset_px, max_tip_ratio)
        soil_z = float(soil_at(cx, cy))
        top = _top_z(camera, crop, depth, offset)  # type: ignore[arg-type]
    else:
        # Rays cut by a horizontal plane z = soil + h are the soil-plane points scaled towards the camera's
        # foot by s = 1 − h / H (H: the camera above the soil); a circle fit commutes with that similarity,
        # so R = s·R0 and c = o + s·(c0 − o) with h = ratio·R: R = R0 / (1 + ratio·R0 / H).
        o = camera.T_robot_camera.t_m
        soil_z = float(soil_at(o[0], o[1])) if soil is not None else 0.0
        ground = _on_plane(camera, rays_r, soil_z)
        cx0, cy0, r0, sd_c0 = _disk(ground[:, :2], _footprint_m(camera, ground, rays_r), bins, edge_offset_px,
                                       max_tip_ratio)
        H = float(o[2]) - soil_z
        r = r0 / (1.0 + edge_height_ratio * r0 / H)
        sc = 1.0 - edge_height_ratio * r / H
        cx, cy = o[0] + sc * (cx0 - o[0]), o[1] + sc * (cy0 - o[1])
        sd_c = sc * sd_c0
        # one sigma of the ratio: dR/dratio = −R0² / H / (1 + ratio R0 / H)², the centre moves along c0 − o
        extra_r = edge_height_ratio_sd * r0 ** 2 / H / (1.0 + edge_height_ratio * r0 / H) ** 2
        extra_c = edge_height_ratio_sd * (r / H) * math.hypot(cx0 - o[0], cy0 - o[1])
        pts = o + sc * (ground - o)
        top = math.nan
    foot = float(np.nanmedian(_footprint_m(camera, pts, rays_r)))
    xy = pts[np.isfinite(pts).all(axis=1), :2]
    radius_sd = math.sqrt((foot / 2) ** 2 + sd_c ** 2 + extra_r ** 2)
    centre_sd = math.sqrt(sd_c ** 2 + (foot / 2) ** 2 + extra_c ** 2)
    xy32 = xy.astype(np.float32)
    if len(xy32) >= 5:
        (_, _), axes, _ = cv2.fitEllipse(xy32)
        dmin, dmax = float(min(axes)), float(max(axes))
    else:
        dmin = dmax = 2 * r
    area = float(cv2.contourArea(cv2.convexHull(xy32))) if len(xy32) >= 3 else 0.0
    ys, xs = np.nonzero(crop)
    xyxy = (float(xs.min() + offset[0]), float(ys.min() + offset[1]), float(xs.max() + 1 + offset[0]),
            float(ys.max() + 1 + offset[1]))
    return OutlineGeometry(cx, cy, r, radius_sd, centre_sd, soil_z, top, top - soil_z, dmin, dmax, area, xyxy,
                           (float(xs.mean() + offset[0]), float(ys.mean() + offset[1])), len(xs),
                           used_depth)
