"""The intra-row spacing prior: a crop row fitted to a frame's crop candidates, able to veto or rescue decisions.

Crops are sown in rows, weeds are not (paper 002 raises crop identification from 70 % to 98 % with this
prior). Nothing about the row is assumed: its line, width and spacing are *fitted* from the frame's plants,
weighted by each plant's crop probability:

1. **Fit** (:func:`fit_row`): every pair of crop candidates (probability ≥ 0.5, the best
   ``max_candidates``) proposes a line; its support is the summed crop probability of the plants within
   ``tolerance_frac`` plant sizes of it. The best-supported line is refined by weighted total least squares
   over its inliers. The plant size is the median box side ``√(w·h)`` of the candidates, so everything scales
   with the image. The spacing is the median gap between consecutive inliers along the line (three inliers
   or more). Too few candidates or too little support is a :class:`RowFit` with ``ok=False`` and its reason.
2. **Decide** (:func:`apply_row_prior`): a plant called crop that lies more than ``veto_frac`` plant sizes
   from the fitted row is *vetoed* (weed); a plant called weed whose crop probability is at least
   ``rescue_floor``, lying within ``rescue_frac`` sizes of the row and at least half a spacing from every
   crop on it (it fills a gap of the row rather than sitting beside a crop) is *rescued* (crop). Without a
   row nothing changes.

One frame holds few crops on a close-up camera (CWFID: two to four per image, often off the line), so the prior
is off by default in the detectors; turn it on where a frame sees a stretch of a sown row.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.errors import InputError


@dataclass(frozen=True)
class RowFit:
    """A crop row fitted in one image, or why none was.

    Attributes:
        ok: Whether a row was fitted.
        reason: Why not (empty when ``ok``).
        origin_px: ``(2,)`` a point of the row line ``(u, v)``, pixels.
        direction: ``(2,)`` unit direction of the line.
        support: Summed crop probability of the inliers.
        plant_size_px: Median box side of the crop candidates, pixels (the unit of the tolerances).
        spacing_px: Median along-row gap between consecutive inliers, pixels (NaN with under three).
        inliers: ``(N,)`` bool, the plants within tolerance of the line.
    """

    ok: bool
    reason: str = ""
    origin_px: NDArray[np.float64] | None = None
    direction: NDArray[np.float64] | None = None
    support: float = 0.0
    plant_size_px: float = float("nan")
    spacing_px: float = float("nan")
    inliers: NDArray[np.bool_] | None = None

    def distances_px(self, centres_px: ArrayLike) -> NDArray[np.float64]:
        """``(N,)`` perpendicular distances of *centres_px* ``(N, 2)`` to the row (inf without a row)."""
        c = np.asarray(centres_px, dtype=np.float64).reshape(-1, 2)
        if not self.ok or self.origin_px is None or self.direction is None:
            return np.full(len(c), np.inf)
        d = c - self.origin_px
        return np.abs(d[:, 0] * self.direction[1] - d[:, 1] * self.direction[0])

    def along_px(self, centres_px: ArrayLike) -> NDArray[np.float64]:
        """``(N,)`` positions of *centres_px* along the row (NaN without a row)."""
        c = np.asarray(centres_px, dtype=np.float64).reshape(-1, 2)
        if not self.ok or self.origin_px is None or self.direction is None:
            return np.full(len(c), np.nan)
        return (c - self.origin_px) @ self.direction


def _check(centres: NDArray[np.float64], sizes: NDArray[np.float64], p: NDArray[np.float64]) -> None:
    n = len(centres)
    if centres.shape != (n, 2) or sizes.shape != (n,) or p.shape != (n,):
        raise InputError("row prior", "(N, 2) centres, (N,) sizes and (N,) crop probabilities",
                         f"{centres.shape}, {sizes.shape}, {p.shape}")
    if n and (not np.isfinite(centres).all() or not ((p >= 0) & (p <= 1)).all()):
        raise InputError("row prior", "finite centres and probabilities in [0, 1]", "NaN or out of range")


def _refine(c: NDArray[np.float64], w: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Weighted total-least-squares line through *c* ``(K, 2)`` (K ≥ 2): origin and unit direction."""
    origin = (c * w[:, None]).sum(axis=0) / w.sum()
    d = (c - origin) * np.sqrt(w)[:, None]
    _, _, vt = np.linalg.svd(d, full_matrices=False)
    return origin, vt[0] / np.linalg.norm(vt[0])


def fit_row(centres_px: ArrayLike, sizes_px: ArrayLike, p_crop: ArrayLike, tolerance_frac: float = 0.5,
            min_support: float = 2.0, max_candidates: int = 40) -> RowFit:
    """The best-supported crop row through the plants (see the module docstring).

    Args:
        centres_px: ``(N, 2)`` plant centres ``(u, v)``, pixels.
        sizes_px: ``(N,)`` plant sizes (box side ``√(w·h)``), pixels.
        p_crop: ``(N,)`` crop probabilities in ``[0, 1]``.
        tolerance_frac: Inlier distance from the line, in plant sizes. Raising it accepts wavier rows (and
            weeds beside them).
        min_support: Least summed crop probability of the inliers. Raising it asks for more crops in view
            before the prior acts.
        max_candidates: Candidates tried as line ends (the most probable); the vote costs O(K² N).

    Returns:
        The fit, or ``RowFit(ok=False, reason=…)``.
    """
    c = np.asarray(centres_px, dtype=np.float64)
    s = np.asarray(sizes_px, dtype=np.float64).reshape(-1)
    p = np.asarray(p_crop, dtype=np.float64).reshape(-1)
    _check(c.reshape(-1, 2) if c.size == 0 else c, s, p)
    c = c.reshape(-1, 2)
    cand = np.flatnonzero(p >= 0.5)
    if len(cand) < 2:
        return RowFit(False, f"{len(cand)} crop candidate(s) in view, a row needs 2")
    cand = cand[np.argsort(-p[cand], kind="stable")[:max_candidates]]
    size = float(np.median(s[cand]))
    tol = tolerance_frac * max(size, 1e-9)
    best, best_line = -1.0, (c[cand[0]], np.array([1.0, 0.0]))
    for i, j in combinations(cand, 2):
        d = c[j] - c[i]
        length = float(np.hypot(*d))
        if length < 1e-9:
            continue
        u = d / length
        dist = np.abs((c[:, 0] - c[i, 0]) * u[1] - (c[:, 1] - c[i, 1]) * u[0])
        score = float(p[dist <= tol].sum())
        if score > best:
            best, best_line = score, (c[i], u)
    probe = RowFit(True, origin_px=best_line[0], direction=best_line[1])
    inl = probe.distances_px(c) <= tol
    if best < min_support or int(inl.sum()) < 2:
        return RowFit(False, f"row support {max(best, 0.0):.2f} below {min_support:g}", plant_size_px=size)
    origin, u = _refine(c[inl], np.maximum(p[inl], 1e-6))
    fit = RowFit(True, origin_px=origin, direction=u)
    inl = fit.distances_px(c) <= tol
    along = np.sort(fit.along_px(c[inl & (p >= 0.5)]))
    spacing = float(np.median(np.diff(along))) if len(along) >= 3 else float("nan")
    return RowFit(True, "", origin, u, float(p[inl].sum()), size, spacing, inl)


@dataclass(frozen=True)
class RowDecision:
    """Crop/weed decisions after the row prior.

    Attributes:
        is_crop: ``(N,)`` bool final decisions.
        vetoed: ``(N,)`` bool crops turned weeds by the prior.
        rescued: ``(N,)`` bool weeds turned crops by the prior.
        fit: The row the prior used (``ok=False``: nothing changed).
    """

    is_crop: NDArray[np.bool_]
    vetoed: NDArray[np.bool_]
    rescued: NDArray[np.bool_]
    fit: RowFit


def apply_row_prior(centres_px: ArrayLike, sizes_px: ArrayLike, p_crop: ArrayLike, veto_frac: float = 2.0,
                    rescue_frac: float = 0.3, rescue_floor: float = 0.3, **fit_args: float) -> RowDecision:
    """Crop decisions ``p_crop ≥ 0.5`` vetoed or rescued by the fitted row (see the module docstring).

    Args:
        centres_px: ``(N, 2)`` plant centres, pixels.
        sizes_px: ``(N,)`` plant sizes, pixels.
        p_crop: ``(N,)`` crop probabilities.
        veto_frac: A crop further than this many plant sizes from the row becomes a weed. Lowering it vetoes
            more (and crops leaning out of the row).
        rescue_frac: A weed within this many plant sizes of the row may become a crop. Raising it rescues
            more (and weeds in the row).
        rescue_floor: Least crop probability of a rescued plant. Lowering it lets the row overrule a surer
            weed decision.
        **fit_args: Passed to :func:`fit_row`.
    """
    c = np.asarray(centres_px, dtype=np.float64).reshape(-1, 2)
    p = np.asarray(p_crop, dtype=np.float64).reshape(-1)
    fit = fit_row(c, sizes_px, p, **fit_args)
    crop = p >= 0.5
    none = np.zeros(len(p), bool)
    if not fit.ok:
        return RowDecision(crop, none, none.copy(), fit)
    dist = fit.distances_px(c) / fit.plant_size_px
    vetoed = crop & (dist > veto_frac)
    rescued = ~crop & (p >= rescue_floor) & (dist <= rescue_frac)
    if rescued.any() and np.isfinite(fit.spacing_px):
        along = fit.along_px(c)
        crops_along = along[crop & ~vetoed]
        gap = np.min(np.abs(along[:, None] - crops_along[None, :]), axis=1) if len(crops_along) else \
            np.full(len(p), np.inf)
        rescued &= gap >= 0.5 * fit.spacing_px
    return RowDecision((crop & ~vetoed) | rescued, vetoed, rescued, fit)


__all__ = ["RowDecision", "RowFit", "apply_row_prior", "fit_row"]
