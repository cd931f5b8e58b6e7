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

**Several rows** (:func:`fit_rows`, the weeding gantry's workspace holds three): rows are fitted one after the
other with inlier removal — the first by :func:`fit_row`; every later one *shares its direction* (sown rows are
parallel) and is the best-supported offset across it (a 1-D vote of the remaining candidates' crop
probability within ``tolerance_frac`` plant sizes). The shared direction is the one, among the first row's
and those of every pair of candidates, whose rows gather the most crop probability (so a diagonal of the
planting grid loses to its rows; on a square grid rows and columns tie and ``direction_hint`` decides).
Once every row is found the shared direction is refined by total least squares over all the rows' inliers,
each centred on its own row, and the offsets re-estimated.
Nothing is assumed about the spacings: the **inter-row spacing** is the median gap between consecutive row
offsets, each row's **intra-row spacing** the median gap between its consecutive crops. Coordinates can be
pixels or metres (the gantry frame): every tolerance is in plant sizes, so the units only have to agree.
:meth:`RowsFit.decide` is the combined veto/rescue decision: the distance to the *nearest* row replaces the
single row's, and a rescued plant must fill a gap of *its* row.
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




@dataclass(frozen=True)
class RowsFit:
    """Parallel crop rows fitted in one image or one gantry stop, or why none was.

    The per-row :class:`RowFit` fields named ``*_px`` hold the coordinates' unit (``unit``: ``"px"`` or
    ``"m"``).

    Attributes:
        ok: Whether at least one row was fitted.
        reason: Why not (empty when ``ok``).
        rows: The rows, ordered by their offset across the rows.
        direction: ``(2,)`` the shared unit direction (``None`` without a row).
        row_spacing: Median gap between consecutive rows across them (NaN with fewer than two rows).
        plant_spacing: Median intra-row spacing over the rows that have one (NaN if none has).
        stop_reason: Why no further row was fitted.
        unit: The coordinates' unit, for messages.
    """

    ok: bool
    reason: str = ""
    rows: tuple[RowFit, ...] = ()
    direction: NDArray[np.float64] | None = None
    row_spacing: float = float("nan")
    plant_spacing: float = float("nan")
    stop_reason: str = ""
    unit: str = "px"

    def distances(self, centres: ArrayLike) -> NDArray[np.float64]:
        """``(N,)`` distance of each centre to its nearest row (inf without a row)."""
        c = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
        if not self.rows:
            return np.full(len(c), np.inf)
        return np.min(np.stack([r.distances_px(c) for r in self.rows]), axis=0)

    def nearest_row(self, centres: ArrayLike) -> NDArray[np.int64]:
        """``(N,)`` index of each centre's nearest row (−1 without a row)."""
        c = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
        if not self.rows:
            return np.full(len(c), -1, dtype=np.int64)
        return np.argmin(np.stack([r.distances_px(c) for r in self.rows]), axis=0).astype(np.int64)

    def decide(self, centres: ArrayLike, sizes: ArrayLike, p_crop: ArrayLike, veto_frac: float = 2.0,
               rescue_frac: float = 0.3, rescue_floor: float = 0.3, phase_frac: float | None = None
               ) -> RowsDecision:
        """Crop decisions ``p_crop ≥ 0.5`` vetoed or rescued by the nearest row (see the module docstring).

        Args:
            centres: ``(N, 2)`` plant centres, in the fit's unit.
            sizes: ``(N,)`` plant sizes (box side), same unit (only used for the check; tolerances are in the
                fitted rows' plant size).
            p_crop: ``(N,)`` crop probabilities.
            veto_frac: A crop further than this many plant sizes from every row becomes a weed.
            rescue_frac: A weed within this many plant sizes of a row may become a crop.
            rescue_floor: Least crop probability of a rescued plant.
            phase_frac: With a value, a weed is rescued only where the row's spacing puts a crop: its distance
                along the row to the nearest crop within this fraction of a spacing of a whole number of
                spacings (paper 002's cross-check against the planting scheme). ``None``: any gap.
        """
        c = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
        s = np.asarray(sizes, dtype=np.float64).reshape(-1)
        p = np.asarray(p_crop, dtype=np.float64).reshape(-1)
        _check(c, s, p)
        crop = p >= 0.5
        none = np.zeros(len(p), bool)
        if not self.ok:
            return RowsDecision(crop, none, none.copy(), np.full(len(p), -1, np.int64), self)
        near = self.nearest_row(c)
        size = np.array([r.plant_size_px for r in self.rows])[near]
        dist = self.distances(c) / size
        vetoed = crop & (dist > veto_frac)
        rescued = ~crop & (p >= rescue_floor) & (dist <= rescue_frac)
        for k, row in enumerate(self.rows):
            sel = rescued & (near == k)
            if not sel.any():
                continue
            spacing = row.spacing_px if np.isfinite(row.spacing_px) else self.plant_spacing
            if not np.isfinite(spacing):
                rescued[sel] = False
                continue
            along = row.along_px(c)
            mine = crop & ~vetoed & (near == k)
            gap = np.min(np.abs(along[:, None] - along[mine][None, :]), axis=1) if mine.any() else \
                np.full(len(p), np.inf)
            rescued[sel] &= gap[sel] >= 0.5 * spacing
            if phase_frac is not None and mine.any():  # at the row's spacing from its crops: where a crop grows
                off = np.abs(gap / spacing - np.round(gap / spacing))
                rescued[sel] &= off[sel] <= phase_frac
        return RowsDecision((crop & ~vetoed) | rescued, vetoed, rescued, near, self)


@dataclass(frozen=True)
class RowsDecision:
    """Crop/weed decisions after the multi-row prior.

    Attributes:
        is_crop: ``(N,)`` bool final decisions.
        vetoed: ``(N,)`` bool crops turned weeds.
        rescued: ``(N,)`` bool weeds turned crops.
        row: ``(N,)`` int64 nearest row of each plant (−1 without rows).
        fit: The rows used.
    """

    is_crop: NDArray[np.bool_]
    vetoed: NDArray[np.bool_]
    rescued: NDArray[np.bool_]
    row: NDArray[np.int64]
    fit: RowsFit


def _offset_vote(o: NDArray[np.float64], p: NDArray[np.float64], cand: NDArray[np.int64], tol: float
                 ) -> tuple[float, float]:
    """The candidate offset with the largest summed probability within *tol*: ``(offset, support)``."""
    support = np.array([p[np.abs(o - o[i]) <= tol].sum() for i in cand])
    best = int(np.argmax(support))
    near = np.abs(o - o[cand[best]]) <= tol
    return float((o[near] * p[near]).sum() / max(p[near].sum(), 1e-12)), float(support[best])


def _row_at(c: NDArray[np.float64], p: NDArray[np.float64], u: NDArray[np.float64], offset: float, tol: float,
            size: float, free: NDArray[np.bool_]) -> RowFit:
    """The row of direction *u* at normal offset *offset*: inliers among *free*, support and spacing."""
    n = np.array([-u[1], u[0]])
    origin = offset * n
    probe = RowFit(True, origin_px=origin, direction=u)
    inl = (probe.distances_px(c) <= tol) & free
    along = np.sort(probe.along_px(c[inl & (p >= 0.5)]))
    spacing = float(np.median(np.diff(along))) if len(along) >= 3 else float("nan")
    return RowFit(True, "", origin, u, float(p[inl].sum()), size, spacing, inl)


def fit_rows(centres: ArrayLike, sizes: ArrayLike, p_crop: ArrayLike, max_rows: int = 6,
             tolerance_frac: float = 0.5, min_support: float = 2.0, max_candidates: int = 40,
             unit: str = "px", direction_hint: ArrayLike | None = None) -> RowsFit:
    """Parallel crop rows through the plants, fitted one after the other (see the module docstring).

    Args:
        centres: ``(N, 2)`` plant centres (pixels, or metres in the gantry frame).
        sizes: ``(N,)`` plant sizes (box side ``√(w·h)``), same unit.
        p_crop: ``(N,)`` crop probabilities in ``[0, 1]``.
        max_rows: Most rows fitted. Raising it lets scattered weeds form a spurious row only when they
            reach ``min_support``.
        tolerance_frac: Inlier distance from a row, in plant sizes.
        min_support: Least summed crop probability of a row's inliers.
        max_candidates: Line ends tried for the first row (see :func:`fit_row`).
        unit: The coordinates' unit (``"px"`` or ``"m"``), recorded in the result.
        direction_hint: ``(2,)`` the rows' expected direction (e.g. the gantry's x axis), used only to break a
            tie: on a square planting grid rows and columns are equally good rows.

    Returns:
        :class:`RowsFit` (``ok=False`` with the first row's failure as reason when no row is found).

    Raises:
        InputError: Shapes that disagree, NaN, probabilities outside ``[0, 1]``, or ``max_rows < 1``.
    """
    c = np.asarray(centres, dtype=np.float64)
    c = c.reshape(-1, 2) if c.size == 0 else c
    s = np.asarray(sizes, dtype=np.float64).reshape(-1)
    p = np.asarray(p_crop, dtype=np.float64).reshape(-1)
    _check(c, s, p)
    if int(max_rows) < 1:
        raise InputError("row prior", "max_rows >= 1", str(max_rows))
    first = fit_row(c, s, p, tolerance_frac, min_support, max_candidates)
    if not first.ok or first.direction is None:
        return RowsFit(False, first.reason, unit=unit)
    size = first.plant_size_px
    tol = tolerance_frac * max(size, 1e-9)
    cand = np.flatnonzero(p >= 0.5)
    cand = cand[np.argsort(-p[cand], kind="stable")[:max_candidates]]
    hint = None if direction_hint is None else np.asarray(direction_hint, dtype=np.float64).reshape(2)
    best_key: tuple[float, float] | None = None
    u, offsets, stop = first.direction, [], ""
    for d in [first.direction, *_pair_directions(c, cand)]:
        total, offs, why = _greedy_rows(c, p, d, cand, tol, min_support, int(max_rows))
        align = abs(float(d @ hint)) / max(float(np.linalg.norm(hint)), 1e-12) if hint is not None else 0.0
        key = (round(total, 9), round(align, 6))
        if best_key is None or key > best_key:
            best_key, u, offsets, stop = key, d, offs, why
    if not offsets:  # the first row's support came from doubtful plants: the crops alone do not make a row
        return RowsFit(False, stop, unit=unit)
    u, offsets = _refine_direction(c, p, u, offsets, tol)
    order = np.argsort(offsets)
    free = np.ones(len(c), bool)
    rows = []
    for k in order:
        row = _row_at(c, p, u, offsets[k], tol, size, free)
        free &= ~row.inliers  # type: ignore[operator]
        rows.append(row)
    offs = np.sort(np.array(offsets))
    row_spacing = float(np.median(np.diff(offs))) if len(offs) >= 2 else float("nan")
    spacings = [r.spacing_px for r in rows if np.isfinite(r.spacing_px)]
    plant_spacing = float(np.median(spacings)) if spacings else float("nan")
    return RowsFit(True, "", tuple(rows), u, row_spacing, plant_spacing, stop, unit)


def _pair_directions(c: NDArray[np.float64], cand: NDArray[np.int64]) -> list[NDArray[np.float64]]:
    """Unit directions of every pair of candidates (the directions a row may take)."""
    out = []
    for i, j in combinations(cand, 2):
        d = c[j] - c[i]
        length = float(np.hypot(*d))
        if length > 1e-12:
            out.append(d / length)
    return out


def _greedy_rows(c: NDArray[np.float64], p: NDArray[np.float64], u: NDArray[np.float64], cand: NDArray[np.int64],
                 tol: float, min_support: float, max_rows: int) -> tuple[float, list[float], str]:
    """Rows of direction *u* taken one by one (best offset vote, inliers removed): total support, offsets, stop."""
    o = c @ np.array([-u[1], u[0]])
    taken = np.zeros(len(c), bool)
    offsets: list[float] = []
    total = 0.0
    stop = f"{max_rows} rows (the most asked for)"
    while len(offsets) < max_rows:
        left = cand[~taken[cand]]
        if len(left) < 2:
            stop = f"{len(left)} crop candidate(s) left, a row needs 2"
            break
        off, support = _offset_vote(o, np.where(taken | (p < 0.5), 0.0, p), left, tol)  # crops vote
        if support < min_support:
            stop = f"next row's support {support:.2f} below {min_support:g}"
            break
        offsets.append(off)
        total += support
        taken |= np.abs(o - off) <= tol
    return total, offsets, stop


def _refine_direction(c: NDArray[np.float64], p: NDArray[np.float64], u: NDArray[np.float64], offsets: list[float],
                      tol: float) -> tuple[NDArray[np.float64], list[float]]:
    """Shared direction by pooled within-row TLS over every row's crop inliers, then each row's offset again."""
    n = np.array([-u[1], u[0]])
    o = c @ n
    scatter = np.zeros((2, 2))
    members = []
    for off in offsets:
        inl = (np.abs(o - off) <= tol) & (p >= 0.5)
        members.append(inl)
        if inl.sum() >= 2:
            w = p[inl]
            m = (c[inl] * w[:, None]).sum(axis=0) / w.sum()
            d = (c[inl] - m) * np.sqrt(w)[:, None]
            scatter += d.T @ d
    if not np.any(scatter):
        return u, offsets
    vals, vecs = np.linalg.eigh(scatter)
    u2 = vecs[:, int(np.argmax(vals))]
    u2 = u2 if float(u2 @ u) >= 0 else -u2
    n2 = np.array([-u2[1], u2[0]])
    o2 = c @ n2
    new = [float((o2[m] * p[m]).sum() / p[m].sum()) if m.any() else off for m, off in zip(members, offsets,
                                                                                           strict=True)]
    return u2 / np.linalg.norm(u2), new


__all__ = ["RowDecision", "RowFit", "RowsDecision", "RowsFit", "apply_row_prior", "fit_row", "fit_rows"]
