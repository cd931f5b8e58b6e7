"""Soil surface and plant height from metric depth.

Paper 002 (Visentin et al. 2023, section 2.6) estimates a plant's height from the depth inside a circular
region at the plant's centre and the soil height from the inverted vegetation mask around it. This module
gives the pieces, on robot-frame points (``(H, W, 3)`` metres, NaN rows where depth is missing, as
:meth:`rowsight.core.camera.Camera.depth_to_points` and :meth:`rowsight.core.rgbd.RGBDImage.points_m`
return them):

- :func:`fit_soil`: a robust surface ``z = f(x, y)`` (plane or quadratic) through the soil. Plants stick up
  from the soil, so a RANSAC fit (scikit-image ``measure.ransac``) on a seeded subsample of the valid points
  rejects them as outliers; soil is the lowest surface, so when a consensus found on an even canopy has a
  well-supported surface below it, that one is taken.
- :func:`height_above_soil`: every pixel's height above that surface (metres, NaN where unknown).
- :func:`local_soil_z`: the paper's local soil height, the median z of soil pixels in an annulus.
- :func:`vegetation_from_height`: plants from depth alone, for depth-only sensors.
- :func:`fill_depth_holes`: small holes filled with the nearest valid depth, for display and region
  statistics only.

Heights are vertical (robot-frame z) distances, not distances normal to the surface: for a soil slope of
θ they differ by a factor cos θ (< 1.5 % up to 10°).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import ClassVar

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from skimage.measure import ransac

from rowsight.core.errors import InputError
from rowsight.vision.morphology import disk

#: Surface models and their number of coefficients.
SOIL_MODELS: dict[str, int] = {"plane": 3, "quadratic": 6}
#: Fewest candidate soil points :func:`fit_soil` fits a surface to (more than any model's sample size, so
#: the consensus means something).
MIN_SOIL_POINTS = 50
#: Fewest inliers an accepted soil fit has.
MIN_SOIL_INLIERS = 30
#: RANSAC trials at most, and the probability of having drawn one outlier-free sample at which it stops.
RANSAC_MAX_TRIALS = 400
RANSAC_STOP_PROBABILITY = 0.999
#: RANSAC scores its trial surfaces on a seeded subset of at most this many candidates (plenty for 3 or 6
#: coefficients); the final least squares and inliers use all of them. It also keeps scikit-image's per-trial
#: sums below the length where OpenBLAS goes multi-threaded, which on a busy machine made each one ~1000× slower.
RANSAC_SCORE_POINTS = 8000
#: Soil is the lowest surface: when at least ``LOWER_RATIO`` × a consensus's inliers lie further than
#: ``LOWER_MARGIN × residual_m`` below it, :func:`fit_soil` fits again on those points and takes the surface
#: it finds there if that has at least ``LOWER_RATIO`` × as many inliers (a real surface, not walls, edges or
#: pits), at most ``LOWER_REFITS`` times.
LOWER_RATIO = 0.5
LOWER_MARGIN = 3.0
LOWER_REFITS = 2


# ----------------------------------------------------------------------------- surface models
def _design(xy: NDArray[np.float64], n_coeffs: int) -> NDArray[np.float64]:
    """Design matrix ``(N, n_coeffs)`` of ``1, x, y[, x², x·y, y²]``."""
    x, y = xy[:, 0], xy[:, 1]
    cols = [np.ones_like(x), x, y]
    if n_coeffs == 6:
        cols += [x * x, x * y, y * y]
    return np.column_stack(cols)


def _evaluate(coeffs: NDArray[np.float64], x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """``f(x, y)`` of the coefficients (3 or 6, the :class:`SoilFit` order), without a design matrix."""
    c = coeffs
    if len(c) == 3:
        return c[0] + c[1] * x + c[2] * y
    return c[0] + x * (c[1] + c[3] * x + c[4] * y) + y * (c[2] + c[5] * y)


def _lstsq(points: NDArray[np.float64], n_coeffs: int) -> NDArray[np.float64] | None:
    """Least-squares coefficients of ``z = f(x, y)`` through *points* ``(N, 3)``; ``None`` when degenerate."""
    if len(points) < n_coeffs:
        return None
    A = _design(points[:, :2], n_coeffs)
    scale = np.abs(A).max(axis=0)
    scale[scale == 0] = 1.0
    As = A / scale  # column equilibration: x² terms are much smaller than 1 in metres
    coeffs_s, _, rank, sv = np.linalg.lstsq(As, points[:, 2], rcond=None)
    if rank < n_coeffs or sv[-1] < 1e-9 * sv[0]:
        return None
    coeffs = coeffs_s / scale
    return coeffs if np.all(np.isfinite(coeffs)) else None


class _Surface:
    """A RANSAC model for scikit-image: vertical residuals of ``z = f(x, y)``.

    Has both scikit-image APIs: ``from_estimate`` (0.26 and later) and the older ``estimate``.
    """

    n_coeffs: ClassVar[int] = 3

    def __init__(self, coeffs: NDArray[np.float64] | None = None) -> None:
        self.coeffs = coeffs

    def __bool__(self) -> bool:
        return self.coeffs is not None

    @classmethod
    def from_estimate(cls, data: NDArray[np.float64]) -> _Surface:
        return cls(_lstsq(data, cls.n_coeffs))

    def estimate(self, data: NDArray[np.float64]) -> bool:
        self.coeffs = _lstsq(data, self.n_coeffs)
        return self.coeffs is not None

    def residuals(self, data: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.coeffs is None:
            return np.full(len(data), np.inf)
        return data[:, 2] - _evaluate(self.coeffs, data[:, 0], data[:, 1])


class _Plane(_Surface):
    n_coeffs: ClassVar[int] = 3


class _Quadratic(_Surface):
    n_coeffs: ClassVar[int] = 6


_MODEL_CLASSES: dict[str, type[_Surface]] = {"plane": _Plane, "quadratic": _Quadratic}


# ----------------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class SoilFit:
    """A soil surface ``z = f(x, y)`` in the camera's robot frame, or the reason there is none.

    Attributes:
        ok: Whether a surface was fitted. ``False`` is an expected failure (no depth, too few soil points,
            no consensus), never an exception; then :meth:`z_at` gives NaN.
        reason: Why not, one line; ``""`` when *ok*.
        model: ``"plane"`` (``z = c0 + c1·x + c2·y``) or ``"quadratic"``
            (``z = c0 + c1·x + c2·y + c3·x² + c4·x·y + c5·y²``), x and y in metres.
        coeffs: ``(3,)`` or ``(6,)`` float64 coefficients in the order above (z in metres); NaN when not *ok*.
        inlier_fraction: Fraction of the candidate soil points (valid, not excluded, after subsampling)
            within ``residual_m`` of the surface, in [0, 1]; 0 when not *ok*.
        rms_m: Root mean square of the inliers' vertical residuals, metres; NaN when not *ok*.
    """

    ok: bool
    reason: str
    model: str
    coeffs: NDArray[np.float64]
    inlier_fraction: float
    rms_m: float

    def __post_init__(self) -> None:
        if self.model not in SOIL_MODELS:
            raise InputError(None, f"a soil model in {sorted(SOIL_MODELS)}", repr(self.model))
        c = np.array(self.coeffs, dtype=np.float64).reshape(-1)
        if len(c) != SOIL_MODELS[self.model]:
            raise InputError(None, f"{SOIL_MODELS[self.model]} coefficients for a {self.model}", str(len(c)))
        c.setflags(write=False)
        object.__setattr__(self, "coeffs", c)

    @staticmethod
    def failed(reason: str, model: str = "quadratic") -> SoilFit:
        """A fit that did not happen, for *reason*."""
        return SoilFit(False, reason, model, np.full(SOIL_MODELS.get(model, 6), np.nan), 0.0, math.nan)

    def z_at(self, xy_m: ArrayLike) -> NDArray[np.float64]:
        """Soil height under ground points ``(N, 2)`` (robot metres) → ``(N,)`` metres; NaN when not *ok*."""
        xy = _xy(xy_m)
        if not self.ok:
            return np.full(len(xy), np.nan)
        return _evaluate(self.coeffs, xy[:, 0], xy[:, 1])


def _xy(xy_m: ArrayLike) -> NDArray[np.float64]:
    xy = np.asarray(xy_m, dtype=np.float64)
    if xy.ndim == 1 and xy.shape == (2,):
        xy = xy.reshape(1, 2)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise InputError("xy_m", "(N, 2) ground points in metres", f"shape {xy.shape}")
    return xy


def _points(points_m: ArrayLike, name: str = "points_m") -> NDArray[np.float64]:
    if isinstance(points_m, np.ndarray) and points_m.dtype == np.float64:
        p = points_m
    else:
        try:
            p = np.asarray(points_m, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise InputError(name, "(H, W, 3) points in metres", type(points_m).__name__) from e
    if p.ndim != 3 or p.shape[2] != 3 or p.shape[0] == 0 or p.shape[1] == 0:
        raise InputError(name, "(H, W, 3) points in metres (NaN where no depth)", f"shape {p.shape}")
    return p


def _mask(mask: ArrayLike | None, shape: tuple[int, ...], name: str) -> NDArray[np.bool_] | None:
    if mask is None:
        return None
    m = np.asarray(mask)
    if m.shape != shape:
        raise InputError(name, f"an (H, W) mask of shape {shape}", f"shape {m.shape}")
    if m.dtype != bool:
        if not (np.issubdtype(m.dtype, np.integer) or np.issubdtype(m.dtype, np.bool_)):
            raise InputError(name, "a bool mask", str(m.dtype))
        m = m != 0
    return m


# ----------------------------------------------------------------------------- fitting
def fit_soil(
    points_m: NDArray[np.float64],
    exclude: NDArray[np.bool_] | None = None,
    *,
    model: str = "quadratic",
    max_points: int = 20000,
    residual_m: float = 0.01,
    seed: int = 0,
) -> SoilFit:
    """Fit the soil surface ``z = f(x, y)`` robustly through the valid points that are not excluded.

    Plants stick up from the soil: RANSAC (scikit-image) on a seeded random subsample keeps the largest
    consensus within ``residual_m`` of a surface and rejects the plants as outliers (a quadratic's RANSAC
    starts from a plane's consensus, since 6-point samples are rarely all soil); the final surface is the
    least-squares fit of that consensus. Soil is the lowest surface, so when a consensus has a well-supported
    surface below it (the consensus was on the tops of a dense, even canopy), that lower surface is taken
    (see ``LOWER_RATIO``); scattered points below (walls, edges, pits) are not.

    Args:
        points_m: ``(H, W, 3)`` robot-frame points in metres, NaN rows where there is no depth.
        exclude: ``(H, W)`` bool, pixels not to use as soil (e.g. the vegetation mask), or ``None``. Excluding
            the plants makes the fit easier and faster but is not required.
        model: ``"quadratic"`` (default) follows low-frequency undulation of uneven soil over the view;
            ``"plane"`` is stiffer (3 coefficients), the better choice for flat ground, small views or few
            soil points, where a quadratic may bend into dense plants.
        max_points: Candidate points kept after subsampling; the inliers and the final least squares use all
            of them, RANSAC scores its trials on at most ``RANSAC_SCORE_POINTS`` of them. Raising it makes the
            final surface and ``inlier_fraction`` steadier at a cost linear in it (small next to RANSAC);
            lowering it (≥ ``MIN_SOIL_POINTS``) speeds up the final step at the price of more variance.
        residual_m: Inlier band, metres, on either side of the surface. It should be 2–3 × the depth noise:
            raising it tolerates noisier depth and rougher soil but lets low plants (and their leaf edges)
            into the soil; lowering it below the noise leaves too few inliers and makes the fit erratic.
        seed: Seed of the subsample and of RANSAC's samples: the same input and seed give the same fit.

    Returns:
        A :class:`SoilFit`; ``ok=False`` with a reason when there is no valid depth, too few candidate soil
        points (fewer than ``MIN_SOIL_POINTS``), their x–y positions are degenerate, or no consensus of at
        least ``MIN_SOIL_INLIERS`` points is found.

    Raises:
        InputError: *points_m* is not ``(H, W, 3)``, *exclude* has another shape, an unknown *model*, or a
            non-positive *max_points* or *residual_m*.
    """
    p = _points(points_m)
    ex = _mask(exclude, p.shape[:2], "exclude")
    if model not in SOIL_MODELS:
        raise InputError("model", f"one of {sorted(SOIL_MODELS)}", repr(model))
    if isinstance(max_points, bool) or int(max_points) != max_points or max_points < MIN_SOIL_POINTS:
        raise InputError("max_points", f"an integer >= {MIN_SOIL_POINTS}", repr(max_points))
    if not (math.isfinite(residual_m) and residual_m > 0):
        raise InputError("residual_m", "a positive inlier band in metres", repr(residual_m))
    flat = p.reshape(-1, 3)
    with np.errstate(invalid="ignore", over="ignore"):
        valid = np.isfinite(flat.sum(axis=1))  # any NaN or inf coordinate
    n_valid = int(np.count_nonzero(valid))
    if n_valid == 0:
        return SoilFit.failed("no valid depth", model)
    if ex is not None:
        valid &= ~ex.reshape(-1)
    idx = np.flatnonzero(valid)
    if len(idx) < MIN_SOIL_POINTS:
        return SoilFit.failed(
            f"too few soil points: {len(idx)} valid and not excluded, need {MIN_SOIL_POINTS}", model)
    rng = np.random.default_rng(seed)
    if len(idx) > max_points:
        idx = np.sort(rng.choice(idx, int(max_points), replace=False))
    cand = flat[idx]
    model_class = _MODEL_CLASSES[model]
    if _lstsq(cand, model_class.n_coeffs) is None:
        return SoilFit.failed("degenerate soil points: their x-y positions do not span a surface", model)

    surface = _ransac(cand, model_class, residual_m, rng)
    for _ in range(LOWER_REFITS):
        if surface is None:
            break
        r = surface.residuals(cand)
        below = r < -LOWER_MARGIN * residual_m
        n_in = int(np.count_nonzero(np.abs(r) < residual_m))
        if np.count_nonzero(below) < max(LOWER_RATIO * n_in, MIN_SOIL_POINTS):
            break
        lower = _ransac(cand[below], model_class, residual_m, rng)  # a surface below: is it one?
        if lower is None or np.count_nonzero(np.abs(lower.residuals(cand)) < residual_m) < LOWER_RATIO * n_in:
            break  # scattered points (walls, edges, pits), not a surface
        surface = lower
    if surface is None or surface.coeffs is None:
        return SoilFit.failed("no consensus surface among the soil points", model)
    # final least squares on the consensus, then its inliers among all candidates
    r = surface.residuals(cand)
    inl = np.abs(r) < residual_m
    refined = _lstsq(cand[inl], model_class.n_coeffs) if np.count_nonzero(inl) >= MIN_SOIL_INLIERS else None
    if refined is not None:
        surface = model_class(refined)
        r = surface.residuals(cand)
        inl = np.abs(r) < residual_m
    n_in = int(np.count_nonzero(inl))
    if n_in < MIN_SOIL_INLIERS:
        return SoilFit.failed(f"no consensus: {n_in} soil inliers within {residual_m:g} m, "
                              f"need {MIN_SOIL_INLIERS}", model)
    assert surface.coeffs is not None
    return SoilFit(True, "", model, surface.coeffs, n_in / len(cand), float(np.sqrt(np.mean(r[inl] ** 2))))


def _ransac(data: NDArray[np.float64], model_class: type[_Surface], residual_m: float,
            rng: np.random.Generator) -> _Surface | None:
    n = model_class.n_coeffs
    if len(data) < max(n + 1, MIN_SOIL_INLIERS):
        return None
    if len(data) > RANSAC_SCORE_POINTS:
        data = data[np.sort(rng.choice(len(data), RANSAC_SCORE_POINTS, replace=False))]
    with warnings.catch_warnings():  # "No inliers found": reported as a failed fit instead
        warnings.simplefilter("ignore", UserWarning)
        initial = None
        if n > 3:  # a quadratic's 6-point samples are rarely all soil: start from a plane's consensus
            plane, _ = ransac(data, _Plane, min_samples=3, residual_threshold=2 * residual_m,
                              max_trials=RANSAC_MAX_TRIALS, stop_probability=RANSAC_STOP_PROBABILITY, rng=rng)
            if plane:
                initial = np.abs(plane.residuals(data)) < 2 * residual_m
                if np.count_nonzero(initial) < max(n + 1, MIN_SOIL_INLIERS):
                    initial = None
        fitted, inliers = ransac(
            data, model_class, min_samples=n, residual_threshold=residual_m, max_trials=RANSAC_MAX_TRIALS,
            stop_probability=RANSAC_STOP_PROBABILITY, rng=rng, initial_inliers=initial,
        )
    if fitted is None or inliers is None or not fitted or np.count_nonzero(inliers) < MIN_SOIL_INLIERS:
        return None
    return fitted


def soil_z_at(soil: SoilFit, xy_m: ArrayLike) -> NDArray[np.float64]:
    """Soil height under ground points ``(N, 2)`` (robot metres) → ``(N,)`` metres; NaN when not ``ok``."""
    return soil.z_at(xy_m)


def height_above_soil(points_m: NDArray[np.float64], soil: SoilFit) -> NDArray[np.float64]:
    """Every pixel's height above the soil surface, vertically (robot-frame z).

    Args:
        points_m: ``(H, W, 3)`` robot-frame points in metres, NaN rows where there is no depth.
        soil: The fitted surface.

    Returns:
        ``(H, W)`` float64 metres (negative below the surface); NaN where there is no depth or the fit failed.
    """
    p = _points(points_m)
    if not soil.ok:
        return np.full(p.shape[:2], np.nan)
    return p[..., 2] - _evaluate(soil.coeffs, p[..., 0], p[..., 1])


def soil_inliers(points_m: NDArray[np.float64], soil: SoilFit, residual_m: float = 0.01) -> NDArray[np.bool_]:
    """``(H, W)`` bool: pixels whose point lies within *residual_m* (metres) of the soil surface."""
    h = height_above_soil(points_m, soil)
    with np.errstate(invalid="ignore"):
        return np.abs(h) < residual_m


# ----------------------------------------------------------------------------- local statistics
def local_soil_z(
    points_m: NDArray[np.float64],
    soil_mask: NDArray[np.bool_],
    centre_px: ArrayLike,
    inner_px: float,
    outer_px: float,
    *,
    min_points: int = 10,
) -> float:
    """Paper 002's local soil height: the median z of the soil pixels in an annulus around a plant.

    Args:
        points_m: ``(H, W, 3)`` robot-frame points in metres, NaN rows where there is no depth.
        soil_mask: ``(H, W)`` bool, True on soil (e.g. the inverted vegetation mask).
        centre_px: ``(u, v)`` annulus centre in pixels.
        inner_px: Inner radius in pixels (≥ 0; pixels nearer the centre are not used). Raise it to keep clear
            of the plant's own leaf edges and mixed depth at its border.
        outer_px: Outer radius in pixels (> *inner_px*). Raising it gives more soil points (steadier) but
            lets a slope or undulation of the soil bias the local height.
        min_points: Fewest valid soil pixels needed.

    Returns:
        The median robot-frame z of the valid soil pixels with ``inner_px ≤ r ≤ outer_px``, metres; NaN when
        fewer than *min_points*.

    Raises:
        InputError: Bad shapes, a centre that is not two finite numbers, or radii out of order.
    """
    p = _points(points_m)
    m = _mask(soil_mask, p.shape[:2], "soil_mask")
    assert m is not None
    c = np.asarray(centre_px, dtype=np.float64).reshape(-1)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise InputError("centre_px", "a finite (u, v) pixel", repr(centre_px))
    if not (math.isfinite(inner_px) and math.isfinite(outer_px) and 0 <= inner_px < outer_px):
        raise InputError("inner_px/outer_px", "0 <= inner_px < outer_px", f"{inner_px}, {outer_px}")
    h, w = p.shape[:2]
    u0, u1 = max(0, math.floor(c[0] - outer_px)), min(w, math.ceil(c[0] + outer_px) + 1)
    v0, v1 = max(0, math.floor(c[1] - outer_px)), min(h, math.ceil(c[1] + outer_px) + 1)
    if u0 >= u1 or v0 >= v1:
        return math.nan
    vv, uu = np.mgrid[v0:v1, u0:u1]
    r2 = (uu - c[0]) ** 2 + (vv - c[1]) ** 2
    ring = (r2 >= inner_px**2) & (r2 <= outer_px**2) & m[v0:v1, u0:u1]
    z = p[v0:v1, u0:u1, 2][ring]
    z = z[np.isfinite(z)]
    return float(np.median(z)) if len(z) >= min_points else math.nan


# ----------------------------------------------------------------------------- depth-only plants
def vegetation_from_height(
    height_m: NDArray[np.float64],
    min_height_m: float = 0.01,
    *,
    max_height_m: float = math.inf,
    min_area_px: int = 0,
    open_px: int = 0,
) -> NDArray[np.bool_]:
    """Plants from depth alone: pixels standing at least *min_height_m* above the soil.

    For depth-only sensors (no colour to segment), or to check a colour mask.

    Args:
        height_m: ``(H, W)`` heights above the soil in metres (:func:`height_above_soil`), NaN where unknown.
        min_height_m: Lowest plant height, metres. Raise it above the soil fit's residual (clods, noise,
            unevenness the surface does not follow) to avoid false plants; lower it to find seedlings, at the
            price of soil roughness showing up as plants. Should be at least ~3 × the fit's ``rms_m``.
        max_height_m: Highest plausible plant, metres; taller pixels (flying pixels, a tool in the view) are
            not vegetation.
        min_area_px: Drop connected components (8-connected) smaller than this many pixels; 0 keeps all.
        open_px: Diameter of a morphological opening by a disk (:func:`rowsight.vision.morphology.disk`)
            applied first: removes speckle and flying-pixel streaks narrower than it, and thin leaves and grass
            blades with them; 0 or 1 for none.

    Returns:
        ``(H, W)`` bool mask; NaN heights are never vegetation.

    Raises:
        InputError: *height_m* is not 2-D, or the thresholds are out of order.
    """
    hm = np.asarray(height_m, dtype=np.float64)
    if hm.ndim != 2:
        raise InputError("height_m", "an (H, W) height image in metres", f"shape {hm.shape}")
    if not (math.isfinite(min_height_m) and min_height_m < max_height_m):
        raise InputError("min_height_m", "a finite height below max_height_m", f"{min_height_m}, {max_height_m}")
    with np.errstate(invalid="ignore"):
        veg = (hm >= min_height_m) & (hm <= max_height_m)
    m8 = veg.view(np.uint8)
    if open_px > 1:
        m8 = cv2.morphologyEx(m8, cv2.MORPH_OPEN, disk(int(open_px)))
    if min_area_px > 1:
        n, labels, stats, _ = cv2.connectedComponentsWithStats(m8, connectivity=8)
        keep = stats[:, cv2.CC_STAT_AREA] >= min_area_px
        keep[0] = False
        return keep[labels] if n > 1 else np.zeros(hm.shape, dtype=bool)
    return m8.astype(bool)


# ----------------------------------------------------------------------------- holes
def fill_depth_holes(depth_m: NDArray[np.floating], max_hole_px: int) -> NDArray[np.float64]:
    """Fill small holes of a depth image with the nearest valid depth — for display and region statistics only.

    A filled pixel is invented, not measured: keep the original image (with its NaNs) for geometry — soil
    fits, heights for the tool, plant detection — and use this only for pictures or for statistics over a
    region where a few missing pixels would bias a mean. Holes larger than *max_hole_px* stay NaN.

    Args:
        depth_m: ``(H, W)`` depth (metres), NaN (or ≤ 0) where missing.
        max_hole_px: Largest hole (8-connected missing pixels) to fill, pixels; 0 fills nothing.

    Returns:
        A new ``(H, W)`` float64 image; pixels of holes of at most *max_hole_px* take the nearest valid
        pixel's depth, the rest is unchanged (larger holes stay NaN).

    Raises:
        InputError: *depth_m* is not 2-D or *max_hole_px* is negative.
    """
    d = np.array(depth_m, dtype=np.float64)
    if d.ndim != 2:
        raise InputError("depth_m", "an (H, W) depth image in metres", f"shape {d.shape}")
    if max_hole_px < 0:
        raise InputError("max_hole_px", "a hole size >= 0 px", repr(max_hole_px))
    missing = ~(np.isfinite(d) & (d > 0))
    d[missing] = np.nan
    if max_hole_px == 0 or not missing.any() or missing.all():
        return d
    _, labels, stats, _ = cv2.connectedComponentsWithStats(missing.view(np.uint8), connectivity=8)
    small = stats[:, cv2.CC_STAT_AREA] <= max_hole_px
    small[0] = False
    fill = small[labels]
    if not fill.any():
        return d
    _, (iv, iu) = ndimage.distance_transform_edt(missing, return_indices=True)
    d[fill] = d[iv[fill], iu[fill]]
    return d
