"""Merging the fragments of one weed by depth continuity and shape (fixes paper 002's 89 % over-estimation).

Paper 002 merged mask fragments by distance and area only, and counted 144 weeds for 76 real ones: grasses
and purslane fall apart into blades and leaflets that the colour mask does not join (its stems, raised and
thin, are not green enough). The depth image sees them. :func:`merge_by_depth_and_shape` takes the *parts*
left after the distance-and-area merge (:mod:`rowsight.vision.fragments`) and links two parts when

* **depth continuity**: a path of *raised* pixels — height above the soil over ``max(k_sigma · noise,
  min_height_m)`` — joins them without leaving a reach of ``max_gap_m`` around the parts. Stems and blades
  the colour mask missed stand above the soil; the soil between two neighbouring rosettes does not, so
  plants that touch only through soil stay apart. Thin blades are dotted in a stereo depth image (occlusion
  bands and dropouts): pixels without depth within ``raised_close_m`` of a raised pixel count as raised, and
  the raised mask is closed by a disk of ``raised_close_m``. Two round parts of plant size (each over
  ``piece_area_m2`` and not elongated) are never depth-linked — distinct rosettes. The depth noise
  is the robust spread (1.4826 · MAD) of the height over the soil pixels near the parts unless ``noise_m``
  is given. If more than ``max_raised_soil_frac`` of those soil pixels are "raised" the soil model does not
  fit (a ridge, a tilted plane) and depth links are switched off for the image (``depth_ok = False``, with the reason);
* **shape**: two *elongated* parts (major/minor diameter ≥ ``elongation_min``: blades) within
  ``max_gap_m`` whose axes meet near one end of each (within ``base_frac`` of each blade's length: blades
  of a tuft point to a common base), or that are nearly collinear with a small offset (pieces of one
  blade); or an elongated part whose axis points at a nearby *small* part (at most ``base_area_frac`` of
  the blade's area: the tuft's base). Two round parts of plant size are never linked by shape, however
  close (two separate rosettes); their union being compact is no evidence, since two touching disks are
  compact too;
* **stems** (with a *stems* mask from the caller, e.g. :func:`rowsight.vision.hsv.redder_than_soil`): two
  parts within ``stem_gap_m`` joined by a path of stem pixels (closed by ``raised_close_m``) within
  ``0.6 · stem_gap_m`` of the parts — the red stems that join a purslane's leaflet clusters, flat on the soil
  where depth cannot see them;
* **pieces**: two *small* parts (each at most ``piece_area_m2`` on the ground: a purslane leaflet cluster, a
  blade tip) within ``piece_gap_m`` of each other — pieces too small to be a plant of their own that lie
  together are the leaves of one weed whose stems (flat on the soil) neither colour nor depth sees.

Every union must stay **plant-sized**: links are applied from the closest pair to the farthest, and one that
would make a plant wider than ``max_plant_m`` (its box's longer side) or give it two round plant-sized parts
is refused, so chains of links cannot sweep a weedy patch into one plant.

**Crops are never merged** (the design choice): the merge runs *after* classification and the caller
marks the crop parts ``protected``; they are left out of every link and their pixels are removed from the
raised-path map (so a weed's blades cannot be joined *through* a crop's leaves). The merged weed's
probability is its parts' area-weighted mean, all below the crop threshold, so a merge never turns a weed
into a crop nor joins a crop to a weed.

**Defaults** were chosen on simulator tuning seeds 1011–1029 (never on the report seeds 0–29 of
``bench/sim_weeding_perception.py``): ``piece_area_m2`` 3 → 6 cm² and ``piece_gap_m`` 15 → 20 mm took the
weed over-estimation from 36 % to −4 % there, the stem links purslane's extra fragments from 18 to 7 of 26
plants; a smaller ``piece_gap_m`` (10 mm) keeps 2 % more weeds apart but leaves 10 % over-estimation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.config import bounded, check_fields
from rowsight.core.errors import InputError
from rowsight.vision.fragments import box_gaps
from rowsight.vision.instances import distance_to_soil
from rowsight.vision.morphology import close_mask
from rowsight.vision.plant_geometry import plant_geometry


@dataclass(frozen=True)
class DepthMergeConfig:
    """Parameters of :func:`merge_by_depth_and_shape`.

    Attributes:
        max_gap_m: Largest gap between two parts that may be linked, metres (also the reach of a raised
            path around the parts). Raising it joins blades further apart (and, too far, neighbouring weeds).
        k_sigma: Raised = height above ``k_sigma`` depth-noise sigmas. Lowering it lets noise bridge soil.
        min_height_m: Raised = at least this high, metres, whatever the noise.
        noise_m: Depth noise sigma, metres (``None``: measured on the soil near the parts).
        raised_close_m: Closing of the raised mask, metres (joins the dots of a thin blade's depth). Raising it
            bridges larger depth holes (and, too large, soil between plants).
        max_raised_soil_frac: Above this fraction of "raised" soil pixels the depth links are off.
        elongation_min: Major/minor diameter ratio from which a part is a blade. Lowering it treats
            leaflets as blades (more shape links).
        base_frac: How near one end of each blade their axes must meet, fraction of the blade's length.
        collinear_deg: Axes within this angle are "parallel": linked only when nearly collinear.
        base_area_frac: A part a blade points at joins it when at most this fraction of the blade's area.
        stem_gap_m: Largest gap between two parts joined by a stem path, metres.
        piece_area_m2: Largest ground area of a "piece", m². Raising it joins bigger neighbours (and, too
            high, distinct small weeds).
        piece_gap_m: Largest gap between two pieces that are joined, metres.
        max_plant_m: Longest box side a merged plant may have, metres.
        shape_links: Whether shape links are used at all.
        depth_links: Whether depth links are used at all.
    """

    max_gap_m: float = bounded(0.03, ge=0.0, le=1.0, unit="m")
    k_sigma: float = bounded(3.0, ge=0.0, le=100.0)
    min_height_m: float = bounded(0.006, ge=0.0, le=1.0, unit="m")
    noise_m: float | None = bounded(None, ge=0.0, le=1.0, unit="m")
    raised_close_m: float = bounded(0.006, ge=0.0, le=0.1, unit="m")
    max_raised_soil_frac: float = bounded(0.3, ge=0.0, le=1.0)
    elongation_min: float = bounded(2.5, ge=1.0, le=100.0)
    base_frac: float = bounded(0.35, ge=0.0, le=5.0)
    collinear_deg: float = bounded(8.0, ge=0.0, le=90.0, unit="°")
    base_area_frac: float = bounded(0.5, ge=0.0, le=10.0)
    stem_gap_m: float = bounded(0.06, ge=0.0, le=1.0, unit="m")
    piece_area_m2: float = bounded(6e-4, ge=0.0, le=1.0, unit="m²")
    piece_gap_m: float = bounded(0.02, ge=0.0, le=1.0, unit="m")
    max_plant_m: float = bounded(0.16, gt=0.0, le=10.0, unit="m")
    shape_links: bool = True
    depth_links: bool = True

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True, eq=False)
class DepthMerge:
    """The result of :func:`merge_by_depth_and_shape`.

    Attributes:
        groups: ``(K,)`` int64 merged plant of each part, ``0 … P−1`` in order of first part.
        links: ``(L, 2)`` int64 linked part pairs (part indices, ``i < j``).
        link_kind: ``(L,)`` str, ``"depth"``, ``"stem"``, ``"shape"`` or ``"pieces"`` (the links applied).
        noise_m: The depth noise used, metres (NaN without depth).
        depth_ok: Whether depth links were used.
        reason: Why not (empty when ``depth_ok``).
    """

    groups: NDArray[np.int64]
    links: NDArray[np.int64]
    link_kind: NDArray[np.str_]
    noise_m: float
    depth_ok: bool
    reason: str = ""

    @property
    def n_plants(self) -> int:
        return int(self.groups.max()) + 1 if len(self.groups) else 0


def _first_seen(labels: NDArray[np.int64]) -> NDArray[np.int64]:
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    order = np.argsort(np.argsort(first, kind="stable"), kind="stable")
    return order[inverse.reshape(-1)].astype(np.int64)


def _within(mask: NDArray[np.bool_], radius_px: float) -> NDArray[np.bool_]:
    """Pixels within *radius_px* (Euclidean) of *mask*: a dilation by a disk, through a distance transform."""
    if not mask.any():
        return np.zeros(mask.shape, bool)
    return distance_to_soil(~mask) <= radius_px  # the same bits every call (see distance_to_soil)


def _zone(lab: NDArray[np.int64], free: NDArray[np.bool_], reach_px: int) -> tuple[NDArray[np.bool_], ...]:
    """The free parts' pixels, all parts' pixels, and the reach around the free parts minus the protected ones."""
    part_px = lab > 0
    weed_px = np.concatenate([[False], free])[lab]
    crop_px = part_px & ~weed_px
    zone = _within(weed_px, reach_px)
    if crop_px.any():
        zone &= ~_within(crop_px, 1.0)
    return weed_px, part_px, zone


def _bridged(lab: NDArray[np.int64], weed_px: NDArray[np.bool_], bridge: NDArray[np.bool_]) -> set[tuple[int, int]]:
    """Pairs of free parts in one connected component of ``weed_px | bridge``."""
    _, comp = cv2.connectedComponents((weed_px | bridge).astype(np.uint8), connectivity=8)
    sel = weed_px.ravel()
    pairs_pc = np.unique(np.column_stack([lab.ravel()[sel] - 1, comp.ravel()[sel]]), axis=0)
    by_comp: dict[int, list[int]] = {}
    for p, c in pairs_pc:
        by_comp.setdefault(int(c), []).append(int(p))
    out: set[tuple[int, int]] = set()
    for parts in by_comp.values():
        for i, a in enumerate(parts):
            for b in parts[i + 1 :]:
                out.add((min(a, b), max(a, b)))
    return out


def _depth_pairs(lab: NDArray[np.int64], height: NDArray[np.float64], free: NDArray[np.bool_], reach_px: int,
                 thr: float, close_px: int) -> tuple[set[tuple[int, int]], float]:
    """Part pairs joined by raised paths, and the raised fraction of the soil in reach."""
    weed_px, part_px, zone = _zone(lab, free, reach_px)
    with np.errstate(invalid="ignore"):
        raised = np.nan_to_num(height, nan=-np.inf) > thr
    if close_px > 1:
        near = _within(raised, close_px)
        raised = close_mask(raised | (near & ~np.isfinite(height)), close_px)
    soil = zone & ~part_px
    frac = float(raised[soil].mean()) if soil.any() else 0.0
    return _bridged(lab, weed_px, raised & zone), frac


def _shape_pairs(geo_c: NDArray[np.float64], dmin: NDArray[np.float64], dmax: NDArray[np.float64],
                 ang: NDArray[np.float64], area: NDArray[np.float64], cand: NDArray[np.int64],
                 c: DepthMergeConfig, gap_px: float) -> set[tuple[int, int]]:
    """Part pairs (from *cand*, ``(M, 2)``) linked by the shape rules of the module docstring."""
    out: set[tuple[int, int]] = set()
    elong = dmax / np.maximum(dmin, 1e-9) >= c.elongation_min
    d = np.column_stack([np.cos(ang), np.sin(ang)])
    cos_par = math.cos(math.radians(c.collinear_deg))
    for i, j in cand:
        ei, ej = bool(elong[i]), bool(elong[j])
        if not (ei or ej):
            continue
        if ei and ej:
            cross = d[i, 0] * d[j, 1] - d[i, 1] * d[j, 0]
            if abs(float(d[i] @ d[j])) >= cos_par:  # parallel: pieces of one blade when nearly collinear
                off = geo_c[j] - geo_c[i]
                perp = abs(off[0] * d[i, 1] - off[1] * d[i, 0])
                if perp <= max(0.5 * min(dmin[i], dmin[j]), 1.0) * 2:
                    out.add((int(i), int(j)))
                continue
            # intersection P = c_i + t_i d_i = c_j + t_j d_j
            off = geo_c[j] - geo_c[i]
            ti = (off[0] * d[j, 1] - off[1] * d[j, 0]) / cross
            tj = (off[0] * d[i, 1] - off[1] * d[i, 0]) / cross
            near_i = abs(abs(ti) - dmax[i] / 2) <= c.base_frac * dmax[i]
            near_j = abs(abs(tj) - dmax[j] / 2) <= c.base_frac * dmax[j]
            if near_i and near_j:
                out.add((int(i), int(j)))
            continue
        b, s = (i, j) if ei else (j, i)  # blade b, other part s
        if area[s] > c.base_area_frac * area[b]:
            continue
        off = geo_c[s] - geo_c[b]
        along = abs(float(off @ d[b]))
        perp = abs(off[0] * d[b, 1] - off[1] * d[b, 0])
        if perp <= max(dmax[s] / 2, c.base_frac * dmax[b]) and dmax[b] / 2 - dmax[s] <= along \
                <= dmax[b] / 2 + gap_px + dmax[s]:
            out.add((int(min(i, j)), int(max(i, j))))
    return out


def merge_by_depth_and_shape(labels: NDArray[np.integer], height_m: NDArray[np.floating] | None,
                             metres_per_pixel: float, protected: ArrayLike | None = None,
                             config: DepthMergeConfig = DepthMergeConfig(),
                             stems: NDArray[np.bool_] | None = None) -> DepthMerge:
    """Group the parts of *labels* into plants by depth continuity and shape (see the module docstring).

    Args:
        labels: ``(H, W)`` integer map of the parts, 0 = soil, part ``k`` = label ``k + 1`` (every label
            ``1 … K`` present, as :class:`~rowsight.vision.hsv.PlantSegmentation.labels`).
        height_m: ``(H, W)`` height above the soil, metres (NaN = no depth), or ``None`` (shape links only).
        metres_per_pixel: Ground sampling distance, metres per pixel.
        protected: ``(K,)`` bool parts never merged (the crops), or ``None``.
        config: The rules' parameters.
        stems: ``(H, W)`` bool stem-coloured pixels (not plant), or ``None`` (no stem links).

    Returns:
        :class:`DepthMerge`.

    Raises:
        InputError: Mismatched shapes, labels not ``1 … K``, or an implausible pixel size.
    """
    lab = np.asarray(labels)
    if lab.ndim != 2 or not np.issubdtype(lab.dtype, np.integer) or (lab.size and lab.min() < 0):
        raise InputError("depth merge", "an (H, W) non-negative integer label map", f"{lab.dtype} {lab.shape}")
    lab = lab.astype(np.int64, copy=False)
    gsd = float(metres_per_pixel)
    if not (math.isfinite(gsd) and 1e-6 <= gsd <= 0.5):
        raise InputError("depth merge", "a ground sampling distance in [1e-6, 0.5] m/px", repr(metres_per_pixel))
    k = int(lab.max(initial=0))
    geo = plant_geometry(lab)
    if len(geo) != k:
        raise InputError("depth merge", f"labels 1 … {k} all present", f"{len(geo)} distinct labels")
    prot = np.zeros(k, bool) if protected is None else np.asarray(protected, dtype=bool).reshape(-1)
    if prot.shape != (k,):
        raise InputError("depth merge", f"({k},) protected flags", f"shape {prot.shape}")
    if stems is not None and np.shape(stems) != lab.shape:
        raise InputError("depth merge", f"a stem mask of shape {lab.shape}", f"shape {np.shape(stems)}")
    if height_m is not None and np.shape(height_m) != lab.shape:
        raise InputError("depth merge", f"a height map of shape {lab.shape}", f"shape {np.shape(height_m)}")
    none = np.zeros((0, 2), np.int64)
    if k < 2:
        return DepthMerge(np.arange(k, dtype=np.int64), none, np.zeros(0, str), float("nan"), False,
                          "fewer than 2 parts")
    free = ~prot
    gap_px = config.max_gap_m / gsd
    gaps = box_gaps(geo.xyxy, geo.xyxy)
    iu, ju = np.triu_indices(k, 1)
    keep = (gaps[iu, ju] <= gap_px) & free[iu] & free[ju]
    cand = np.column_stack([iu[keep], ju[keep]]).astype(np.int64)
    links: dict[tuple[int, int], str] = {}
    elong = geo.max_diameter_px / np.maximum(geo.min_diameter_px, 1e-9) >= config.elongation_min
    whole = (geo.area_px * gsd**2 > config.piece_area_m2) & ~elong  # a rosette of its own: never bridged
    noise, depth_ok, reason = float("nan"), False, "no depth"
    if not config.depth_links:
        reason = "depth links off"
    elif height_m is not None and len(cand):
        h = np.asarray(height_m, dtype=np.float64)
        near = _within(lab > 0, max(round(gap_px), 1)) & (lab == 0) & np.isfinite(h)
        if config.noise_m is not None:
            noise = float(config.noise_m)
        elif near.sum() >= 50:
            sh = h[near]
            noise = float(1.4826 * np.median(np.abs(sh - np.median(sh))))
        if math.isfinite(noise):
            thr = max(config.k_sigma * noise, config.min_height_m)
            pairs, frac = _depth_pairs(lab, h, free, max(round(gap_px), 1), thr,
                                       round(config.raised_close_m / gsd))
            if frac > config.max_raised_soil_frac:
                reason = f"{100 * frac:.0f} % of the soil near the plants is raised: the soil model does not fit"
            else:
                depth_ok, reason = True, ""
                cand_set = {(int(a), int(b)) for a, b in cand if not (whole[a] and whole[b])}
                for p in pairs & cand_set:
                    links[p] = "depth"
        else:
            reason = "too few soil pixels with depth to measure the noise"
    if stems is not None and config.shape_links:
        far = (gaps[iu, ju] <= config.stem_gap_m / gsd) & free[iu] & free[ju]
        stem_cand = {(int(a), int(b)) for a, b in zip(iu[far], ju[far], strict=True) if not (whole[a] and whole[b])}
        if stem_cand:
            close_px = round(config.raised_close_m / gsd)
            st = np.asarray(stems, dtype=bool)
            st = close_mask(st, close_px) if close_px > 1 else st
            weed_px, _, zone = _zone(lab, free, max(round(0.6 * config.stem_gap_m / gsd), 1))
            for p in _bridged(lab, weed_px, st & zone) & stem_cand:
                links.setdefault(p, "stem")
    if config.shape_links and len(cand):
        for p in _shape_pairs(geo.centre_px, geo.min_diameter_px, geo.max_diameter_px, geo.angle_rad,
                              geo.area_px, cand, config, gap_px):
            links.setdefault(p, "shape")
        small = geo.area_px * gsd**2 <= config.piece_area_m2
        for a, b in cand:
            if small[a] and small[b] and gaps[a, b] <= config.piece_gap_m / gsd:
                links.setdefault((int(a), int(b)), "pieces")
    groups, applied = _union(links, gaps, geo.xyxy, config.max_plant_m / gsd, whole)
    pairs_arr = np.array(applied, dtype=np.int64).reshape(-1, 2)
    kinds = np.array([links[tuple(p)] for p in pairs_arr.tolist()], dtype=str).reshape(-1)
    return DepthMerge(_first_seen(groups), pairs_arr, kinds, noise, depth_ok, reason)


def _union(links: dict[tuple[int, int], str], gaps: NDArray[np.float64], xyxy: NDArray[np.float64],
           max_side_px: float, whole: NDArray[np.bool_]) -> tuple[NDArray[np.int64], list[tuple[int, int]]]:
    """Union-find over *links*, closest pair first, refusing unions whose box is longer than *max_side_px* or that
    would hold two *whole* parts (two rosettes of their own)."""
    k = len(whole)
    parent = np.arange(k)
    box = np.array(xyxy, dtype=np.float64).copy()
    n_whole = whole.astype(np.int64).copy()

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = int(parent[i])
        return i

    applied = []
    for a, b in sorted(links, key=lambda p: (gaps[p[0], p[1]], p)):
        ra, rb = root(a), root(b)
        if ra == rb:
            continue
        u = np.concatenate([np.minimum(box[ra, :2], box[rb, :2]), np.maximum(box[ra, 2:], box[rb, 2:])])
        if max(u[2] - u[0], u[3] - u[1]) > max_side_px or n_whole[ra] + n_whole[rb] > 1:
            continue
        parent[rb] = ra
        box[ra] = u
        n_whole[ra] += n_whole[rb]
        applied.append((a, b))
    return np.array([root(i) for i in range(k)], dtype=np.int64), sorted(applied)


def relabel(labels: NDArray[np.integer], groups: NDArray[np.int64]) -> NDArray[np.int32]:
    """The ``(H, W)`` int32 map of the merged plants: part ``k`` (label ``k + 1``) → ``groups[k] + 1``."""
    lut = np.concatenate([[0], np.asarray(groups, dtype=np.int64) + 1]).astype(np.int32)
    return lut[np.asarray(labels, dtype=np.int64)]


__all__ = ["DepthMerge", "DepthMergeConfig", "merge_by_depth_and_shape", "relabel"]
