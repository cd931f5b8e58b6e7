"""Circles fitted to planar outlines: the canopy disk of a plant seen from above or obliquely.

:func:`angular_extremes` keeps, in each angular sector around a provisional centre, the outline point
farthest from it (a rosette's leaf tips; the sectors where the outline is hidden or cut stay empty), and
:func:`fit_circle` fits a circle to those points: Kåsa's algebraic least squares, then Gauss–Newton steps
on the geometric distances with Huber weights, so a missing far side or one long leaf does not drag the
centre. The covariance of the centre and radius comes from the residuals (a 1-sigma estimate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.errors import InputError


@dataclass(frozen=True)
class CircleFit:
    """A fitted circle.

    Attributes:
        ok: False when there were fewer than 3 usable points (then the other fields are the points' mean,
            their largest distance from it, and NaN spreads) — ``reason`` says why.
        cx, cy: Centre, the points' units.
        r: Radius.
        rms: Root-mean-square geometric residual.
        sd_centre: 1-sigma of the centre (per axis, the mean of the two).
        sd_r: 1-sigma of the radius.
        n: Points used.
        reason: ``""`` when ``ok``.
    """

    ok: bool
    cx: float
    cy: float
    r: float
    rms: float
    sd_centre: float
    sd_r: float
    n: int
    reason: str = ""


def _points(xy: ArrayLike) -> NDArray[np.float64]:
    p = np.asarray(xy, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InputError("fit_circle", "points of shape (N, 2)", f"shape {p.shape}")
    return p[np.isfinite(p).all(axis=1)]


def fit_circle(xy: ArrayLike, iterations: int = 8, huber_k: float = 1.5) -> CircleFit:
    """Robust circle fit to ``(N, 2)`` points (NaN rows ignored).

    Args:
        xy: Points, metres (any unit).
        iterations: Gauss–Newton steps after the algebraic start.
        huber_k: Huber threshold in robust standard deviations of the residuals.
    """
    p = _points(xy)
    n = len(p)
    if n < 3:
        c = p.mean(axis=0) if n else np.zeros(2)
        r = float(np.linalg.norm(p - c, axis=1).max()) if n else 0.0
        return CircleFit(False, float(c[0]), float(c[1]), r, math.nan, math.nan, math.nan, n, "fewer than 3 points")
    m = p.mean(axis=0)
    q = p - m
    A = np.column_stack([q, np.ones(n)])
    try:
        sol = np.linalg.solve(A.T @ A, A.T @ (q ** 2).sum(axis=1))
    except np.linalg.LinAlgError:
        sol, *_ = np.linalg.lstsq(A, (q ** 2).sum(axis=1), rcond=None)
    c = sol[:2] / 2
    r = math.sqrt(max(sol[2] + c @ c, 1e-18))
    w = np.ones(n)
    J = np.empty((n, 3))
    for _ in range(iterations):
        d = q - c
        dist = np.maximum(np.linalg.norm(d, axis=1), 1e-12)
        res = dist - r
        s = max(1.4826 * float(np.median(np.abs(res))), 1e-12)
        a = np.abs(res) / (huber_k * s)
        w = np.where(a <= 1, 1.0, 1.0 / np.maximum(a, 1e-12))
        J[:, 0] = -d[:, 0] / dist
        J[:, 1] = -d[:, 1] / dist
        J[:, 2] = -1.0
        Jw = J * w[:, None]
        try:  # normal equations: 3x3, much cheaper than an SVD per step
            step = np.linalg.solve(Jw.T @ J, -(Jw.T @ res))
        except np.linalg.LinAlgError:
            sw = np.sqrt(w)
            step, *_ = np.linalg.lstsq(J * sw[:, None], -res * sw, rcond=None)
        c = c + step[:2]
        r = r + float(step[2])
        if float(np.abs(step).max()) < 1e-9 * max(r, 1e-9):
            break
    d = q - c
    res = np.linalg.norm(d, axis=1) - r
    rms = float(math.sqrt(np.sum(w * res ** 2) / max(np.sum(w), 1e-12)))
    try:
        cov = np.linalg.inv((J * w[:, None]).T @ J) * (rms ** 2) * n / max(n - 3, 1) * (n / max(np.sum(w), 1e-12))
        sd_c = float(math.sqrt(max((cov[0, 0] + cov[1, 1]) / 2, 0.0)))
        sd_r = float(math.sqrt(max(cov[2, 2], 0.0)))
    except np.linalg.LinAlgError:
        sd_c = sd_r = math.nan
    return CircleFit(True, float(c[0] + m[0]), float(c[1] + m[1]), float(abs(r)), rms, sd_c, sd_r, n)


def angular_extremes(xy: ArrayLike, centre: ArrayLike, bins: int = 72) -> NDArray[np.float64]:
    """The point farthest from *centre* in each of *bins* equal angular sectors (empty sectors left out).

    Args:
        xy: ``(N, 2)`` outline points.
        centre: ``(2,)`` provisional centre.
        bins: Number of sectors (≥ 3).

    Returns:
        ``(K, 2)`` points, K ≤ bins, ordered by angle.
    """
    if bins < 3:
        raise InputError("angular_extremes", "bins >= 3", repr(bins))
    p = _points(xy)
    if len(p) == 0:
        return np.zeros((0, 2))
    d = p - np.asarray(centre, dtype=np.float64).reshape(2)
    ang = np.arctan2(d[:, 1], d[:, 0])
    k = np.minimum(((ang + math.pi) / (2 * math.pi) * bins).astype(np.int64), bins - 1)
    r2 = (d ** 2).sum(axis=1)
    order = np.lexsort((-r2, k))  # by sector, farthest first
    ks = k[order]
    first = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    return p[order[first]]


@dataclass(frozen=True, eq=False)
class CircleFits:
    """Circles fitted to many point sets at once (:func:`fit_circles`); arrays ``(P,)``.

    Attributes:
        ok: False for a set with fewer than 3 usable points (then ``cx, cy`` are its mean, ``r`` its largest
            distance from it and the spreads NaN).
        cx, cy, r: Centre and radius, the points' units.
        sd_centre: 1-sigma of the centre (per axis, the mean of the two).
        n: Points used.
    """

    ok: NDArray[np.bool_]
    cx: NDArray[np.float64]
    cy: NDArray[np.float64]
    r: NDArray[np.float64]
    sd_centre: NDArray[np.float64]
    n: NDArray[np.int64]


def fit_circles(xy: ArrayLike, valid: ArrayLike, iterations: int = 5, huber_k: float = 1.5) -> CircleFits:
    """:func:`fit_circle` vectorised over ``P`` point sets padded to ``K`` points.

    Args:
        xy: ``(P, K, 2)`` points (NaN allowed where not *valid*).
        valid: ``(P, K)`` bool: which points of each set to use.
        iterations: Gauss–Newton steps after the algebraic (Kåsa) start.
        huber_k: Huber threshold in robust standard deviations of the residuals.

    Raises:
        InputError: Bad shapes.
    """
    p = np.asarray(xy, dtype=np.float64)
    v = np.asarray(valid, dtype=bool)
    if p.ndim != 3 or p.shape[2] != 2 or v.shape != p.shape[:2]:
        raise InputError("fit_circles", "points (P, K, 2) and valid (P, K)", f"shapes {p.shape}, {v.shape}")
    v = v & np.isfinite(p[..., 0]) & np.isfinite(p[..., 1])
    w0 = v.astype(np.float64)
    n = v.sum(axis=1)
    cnt = np.maximum(n, 1).astype(np.float64)
    px, py = np.where(v, p[..., 0], 0.0), np.where(v, p[..., 1], 0.0)
    m = np.column_stack([px.sum(axis=1), py.sum(axis=1)]) / cnt[:, None]
    qx, qy = np.where(v, px - m[:, :1], 0.0), np.where(v, py - m[:, 1:], 0.0)
    # Kåsa: least squares of [qx, qy, 1] · (2cx, 2cy, r² − |c|²) = qx² + qy² over the valid points
    sq = qx * qx + qy * qy
    sxx, sxy, syy = (qx * qx).sum(axis=1), (qx * qy).sum(axis=1), (qy * qy).sum(axis=1)
    sx, sy = qx.sum(axis=1), qy.sum(axis=1)
    sol = _solve_sym3(sxx + 1e-12, sxy, sx, syy + 1e-12, sy, cnt * (n > 0) + 1e-12,
                      (qx * sq).sum(axis=1), (qy * sq).sum(axis=1), sq.sum(axis=1))
    cx, cy = sol[0] / 2, sol[1] / 2
    r = np.sqrt(np.maximum(sol[2] + cx * cx + cy * cy, 1e-18))
    w = w0
    ux = uy = np.zeros_like(qx)
    for _ in range(iterations):
        dx, dy = qx - cx[:, None], qy - cy[:, None]
        dist = np.maximum(np.hypot(dx, dy), 1e-12)
        res = np.where(v, dist - r[:, None], 0.0)
        ares = np.abs(res)
        s = np.maximum(1.4826 * row_median(ares, v), 1e-12)
        s = np.where(np.isfinite(s), s, 1.0)
        a = ares / (huber_k * s[:, None])
        w = np.where(a <= 1, 1.0, 1.0 / np.maximum(a, 1e-12)) * w0
        ux, uy = dx / dist, dy / dist  # the Jacobian's rows are (−ux, −uy, −1)
        wx, wy = w * ux, w * uy
        step = _solve_sym3((wx * ux).sum(axis=1) + 1e-15, (wx * uy).sum(axis=1), wx.sum(axis=1),
                           (wy * uy).sum(axis=1) + 1e-15, wy.sum(axis=1), w.sum(axis=1) + 1e-15,
                           (wx * res).sum(axis=1), (wy * res).sum(axis=1), (w * res).sum(axis=1))
        cx, cy, r = cx + step[0], cy + step[1], r + step[2]
    dx, dy = qx - cx[:, None], qy - cy[:, None]
    res = np.where(v, np.hypot(dx, dy) - r[:, None], 0.0)
    sw = np.maximum(w.sum(axis=1), 1e-12)
    rms2 = (w * res ** 2).sum(axis=1) / sw
    ok = n >= 3
    wx, wy = w * ux, w * uy
    with np.errstate(invalid="ignore", divide="ignore"):
        tr = _inverse_trace_xy((wx * ux).sum(axis=1) + 1e-15, (wx * uy).sum(axis=1), wx.sum(axis=1),
                               (wy * uy).sum(axis=1) + 1e-15, wy.sum(axis=1), w.sum(axis=1) + 1e-15)
        cov_c = tr / 2 * rms2 * cnt / np.maximum(cnt - 3, 1) * (cnt / sw)
    sd_c = np.sqrt(np.maximum(cov_c, 0.0))
    # sets with fewer than 3 points: their mean and largest distance
    far = np.where(v, np.hypot(qx, qy), 0.0).max(axis=1, initial=0.0)
    cx = np.where(ok, cx + m[:, 0], m[:, 0])
    cy = np.where(ok, cy + m[:, 1], m[:, 1])
    r = np.where(ok, np.abs(r), far)
    return CircleFits(ok, cx, cy, r, np.where(ok, sd_c, np.nan), n.astype(np.int64))


def _cofactors(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64], d: NDArray[np.float64],
               e: NDArray[np.float64], f: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """Cofactors ``(C00, C01, C02, C11, C12, C22)`` and determinant of symmetric 3×3 matrices
    ``[[a, b, c], [b, d, e], [c, e, f]]`` given entry by entry as ``(P,)`` arrays."""
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    return c00, c01, c02, c11, c12, c22, a * c00 + b * c01 + c * c02


def _solve_sym3(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64], d: NDArray[np.float64],
                e: NDArray[np.float64], f: NDArray[np.float64], g0: NDArray[np.float64], g1: NDArray[np.float64],
                g2: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(3, P)`` solutions of ``P`` symmetric systems ``[[a, b, c], [b, d, e], [c, e, f]] x = g`` by the adjugate
    (at this size a batched LAPACK call or matrix product costs more than the arithmetic); a singular system
    gives non-finite values, which the caller's checks see."""
    c00, c01, c02, c11, c12, c22, det = _cofactors(a, b, c, d, e, f)
    with np.errstate(invalid="ignore", divide="ignore"):
        inv_det = 1.0 / det
        return np.stack([(c00 * g0 + c01 * g1 + c02 * g2) * inv_det, (c01 * g0 + c11 * g1 + c12 * g2) * inv_det,
                         (c02 * g0 + c12 * g1 + c22 * g2) * inv_det])


def _inverse_trace_xy(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64], d: NDArray[np.float64],
                      e: NDArray[np.float64], f: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(P,)`` sum of the first two diagonal entries of the inverse of each symmetric 3×3 matrix."""
    c00, _, _, c11, _, _, det = _cofactors(a, b, c, d, e, f)
    return (c00 + c11) / det


def row_median(values: ArrayLike, valid: ArrayLike) -> NDArray[np.float64]:
    """``(P,)`` median of each row of ``(P, K)`` *values* over its *valid* entries (NaN for a row without any)."""
    x = np.where(np.asarray(valid, dtype=bool), np.asarray(values, dtype=np.float64), np.inf)
    s = np.sort(x, axis=1)
    k = np.asarray(valid, dtype=bool).sum(axis=1)
    lo = np.maximum((k - 1) // 2, 0)[:, None]
    hi = np.maximum(k // 2, 0)[:, None]
    rows = np.arange(len(s))
    med = 0.5 * (s[rows, lo[:, 0]] + s[rows, hi[:, 0]])
    return np.where(k > 0, med, np.nan)
