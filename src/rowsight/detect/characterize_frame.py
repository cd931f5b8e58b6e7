"""Canopy centres and radii of every plant of a frame at once, with the occluded share of each outline.

The per-frame counterpart of :func:`rowsight.detect.characterize_geometry.outline_geometry`, vectorised across
plants: one pass over all full-resolution outline pixels with their labels; per-label reductions
(``np.maximum.at``, ``bincount``) replace the per-plant crops; the circle fits are batched
(:func:`rowsight.vision.circles.fit_circles`).

**Occlusion.** A tilted camera sees a plant in front of another: the back plant's outline there is the front
plant's edge, not its own leaf tips. An outline pixel is *occluded* when a pixel within ``occ_reach_px`` outside
it is vegetation of another instance (or unlabelled vegetation) nearer the camera by more than ``occ_depth_m``,
or lies off the image. Without depth, any other plant's pixel next to it counts (touching canopies cannot be
ordered). Each angular sector takes the flag of its extreme point. The centre is then fitted to the clear
sectors (when at least ``min_clear_share`` of them are clear), the radius is the farthest clear tip times
``1 + occ_gain · f`` (``f``: the occluded share of the sectors; the hidden sectors may hold the longest leaf,
and ``occ_gain`` is calibrated on simulated scenes), and ``occ_sd`` · f · R is added to its 1-sigma so that a
merge across views trusts the clear views.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.detect.characterize_geometry import OutlineGeometry, robust_plane
from rowsight.detect.radius_model import radius_features
from rowsight.vision.circles import CircleFits, fit_circles, row_median

#: The learned radius correction's call: ``(P, F)`` features → ``(P,)`` ratio.
RadiusRatio = Callable[[NDArray[np.float32]], NDArray[np.float64]]
#: Least fraction of a plant's outline pixels with a valid depth for its depth path.
MIN_DEPTH_FRACTION = 0.5


@dataclass(frozen=True)
class FrameGeometryParams:
    """Parameters of :func:`frame_geometry` (see :class:`~rowsight.detect.characterize.CharacterizerConfig`;
    ``tip_drop``: with depth, the share of the local leaf height above the soil by which the outline's cut plane
    is lowered)."""

    bins: int = 72
    edge_offset_px: float = 0.5
    edge_height_ratio: float = 0.15
    edge_height_ratio_sd: float = 0.1
    max_tip_ratio: float = 1.25
    occ_reach_px: int = 2
    occ_depth_m: float = 0.02
    occ_gain: float = 0.0
    occ_sd: float = 0.0
    min_clear_share: float = 0.5
    z_window: int = 5
    centre_passes: int = 2
    radius_weights: tuple[float, float, float] = (1.0, 0.0, 0.0)
    tip_drop: float = 0.0


class RayTable:
    """Robot-frame ray directions and ray heights of every pixel of a camera, cached per camera."""

    def __init__(self, camera: Camera) -> None:
        k = camera.intrinsics
        R = camera.T_robot_camera.R
        xn = k.pixel_rays.reshape(k.height_px, k.width_px, 2)
        self.camera = camera
        self.origin = np.asarray(camera.T_robot_camera.t_m, dtype=np.float64)
        self.ray_z = (xn[..., 0] * R[2, 0] + xn[..., 1] * R[2, 1] + R[2, 2]).astype(np.float32)
        self.ray_z_half = np.ascontiguousarray(self.ray_z[1::2, 1::2])  # at every other pixel (the height grid)
        self._xn = k.pixel_rays
        self._R = R
        self._grids: dict[tuple[int, int], tuple[NDArray[np.int64], NDArray[np.float32]]] = {}

    def grid(self, work_hw: tuple[int, int]) -> tuple[NDArray[np.int64], NDArray[np.float32]]:
        """For a working grid ``(h, w)``: ``(h, w)`` flat index of the full-resolution pixel nearest each working
        pixel's centre, and ``(3, h, w)`` float32 robot-frame ray directions (unit camera z) there (cached)."""
        if work_hw not in self._grids:
            H, W = self.ray_z.shape
            hh, ww = work_hw
            v = np.minimum(((np.arange(hh) + 0.5) * (H / hh)).astype(np.int64), H - 1)
            u = np.minimum(((np.arange(ww) + 0.5) * (W / ww)).astype(np.int64), W - 1)
            flat = v[:, None] * W + u[None, :]
            r = self.rays(flat.reshape(-1)).T.reshape(3, hh, ww).astype(np.float32)
            self._grids[work_hw] = (flat, r)
        return self._grids[work_hw]

    def ground_xy(self, depth: NDArray[np.float32], work_hw: tuple[int, int], rows: NDArray[np.intp],
                  cols: NDArray[np.intp]) -> NDArray[np.float64]:
        """``(N, 2)`` robot-frame ``(x, y)`` of working pixels ``(rows, cols)`` from their nearest full-resolution
        depth (NaN rows without one)."""
        li = np.asarray(rows, np.intp) * work_hw[1] + np.asarray(cols, np.intp)
        return self.xyz_at(depth, work_hw, li, dims=2)

    def xyz_at(self, depth: NDArray[np.float32], work_hw: tuple[int, int], li: NDArray[np.intp],
               dims: int = 3) -> NDArray[np.float64]:
        """``(N, dims)`` robot-frame ``(x, y, z)`` (the first *dims* of them) of the working pixels at flat
        indices *li* (``row * w + col``) from their nearest full-resolution depth (NaN rows without one); each
        column of the result is contiguous (a transposed ``(dims, N)`` array)."""
        flat, r = self.grid(work_hw)
        d = depth.reshape(-1)[flat.reshape(-1)[li]].astype(np.float64)
        d[~(d > 0)] = np.nan
        out = np.empty((dims, len(li)))
        for k in range(dims):
            np.multiply(d, r[k].reshape(-1)[li], out=out[k])
            out[k] += self.origin[k]
        return out.T

    def view_boundary_xy(self, depth: NDArray[np.float32], work_hw: tuple[int, int],
                         soil: tuple[float, float, float] | None, step_px: int = 4) -> NDArray[np.float64]:
        """``(K, 2)`` robot-frame ``(x, y)`` of every *step_px*-th working pixel on the image border, in order
        around it: what the camera sees there (its depth; without one, the soil plane ``z = a·x + b·y + c``,
        or ``z = 0``, along the pixel's ray). The boundary of the visible surface seen from above."""
        hh, ww = work_hw
        top = np.arange(0, ww, step_px)
        right = np.arange(0, hh, step_px)
        li = np.concatenate([top, right * ww + ww - 1, (hh - 1) * ww + top[::-1], right[::-1] * ww])
        xy = self.xyz_at(depth, work_hw, li, dims=2)  # a fresh array: filled in place below
        miss = ~np.isfinite(xy).all(axis=1)
        if miss.any():
            _, r = self.grid(work_hw)
            ray = np.stack([r[k].reshape(-1)[li[miss]] for k in range(3)], axis=1).astype(np.float64)
            a, b, c = soil if soil is not None else (0.0, 0.0, 0.0)
            o = self.origin
            with np.errstate(divide="ignore", invalid="ignore"):
                lam = (a * o[0] + b * o[1] + c - o[2]) / (ray[:, 2] - a * ray[:, 0] - b * ray[:, 1])
            xy[miss] = np.where((lam > 0)[:, None], o[:2] + lam[:, None] * ray[:, :2], np.nan)
        return xy

    def points(self, depth: NDArray[np.float32], work_hw: tuple[int, int]) -> NDArray[np.float32]:
        """``(3, h, w)`` robot-frame points of the working grid's pixels from their nearest full-resolution depth
        (NaN without a depth)."""
        flat, r = self.grid(work_hw)
        d = depth.reshape(-1)[flat]
        d = np.where(d > 0, d, np.float32(np.nan))
        return self.origin.astype(np.float32)[:, None, None] + d[None] * r

    def rays(self, flat: NDArray[np.int64]) -> NDArray[np.float64]:
        """``(N, 3)`` robot-frame directions of the unit-z camera rays through flat pixel indices."""
        xn = self._xn[flat]
        return xn @ self._R[:, :2].T + self._R[:, 2]


def soil_plane_fast(rays: RayTable, depth: NDArray[np.float32], vegetation: NDArray[np.bool_], step: int = 8
                    ) -> tuple[float, float, float] | None:
    """As :func:`rowsight.detect.characterize_geometry.soil_plane` (``z = a·x + b·y + c`` from every *step*-th
    pixel off the vegetation, one robust re-fit), through the cached rays; ``None`` with fewer than 50 pixels."""
    h, w = vegetation.shape
    hw = (h // step, w // step)
    p = rays.points(depth, hw)
    flat, _ = rays.grid(hw)
    ok = np.isfinite(p[2]) & ~vegetation.reshape(-1)[flat]
    if int(ok.sum()) < 50:
        return None
    x, y, z = (p[k][ok].astype(np.float64) for k in range(3))
    return robust_plane(x, y, z)


def full_labels(labels: NDArray[np.integer], mask: NDArray[np.bool_], reach_px: int) -> NDArray[np.uint16]:
    """Full-resolution labels: the working labels grown by *reach_px* over unlabelled pixels, carried up
    (nearest) and kept on the full-resolution *mask* only."""
    lab = np.asarray(labels).astype(np.uint16)
    if reach_px >= 3:
        grown = cv2.dilate(lab, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (reach_px, reach_px)))
        lab = np.where(lab == 0, grown, lab)
    h, w = mask.shape
    up = cv2.resize(lab, (w, h), interpolation=cv2.INTER_NEAREST)
    np.multiply(up, mask, out=up)  # kept on the mask only
    return up


def _outline_pixels(lab: NDArray[np.uint16], keep: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Flat indices and labels of the pixels of kept labels with a 4-neighbour of another value."""
    k = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    lo = cv2.erode(lab, k, borderType=cv2.BORDER_REPLICATE)
    hi = cv2.dilate(lab, k, borderType=cv2.BORDER_REPLICATE)
    edge = (lo != hi) & (lab > 0)  # lo <= lab <= hi: same as (lo != lab) | (hi != lab)
    flat = np.flatnonzero(edge)
    lv = lab.reshape(-1)[flat].astype(np.int64)
    sel = keep[lv]
    return flat[sel], lv[sel]


def _occluded(lab: NDArray[np.uint16], depth: NDArray[np.float32] | None, flat: NDArray[np.int64],
              lv: NDArray[np.int64], mask: NDArray[np.bool_], reach: int, jump_m: float) -> NDArray[np.bool_]:
    """Whether each outline pixel has, within *reach* px, vegetation of another instance nearer the camera
    (any other plant without depth) or the image border."""
    h, w = lab.shape
    r, c = flat // w, flat % w
    occ = (r < reach) | (c < reach) | (r >= h - reach) | (c >= w - reach)
    lf, mf = lab.reshape(-1), mask.reshape(-1)
    df = None if depth is None else depth.reshape(-1)
    d0 = None if df is None else df[flat]
    offsets = {(0, 1), (1, 0), (0, -1), (-1, 0)} | {(reach * a, reach * b) for a in (-1, 0, 1) for b in (-1, 0, 1)}
    for dy, dx in sorted(offsets - {(0, 0)}):
        q = np.clip(r + dy, 0, h - 1) * w + np.clip(c + dx, 0, w - 1)
        other = mf[q] & (lf[q] != lv)
        if df is not None:
            with np.errstate(invalid="ignore"):
                other &= df[q] < d0 - jump_m
        occ |= other
    return occ


def _sector_extremes(xy: NDArray[np.float64], j: NDArray[np.int64], centre: NDArray[np.float64], n: int,
                     bins: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """``(n, bins)`` index of the farthest point from its plant's centre per sector (-1: empty) and distance."""
    d = xy - centre[j]
    ang = np.arctan2(d[:, 1], d[:, 0])
    k = np.minimum(((ang + math.pi) * (bins / (2 * math.pi))).astype(np.int64), bins - 1)
    key = j * bins + k
    dist = np.hypot(d[:, 0], d[:, 1])
    best = np.full(n * bins, -1.0)
    np.maximum.at(best, key, dist)
    idx = np.full(n * bins, -1, np.int64)
    hit = np.flatnonzero(dist >= best[key])
    idx[key[hit]] = hit
    return idx.reshape(n, bins), best.reshape(n, bins)


def _half_feret(ext: NDArray[np.float64], good: NDArray[np.bool_]) -> NDArray[np.float64]:
    """``(n,)`` half the largest distance between two *good* of the ``(n, K, 2)`` points *ext* (centred on their
    plant for precision): ``|a − b|² = |a|² + |b|² − 2 a·b`` by one batched product; ``-inf`` for none."""
    e = np.where(good[..., None], ext, 0.0)
    sq = (e ** 2).sum(axis=2)
    d2 = sq[:, :, None] + sq[:, None, :] - 2.0 * (e @ e.transpose(0, 2, 1))
    both = good[:, :, None] & good[:, None, :]
    best = np.where(both, d2, -np.inf).max(axis=(1, 2))
    return np.where(np.isfinite(best), np.sqrt(np.maximum(best, 0.0)), -np.inf) / 2


def _fit(xy: NDArray[np.float64], idx: NDArray[np.int64], use: NDArray[np.bool_], iterations: int = 5) -> CircleFits:
    pts = np.where((idx >= 0)[..., None], xy[np.maximum(idx, 0)], np.nan)
    return fit_circles(pts, use & (idx >= 0), iterations=iterations)


def _disks(xy: NDArray[np.float64], j: NDArray[np.int64], occ: NDArray[np.bool_], n: int,
           p: FrameGeometryParams) -> dict[str, NDArray[np.float64]]:
    """Per plant: centre, visible and all-sector radius (farthest extreme), its point, sd, occluded share."""
    lo = np.full((n, 2), np.inf)
    hi = np.full((n, 2), -np.inf)
    for a in (0, 1):  # per coordinate: ufunc.at on 1-D arrays is ~15x faster than on (N, 2) rows
        np.minimum.at(lo[:, a], j, xy[:, a])
        np.maximum.at(hi[:, a], j, xy[:, a])
    c = (lo + hi) / 2
    for _ in range(max(p.centre_passes, 1)):  # bin around the box centre, then around the fitted one
        idx, de = _sector_extremes(xy, j, c, n, p.bins)
        fit = _fit(xy, idx, np.ones_like(idx, bool), iterations=3)
        c = np.where(fit.ok[:, None], np.column_stack([fit.cx, fit.cy]), c)
    sd_c = np.where(fit.ok, fit.sd_centre, np.nan)
    valid = idx >= 0
    good = valid.copy()
    if p.max_tip_ratio > 0:
        good = valid & (de <= p.max_tip_ratio * row_median(de, valid)[:, None])
    occ_s = np.where(valid, occ[np.maximum(idx, 0)], False)
    clear = good & ~occ_s
    n_valid = np.maximum(valid.sum(axis=1), 1)
    f_occ = (valid & occ_s).sum(axis=1) / n_valid
    use = np.where((clear.sum(axis=1) >= p.min_clear_share * n_valid)[:, None], clear, good)
    use = np.where((use.sum(axis=1) >= 8)[:, None], use, valid)
    fit2 = _fit(xy, idx, use)
    c = np.where(fit2.ok[:, None], np.column_stack([fit2.cx, fit2.cy]), c)
    sd_c = np.where(fit2.ok & np.isfinite(fit2.sd_centre), fit2.sd_centre, sd_c)
    idx, de = _sector_extremes(xy, j, c, n, p.bins)
    valid = idx >= 0
    good = valid.copy()
    if p.max_tip_ratio > 0:
        good = valid & (de <= p.max_tip_ratio * row_median(de, valid)[:, None])
        good = np.where((good.sum(axis=1) >= 8)[:, None], good, valid)
    occ_s = np.where(valid, occ[np.maximum(idx, 0)], False)
    clear = good & ~occ_s
    clear = np.where(clear.any(axis=1)[:, None], clear, good)
    r_all = np.where(good, de, -np.inf).max(axis=1)
    k_vis = np.argmax(np.where(clear, de, -np.inf), axis=1)
    r_vis = de[np.arange(n), k_vis]
    far = idx[np.arange(n), k_vis]
    feret = _half_feret(xy[np.maximum(idx, 0)] - c[:, None, :], good)
    srt = np.sort(np.where(good, de, -np.inf), axis=1)
    ng = good.sum(axis=1)
    q90 = srt[np.arange(n), np.clip(len(srt[0]) - ng + np.floor(0.9 * (ng - 1)).astype(np.int64), 0, len(srt[0]) - 1)]
    return {"cx": c[:, 0], "cy": c[:, 1], "r_vis": r_vis, "r_all": r_all, "far": far, "sd_c": sd_c, "f_occ": f_occ,
            "r_fit": fit2.r, "feret": feret, "q90": q90, "sectors": good.sum(axis=1) / max(p.bins, 1)}


def frame_geometry(labels_full: NDArray[np.uint16], n: int, keep: NDArray[np.bool_], mask: NDArray[np.bool_],
                   rays: RayTable, depth: NDArray[np.float32] | None, soil: tuple[float, float, float] | None,
                   params: FrameGeometryParams, radius_ratio: RadiusRatio | None = None,
                   ) -> tuple[list[OutlineGeometry | None], NDArray[np.float64]]:
    """Geometry of the labels ``1..n`` of *labels_full* whose *keep* ``(n + 1,)`` is set (others: ``None``).

    Args:
        labels_full: ``(H, W)`` full-resolution labels (:func:`full_labels`).
        n: Number of labels.
        keep: ``(n + 1,)`` bool, which labels to measure (index 0 ignored).
        mask: ``(H, W)`` full-resolution vegetation mask.
        rays: The camera's :class:`RayTable`.
        depth: ``(H, W)`` z-depth, metres (NaN none), or ``None``.
        soil: Soil plane ``z = a·x + b·y + c`` or ``None`` (flat soil at ``z = 0``).
        params: See :class:`FrameGeometryParams`.
        radius_ratio: The learned radius correction (:meth:`rowsight.detect.radius_model.RadiusModel.ratio`):
            ``(P, F)`` features → ``(P,)`` ratio, applied to the plants measured with depth; ``None``: none.
            Each geometry carries its features (before the correction) either way.

    Returns:
        The geometries (index ``i`` for label ``i + 1``) and ``(n,)`` the occluded share of each outline (NaN
        for labels not measured).
    """
    cam = rays.camera
    flat, lv = _outline_pixels(labels_full, keep)
    if len(flat) == 0:
        return [None] * n, np.full(n, np.nan)
    w = labels_full.shape[1]
    present = np.unique(lv)
    dense = np.zeros(n + 1, np.int64)
    dense[present] = np.arange(len(present))
    j = dense[lv]
    P = len(present)
    ray = rays.rays(flat)
    o = rays.origin
    soil_at = (lambda x, y: soil[0] * x + soil[1] * y + soil[2]) if soil is not None else (lambda x, y: 0.0 * x)
    Z = None
    use_depth = np.zeros(P, bool)
    soil_z0 = float(soil_at(o[0], o[1]))
    lam_g = (soil_z0 - o[2]) / ray[:, 2]
    ground = o + np.where(lam_g > 0, lam_g, np.nan)[:, None] * ray
    if depth is not None:
        Zw = _work_heights(labels_full, depth, rays, params.z_window)
        hw = ((flat // w) // 2) * Zw[0].shape[1] + (flat % w) // 2
        zl = Zw[0].reshape(-1)[hw]
        if params.tip_drop != 0:  # leaf tips droop below the leaf surface seen just inside the outline
            zl = zl - params.tip_drop * (zl - soil_z0)
        lam = (zl - o[2]) / ray[:, 2]
        pts = o + np.where(lam > 0, lam, np.nan)[:, None] * ray
        fin = np.isfinite(pts[:, 0])
        use_depth = np.bincount(j, weights=fin, minlength=P) >= MIN_DEPTH_FRACTION * np.bincount(j, minlength=P)
        Z = Zw[1]
    pts = np.where(use_depth[j][:, None], pts, ground) if depth is not None else ground
    occ = _occluded(labels_full, depth, flat, lv, mask, params.occ_reach_px, params.occ_depth_m)
    ok = np.isfinite(pts).all(axis=1)
    xy = pts[ok, :2]
    jj, occ = j[ok], occ[ok]
    ray_ok, pts_ok, flat_ok = ray[ok], pts[ok], flat[ok]
    dk = _disks(xy, jj, occ, P, params)
    # footprint of a pixel at each extreme: range/f · (1 + 1/cos θ)/2
    fpx = 0.5 * (cam.intrinsics.fx_px + cam.intrinsics.fy_px)
    rng = np.linalg.norm(pts_ok - o, axis=1)
    cos_t = np.clip(-ray_ok[:, 2] / np.linalg.norm(ray_ok, axis=1), 0.05, 1.0)
    foot = rng / fpx * 0.5 * (1.0 + 1.0 / cos_t)
    cnt = np.bincount(jj, minlength=P)
    foot_med = np.bincount(jj, weights=foot, minlength=P) / np.maximum(cnt, 1)  # mean footprint per plant
    far = np.maximum(dk["far"], 0)
    f = dk["f_occ"]
    off = params.edge_offset_px * foot[far]
    wm, wf, wq = params.radius_weights
    r = (wm * (dk["r_vis"] + off) + wf * (dk["feret"] + off) + wq * (dk["q90"] + off)) * (1.0 + params.occ_gain * f)
    r = np.maximum(r, 0.0)
    cx, cy, sd_c = dk["cx"], dk["cy"], np.where(np.isfinite(dk["sd_c"]), dk["sd_c"], r / 2)
    soil_z = soil_at(cx, cy) * np.ones(P)
    top = _top_z(labels_full[1::2, 1::2], Z, P, dense, present)
    feats = radius_features(r, {
        "r_vis": dk["r_vis"] + off, "feret": dk["feret"] + off, "q90": dk["q90"] + off, "r_all": dk["r_all"] + off,
        "r_fit": dk["r_fit"], "occluded": f, "footprint": foot_med,
        "cos_view": np.bincount(jj, weights=cos_t, minlength=P) / np.maximum(cnt, 1),
        "height": np.where(use_depth, top - soil_z, np.nan), "centre_sd": sd_c, "sectors": dk["sectors"]})
    if radius_ratio is not None and use_depth.any():
        r = r * np.where(use_depth, radius_ratio(feats), 1.0)
    cx, cy, r, sd_c, extra_r, extra_c, scale = _no_depth_plane(cx, cy, r, sd_c, ~use_depth, o, soil_z0, params)
    soil_z = np.where(use_depth, soil_z, soil_z0)
    xy = o[:2] + scale[jj][:, None] * (xy - o[:2])
    radius_sd = np.sqrt((foot_med / 2) ** 2 + sd_c ** 2 + extra_r ** 2 + (params.occ_sd * f * r) ** 2)
    centre_sd = np.sqrt(sd_c ** 2 + (foot_med / 2) ** 2 + extra_c ** 2)
    cols = {"cx": cx, "cy": cy, "r": r, "radius_sd": radius_sd, "centre_sd": centre_sd, "soil_z": soil_z,
            "top": np.where(use_depth, top, np.nan), "f": f}
    return _geometries(cols, xy, jj, flat_ok, w, present, use_depth, n, feats)


def _geometries(cols: dict[str, NDArray[np.float64]], xy: NDArray[np.float64], jj: NDArray[np.int64],
                flat: NDArray[np.int64], w: int, present: NDArray[np.int64], use_depth: NDArray[np.bool_], n: int,
                feats: NDArray[np.float32]) -> tuple[list[OutlineGeometry | None], NDArray[np.float64]]:
    """The per-plant :class:`OutlineGeometry` (ellipse, hull area and image box from each plant's outline points;
    ``None`` for a plant without finite points or radius) and the occluded shares, indexed by label − 1."""
    out: list[OutlineGeometry | None] = [None] * n
    f_out = np.full(n, np.nan)
    P = len(present)
    order = np.argsort(jj, kind="stable")
    starts = np.searchsorted(jj[order], np.arange(P + 1))
    pts = xy[order].astype(np.float32)
    rr, cc = np.divmod(flat[order], w)
    have = starts[1:] > starts[:-1]
    first = np.minimum(starts[:-1], max(len(order) - 1, 0))
    box = [np.where(have, f(a, first), 0) for f, a in ((np.minimum.reduceat, cc), (np.minimum.reduceat, rr),
                                                        (np.maximum.reduceat, cc), (np.maximum.reduceat, rr))]
    cnt = np.maximum(starts[1:] - starts[:-1], 1)
    j_sorted = jj[order]
    mean_c = np.bincount(j_sorted, weights=cc, minlength=P) / cnt
    mean_r = np.bincount(j_sorted, weights=rr, minlength=P) / cnt
    c = {k: np.asarray(v).tolist() for k, v in cols.items()}
    x1, y1, x2, y2 = (b.tolist() for b in box)
    mc, mr, depth_used = mean_c.tolist(), mean_r.tolist(), use_depth.tolist()
    for q, lab in enumerate(present.tolist()):
        r = c["r"][q]
        if not have[q] or not (math.isfinite(r) and math.isfinite(c["cx"][q]) and math.isfinite(c["cy"][q])):
            continue
        pq = pts[starts[q]:starts[q + 1]]
        if len(pq) >= 5:
            (_, _), axes, _ = cv2.fitEllipse(pq)
            dmin, dmax = float(min(axes)), float(max(axes))
        else:
            dmin = dmax = 2 * r
        area = float(cv2.contourArea(cv2.convexHull(pq))) if len(pq) >= 3 else 0.0
        tz, sz = c["top"][q], c["soil_z"][q]
        out[lab - 1] = OutlineGeometry(c["cx"][q], c["cy"][q], r, c["radius_sd"][q], c["centre_sd"][q], sz, tz,
                                       tz - sz, dmin, dmax, area,
                                       (float(x1[q]), float(y1[q]), float(x2[q] + 1), float(y2[q] + 1)),
                                       (mc[q], mr[q]), 0, depth_used[q], radius_features=feats[q])
        f_out[lab - 1] = c["f"][q]
    return out, f_out


def _no_depth_plane(cx: NDArray[np.float64], cy: NDArray[np.float64], r: NDArray[np.float64],
                    sd_c: NDArray[np.float64], nd: NDArray[np.bool_], o: NDArray[np.float64], soil_z0: float,
                    params: FrameGeometryParams) -> tuple[NDArray[np.float64], ...]:
    """For the plants *nd* measured on the soil plane: the rays cut at ``z = soil + ratio·R`` instead, a similarity
    about the camera's foot (see :func:`~rowsight.detect.characterize_geometry.outline_geometry`).

    Returns:
        ``(cx, cy, r, sd_c, extra_r, extra_c, scale)``: corrected centre, radius, centre sd, the 1-sigma terms of
        the ratio's uncertainty and the per-plant scale (1 for the depth plants).
    """
    H = float(o[2]) - soil_z0
    e = params.edge_height_ratio
    r0 = r
    r = np.where(nd, r0 / (1.0 + e * r0 / H), r0)
    sc = np.where(nd, 1.0 - e * r / H, 1.0)
    cx_n, cy_n = o[0] + sc * (cx - o[0]), o[1] + sc * (cy - o[1])
    extra_r = np.where(nd, params.edge_height_ratio_sd * r0 ** 2 / H / (1.0 + e * r0 / H) ** 2, 0.0)
    extra_c = np.where(nd, params.edge_height_ratio_sd * (r / H) * np.hypot(cx - o[0], cy - o[1]), 0.0)
    return cx_n, cy_n, r, sc * sd_c, extra_r, extra_c, sc


def _work_heights(labels_full: NDArray[np.uint16], depth: NDArray[np.float32], rays: RayTable, window: int = 5,
                  ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Leaf heights at half resolution: ``(local, own)``. *own* is each pixel's robot-frame z from its depth (NaN
    without); *local* the mean z of the plant's interior pixels (same label on the 3×3 around, i.e. ≥ 2 full
    pixels inside its edge) in a *window* square (NaN: none). An edge pixel's own depth may be the soil's behind
    the leaf (a mixed pixel); the interior next to it is the leaf's, and a leaf is smooth over a few pixels."""
    lab = np.ascontiguousarray(labels_full[1::2, 1::2])
    d = depth[1::2, 1::2]
    with np.errstate(invalid="ignore"):
        z = d * rays.ray_z_half
        z += np.float32(rays.origin[2])
    k3 = np.ones((3, 3), np.uint8)
    inner = (cv2.erode(lab, k3) == lab) & (cv2.dilate(lab, k3) == lab) & (lab > 0) & np.isfinite(z)
    zi = np.where(inner, z, np.float32(0))
    zs = cv2.boxFilter(zi, -1, (window, window), normalize=False, borderType=cv2.BORDER_CONSTANT)
    ns = cv2.boxFilter(inner.view(np.uint8).astype(np.float32), -1, (window, window), normalize=False,
                       borderType=cv2.BORDER_CONSTANT)
    with np.errstate(invalid="ignore", divide="ignore"):
        local = np.where(ns > 0, zs / ns, np.nan).astype(np.float32)
    return local, z


def _top_z(labels_full: NDArray[np.uint16], Z: NDArray[np.float32] | None, P: int, dense: NDArray[np.int64],
           present: NDArray[np.int64]) -> NDArray[np.float64]:
    """``(P,)`` 95th percentile height of every other pixel of the half-resolution labels and heights
    (every fourth full-resolution pixel) of each plant (NaN without depth)."""
    out = np.full(P, np.nan)
    if Z is None:
        return out
    lab = labels_full[::2, ::2].reshape(-1)
    z = Z[::2, ::2].reshape(-1)
    sel = (lab > 0) & np.isfinite(z)
    lab, z = lab[sel].astype(np.int64), z[sel]
    is_p = np.zeros(len(dense), bool)
    is_p[present] = True
    sel = is_p[lab]
    jl, z = dense[lab[sel]], z[sel]
    order = np.argsort(z)  # by label, then height (as np.lexsort((z, jl)) up to the order of equal heights)
    key = jl[order].astype(np.uint16) if P < 65536 else jl[order]
    order = order[np.argsort(key, kind="stable")]
    jl, z = jl[order], z[order]
    counts = np.bincount(jl, minlength=P)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    has = counts > 0
    out[has] = z[starts[has] + np.floor(0.95 * (counts[has] - 1)).astype(np.int64)]
    return out
