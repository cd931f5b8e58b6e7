"""``VegetationDetector``: rowsight's default, weight-free plant detector (registered as ``"vegetation"``).

Pipeline (after Visentin et al. 2023, paper 002, §2.5, with an index threshold in place of the paper's
HSV box by default):

1. **Resize** the frame by ``scale`` (``cv2.INTER_AREA``) — every later step runs at that resolution.
2. **Greenness**: the vegetation index ``index`` mapped to uint8 (:func:`rowsight.vision.indices.index_u8`),
   smoothed by a Gaussian of ``blur_sigma_px`` (full-resolution pixels) to suppress sensor noise.
3. **Threshold** (``threshold_method``): Kittler–Illingworth minimum error (default), Otsu, a fixed
   value, or paper 002's HSV box (optionally with illuminance-dependent minimum S and V). Automatic
   thresholds are never below ``index_floor``, so bare soil stays empty.
4. :meth:`VegetationDetector.segment` returns that mask at full resolution (the greenness is upsampled
   bilinearly before thresholding, which keeps thin leaves), minus specks under ``speck_area_px``.
5. :meth:`VegetationDetector.detect` goes on at the working resolution: opening by a disk of
   ``open_kernel_px``, closing by a disk of ``close_kernel_px``, connected components, fragments under
   ``speck_area_px`` dropped, adaptive merging of fragments into plants
   (:func:`rowsight.vision.fragments.merge_fragments`), plants outside ``[min_area_px, max_area_px]``
   dropped, boxes mapped back to full resolution.

Sizes (kernels, areas, sigma) are always in **full-resolution** pixels and are scaled internally, so
changing ``scale`` trades speed for detail without retuning. Scores: ``m / (m + m_ref)`` where ``m`` is
the plant's mean greenness margin above the threshold and ``m_ref`` the mean margin of all vegetation
pixels in the frame (an average plant scores 0.5, a faint one near 0, a vivid one near 1).

**Why these defaults** (``bench/cwfid.py``, 40 CWFID images, mean vegetation IoU): the naive
``2G − R − B`` + Otsu scores 0.866; Otsu lands too high when vegetation covers ~10 % of the image and
misses leaf edges, while minimum-error thresholding fits the unequal class sizes and spreads (0.940);
a ~1 px blur and the speck filter add the rest (0.9415 at ``scale=0.5``, 0.9435 at 1.0). The chromatic
ExG amplifies noise on dark soil (0.81 with the same pipeline), so the un-normalised ``exg_rgb`` is the
default. These defaults were chosen on all 40 CWFID images; the evidence that they do not lean on them is
the split check: tuning blur, speck area and threshold method on half of the images gains ≤ 0.004 IoU on the
other half. Boxes, unlike masks, are placed at Otsu's level (``box_threshold``): on the randomised simulator
looks the minimum-error region's box reaches mean IoU 0.90 with its plant, the Otsu-level extent 0.95
(naive ExG + Otsu at full resolution: 0.956); on Skopje's true-RGB images Otsu's mask is also the closer one
(vegetation IoU 0.888 against 0.875), on CWFID's false-colour ones the minimum-error mask (0.94 against 0.88).
Merging is conservative (fragments at most a tenth of the plant,
touching or within 5 % of its size) because in dense weedy rows the nearest fragment is often another
plant.

**Touching plants** (``split_touching``, off by default): after merging, a blob made of round parts joined
by narrow necks can be split into one plant per part (:mod:`rowsight.vision.instances`: distance
transform, peaks, marker-controlled watershed, neck test). Its parameters were tuned on CWFID split A
only (neck ratio 0.3, minimum depth 1.0 × the frame's reference depth, peak distance 1.0 ×; grid over
neck 0.2–0.7, depth 0.6–1.5, distance 0.5–3). Plant F1 at box IoU 0.5 on the held-out split B: 0.469
against 0.460 without the split (precision 0.446 / 0.449, recall 0.494 / 0.472: 4 more plants found, 6
more false boxes); tuned on B instead (depth 0.8), split A gains 0.469 against 0.466. The gains are a
handful of plants of ~170 per half; CWFID's leafy weeds and feathery carrots fall apart into leaves as
soon as the limits are loosened (F1 0.21 on all 40 images at neck 0.7, depth 0.4); and on the seeded
simulator runs of ``tests/golden`` the split adds an identity switch and a double spray
(``lettucetrack``, ``stop-and-go/seed2/look32``) while the scores rise a little. So it stays off.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from rowsight.core.boxes import touches_border
from rowsight.core.config import bounded, check_fields
from rowsight.core.detections import Detections
from rowsight.core.errors import ConfigError, InputError
from rowsight.core.frame import Frame
from rowsight.detect.base import DETECTORS
from rowsight.vision.fragments import MergeParams, box_gaps, merge_fragments
from rowsight.vision.indices import check_image, index_spec, index_u8
from rowsight.vision.instances import component_depths, distance_to_soil, instance_parents, split_touching
from rowsight.vision.morphology import (
    Components,
    close_mask,
    connected_components,
    open_mask,
    remove_small_areas,
    scaled_diameter,
)
from rowsight.vision.stats import weighted_median
from rowsight.vision.threshold import (
    THRESHOLD_METHODS,
    Cubic,
    HsvRange,
    ThresholdMethod,
    apply_level,
    histogram_u8,
    hsv_mask,
    illuminance_hsv_range,
    min_error_from_histogram,
    otsu_from_histogram,
)

log = logging.getLogger(__name__)

Pair = tuple[float, float]
BoxThreshold = Literal["mask", "otsu"]


#: Largest morphology disk (full-resolution px): beyond it opening/closing cost minutes per frame.
MAX_KERNEL_PX = 255
#: Largest Gaussian sigma (full-resolution px) for the greenness blur.
MAX_BLUR_SIGMA_PX = 50.0


@dataclass(frozen=True)
class VegetationDetectorConfig:
    """Configuration of :class:`VegetationDetector` (fields mirror its constructor; see there).

    Every number is checked against the bounds declared here (:func:`rowsight.core.config.bounded`) when
    the config or the detector is built: sizes in full-resolution pixels, areas in px², all finite.
    """

    index: str = "exg_rgb"
    threshold_method: ThresholdMethod = "min_error"
    fixed_threshold: float | None = None
    index_floor: float | None = None
    blur_sigma_px: float = bounded(1.0, ge=0.0, le=MAX_BLUR_SIGMA_PX, unit="px")
    hsv_h_range: Pair = (0.14, 0.50)
    hsv_s_range: Pair = (0.30, 1.0)
    hsv_v_range: Pair = (0.25, 1.0)
    hsv_s_min_coeffs: Cubic = (0.30, 0.0, 0.0, 0.0)
    hsv_v_min_coeffs: Cubic = (0.25, 0.0, 0.0, 0.0)
    illuminance_lux: float | None = bounded(None, ge=0.0, le=500_000.0, unit="lux")
    speck_area_px: float = bounded(32.0, ge=0.0, le=1e9, unit="px²")
    open_kernel_px: int = bounded(3, ge=0, le=MAX_KERNEL_PX, unit="px")
    close_kernel_px: int = bounded(5, ge=0, le=MAX_KERNEL_PX, unit="px")
    min_area_px: float = bounded(64.0, ge=0.0, le=1e9, unit="px²")
    max_area_px: float | None = bounded(None, ge=0.0, le=1e12, unit="px²")
    merge_distance_frac: float = bounded(0.05, ge=0.0, le=10.0)
    merge_max_distance_px: float | None = bounded(None, ge=0.0, le=1e6, unit="px")
    merge_area_ratio: float = bounded(0.1, gt=0.0, le=1.0)
    split_touching: bool = False
    split_neck_ratio: float = bounded(0.3, ge=0.0, le=1.0)
    split_min_peak_frac: float = bounded(1.0, ge=0.0, le=10.0)
    split_min_peak_px: float = bounded(4.0, ge=0.0, le=1e4, unit="px")
    split_min_distance_frac: float = bounded(1.0, ge=0.0, le=100.0)
    scale: float = bounded(0.5, ge=0.01, le=1.0)
    box_threshold: BoxThreshold = "otsu"
    return_masks: bool = False

    def __post_init__(self) -> None:
        check_fields(self)


def _check_ranges(cfg: VegetationDetectorConfig, spec: Any) -> None:
    """The constructor's checks beyond the declared bounds: index-dependent ranges, names, relations.

    Raises:
        ConfigError: A value is out of range or an unknown name.
    """
    for name, value in (("fixed_threshold", cfg.fixed_threshold), ("index_floor", cfg.index_floor)):
        if value is not None and not (spec.lo <= value <= spec.hi):
            raise ConfigError(f"VegetationDetector.{name}: expected a value of the {cfg.index!r} index, in "
                              f"[{spec.lo:g}, {spec.hi:g}], got {value!r}")
    if not isinstance(cfg.threshold_method, str) or cfg.threshold_method not in THRESHOLD_METHODS:
        raise ConfigError(
            f"unknown threshold_method {cfg.threshold_method!r}; known: {', '.join(THRESHOLD_METHODS)}"
        )
    if not (0.0 < cfg.scale <= 1.0):
        raise ConfigError(f"scale must be in (0, 1], got {cfg.scale!r}")
    if cfg.blur_sigma_px < 0 or cfg.speck_area_px < 0 or cfg.min_area_px < 0:
        raise ConfigError("blur_sigma_px, speck_area_px and min_area_px must be >= 0")
    if cfg.max_area_px is not None and cfg.max_area_px < cfg.min_area_px:
        raise ConfigError(f"max_area_px ({cfg.max_area_px}) must be >= min_area_px ({cfg.min_area_px})")
    if cfg.open_kernel_px < 0 or cfg.close_kernel_px < 0:
        raise ConfigError("open_kernel_px and close_kernel_px must be >= 0")
    lux = cfg.illuminance_lux
    if lux is not None and not (math.isfinite(lux) and lux >= 0):
        raise ConfigError(f"illuminance_lux must be >= 0 or None, got {lux!r}")


def _scores(comps: Components, idx: NDArray[np.int64], groups: NDArray[np.int64], k: int, g: NDArray[np.uint8],
            veg: NDArray[np.bool_], level: float) -> NDArray[np.float64]:
    """``(k,)`` plant scores ``m / (m + m_ref)`` from the greenness *g* above *level* (see the module docstring)."""
    # mean greenness per plant, sampled on every other row and column (a statistic; 4× cheaper;
    # a plant with no sampled pixel scores 0)
    lab_sub = comps.labels[::2, ::2].ravel()
    lab_sum = np.bincount(lab_sub, weights=g[::2, ::2].ravel(), minlength=len(comps) + 1)[1:]
    lab_cnt = np.bincount(lab_sub, minlength=len(comps) + 1)[1:]
    cnt = np.bincount(groups, weights=lab_cnt[idx], minlength=k)
    g_mean = np.bincount(groups, weights=lab_sum[idx], minlength=k) / np.maximum(cnt, 1.0)
    ref = max(cv2.mean(g, mask=veg.view(np.uint8))[0] - level, 1.0)
    margin = np.where(cnt > 0, np.maximum(g_mean - level, 0.0), 0.0)
    return margin / (margin + ref)


def regroup(
    inst: Components, parents: NDArray[np.int64], old_groups: NDArray[np.int64], sel: NDArray[np.int64]
) -> NDArray[np.int64]:
    """Plant numbers ``0 … K−1`` of the instances *sel* of *inst* after a split.

    A plant is split when its largest component (its *anchor*) was: each part of the anchor becomes a
    plant, and the plant's other instances (merged fragments) join the anchor part nearest to them
    (smallest box gap, then centroid distance). Plants whose anchor was not split keep all their instances.

    Args:
        inst: The instances (:func:`rowsight.vision.instances.split_touching`).
        parents: ``(N,)`` component index of each selected instance.
        old_groups: ``(N,)`` plant number (from fragment merging, ``0 … K−1``) of each one's component.
        sel: ``(N,)`` indices of the selected instances in *inst*.

    Returns:
        ``(N,)`` int64 plant numbers, in order of the old plant numbers (a split plant's parts after the
        old plants, in part order).
    """
    comp_area = np.bincount(parents, weights=inst.areas_px[sel])
    order = np.lexsort((parents, -comp_area[parents], old_groups))  # by plant, largest component first
    plants, first = np.unique(old_groups[order], return_index=True)
    anchor = np.full(int(old_groups.max()) + 1, -1, dtype=np.int64)
    anchor[plants] = parents[order[first]]
    nparts = np.bincount(parents)
    new = old_groups.copy()
    nxt = len(anchor)
    for g in np.flatnonzero((anchor >= 0) & (nparts[np.maximum(anchor, 0)] >= 2)).tolist():
        members = np.flatnonzero(old_groups == g)
        parts = members[parents[members] == anchor[g]]
        new[parts[1:]] = np.arange(nxt, nxt + len(parts) - 1)
        nxt += len(parts) - 1
        others = members[parents[members] != anchor[g]]
        if len(others):
            gap = box_gaps(inst.xyxy[sel[others]], inst.xyxy[sel[parts]])
            d = inst.centroids[sel[others], None, :] - inst.centroids[None, sel[parts], :]
            cd = np.where(gap <= gap.min(axis=1, keepdims=True), np.hypot(d[..., 0], d[..., 1]), np.inf)
            new[others] = new[parts[np.argmin(cd, axis=1)]]
    _, dense = np.unique(new, return_inverse=True)
    return dense.astype(np.int64)


def is_grey(image: NDArray[np.uint8]) -> bool:
    """Whether a BGR image has no colour at all (B = G = R everywhere): a greyscale file or camera.

    A sample of every 8th row and column is compared first, so a colour image costs almost nothing.
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] < 3:
        return True
    sample = img[::8, ::8]
    if not (np.array_equal(sample[..., 0], sample[..., 1]) and np.array_equal(sample[..., 1], sample[..., 2])):
        return False
    return bool(np.array_equal(img[..., 0], img[..., 1]) and np.array_equal(img[..., 1], img[..., 2]))


@DETECTORS.register("vegetation", config=VegetationDetectorConfig)
class VegetationDetector:
    """Plants as green connected regions: vegetation index → threshold → morphology → merging.

    Args:
        index: Vegetation index name (:data:`rowsight.vision.indices.INDICES`: ``exg``, ``exg_rgb``,
            ``exgr``, ``cive``, ``ndi``, ``ndvi``). ``exg_rgb`` (``2G − R − B``) is robust on dark, noisy
            soil; the chromatic ``exg`` is brightness-invariant (helps under shadows, hurts on dark
            soil); ``ndvi`` needs ``frame.nir``.
        threshold_method: ``"min_error"`` (Kittler–Illingworth, default; suits a little vegetation on a
            lot of soil), ``"otsu"`` (tends to cut leaf edges when vegetation is sparse), ``"fixed"``
            (``fixed_threshold``) or ``"hsv"`` (paper 002's HSV box; the index is not used).
        fixed_threshold: Threshold in the index's own units for ``"fixed"`` (``None``: the index's
            default, e.g. 40 for ``exg_rgb``). Raising it keeps only greener pixels.
        index_floor: Limit on the soil side of an automatic threshold, in index units (``None``: the
            index's default, 20 for ``exg_rgb``): a pixel is vegetation only if it is at least this
            green (for CIVE, whose vegetation is low, only if below it). Raising it (towards
            vegetation) suppresses greenish soil but loses pale leaves; it is what keeps a frame
            without plants empty.
        blur_sigma_px: Gaussian sigma (full-resolution px) applied to the greenness (or, for ``"hsv"``,
            the image) before thresholding. About 1 px removes pixel noise; much more smears leaf edges
            into soil and lowers the automatic threshold; 0 disables it.
        hsv_h_range: ``(h_min, h_max)`` hue in ``[0, 1]`` (fraction of the circle; 0.333 = green). Wider
            keeps yellower / bluer greens. Fixed over illuminance, as in paper 002.
        hsv_s_range: ``(s_min, s_max)`` saturation in ``[0, 1]``; ``s_min`` is used when
            ``illuminance_lux`` is ``None``. Raising ``s_min`` drops greyish pixels (soil, glare).
        hsv_v_range: ``(v_min, v_max)`` value in ``[0, 1]``; ``v_min`` as above. Raising ``v_min`` drops
            dark pixels (shadows).
        hsv_s_min_coeffs: ``(c0, c1, c2, c3)``: minimum S as a cubic in illuminance (kilolux) when
            ``illuminance_lux`` is given (:func:`rowsight.vision.threshold.illuminance_cubic`).
        hsv_v_min_coeffs: The same for the minimum V.
        illuminance_lux: Scene illuminance in lux from a light meter, or ``None`` (not used).
        speck_area_px: Vegetation blobs under this many full-resolution px² are noise: removed from
            :meth:`segment`'s mask and ignored before merging. Raising it cleans more but loses seedlings.
        open_kernel_px: Opening disk diameter (full-res px; paper 002: 3). Larger removes thicker
            noise and thin leaves; 1 disables.
        close_kernel_px: Closing disk diameter (full-res px; paper 002: 10, which joins touching plants
            whenever the ground sampling distance is coarser than paper 002's). Larger joins leaves further
            apart into one region (and neighbouring plants); 1 disables. Fragments of one plant are joined
            by the merging step instead.
        min_area_px: Plants (after merging) under this many full-res px² are dropped. Raising it drops
            small weeds.
        max_area_px: Plants over this many full-res px² are dropped (``None``: no limit).
        merge_distance_frac: A fragment joins its nearest neighbour when their box gap is at most this
            fraction of the larger one's equivalent diameter (:mod:`rowsight.vision.fragments`). Raising
            it merges stray leaves from further away (and neighbouring plants); 0 disables merging.
        merge_max_distance_px: Cap on that gap in full-res px (``None``: no cap).
        merge_area_ratio: The smaller fragment may have at most this fraction of the larger one's area,
            in ``(0, 1]``. Lowering it keeps similar-sized neighbours apart.
        split_touching: After merging, split plants whose canopies touch (one connected region shaped like
            two or more discs joined by narrow necks) into one detection each
            (:func:`rowsight.vision.instances.split_touching`; see "Touching plants" below). Off by
            default (see there why).
        split_neck_ratio: In ``[0, 1]``: two parts are separate plants only where the region's width at
            the neck between them is at most this fraction of the thinner part's width (distance-transform
            saddle over peak, at working resolution). Lowering it splits only at narrower necks (0 never
            splits); raising it also cuts broad waists, lobed leaves and elongated plants. After the mask
            cleanup (blur, threshold, closing) two round plants that just touch measure about 0.3 and
            canopies that overlap by a few percent of their width 0.35–0.45, so the default 0.3 (tuned
            on CWFID split A) splits only plants that barely touch.
        split_min_peak_frac: A part needs an inscribed radius (depth) of at least this fraction of the
            frame's reference depth to become a plant of its own (default 1.0, tuned on CWFID split A: as
            deep as the plants holding half the frame's vegetation; an unequal pair then stays whole).
            Raising it keeps smaller plants leaning on bigger ones (and lobes) attached; lowering it splits
            off smaller ones (and, on leafy weeds, single leaves).
        split_min_peak_px: Absolute floor on that depth in full-resolution px (pixel noise, thin leaves).
            Raising it keeps small touching plants whole whatever the frame's reference.
        split_min_distance_frac: Two plant centres must be at least this many reference depths apart
            (Chebyshev distance; at least 1 working px). Raising it keeps close peaks as one plant;
            lowering it lets more peak pairs be tested for a neck (CWFID split A: 0.5–1.5 all alike).
        scale: Working resolution as a fraction of the frame's, in ``(0, 1]``. Lower is faster (about
            ``scale²``) and coarser; 0.5 loses almost no accuracy on 1 Mpx images.
        box_threshold: Which pixels of a plant span its box. ``"mask"``: every pixel of its region.
            ``"otsu"`` (default): only those greener than Otsu's level of the frame (when that is above
            the mask's level) — the region is found with the sensitive mask threshold, but its box leaves
            out the pale halo of mixed leaf-edge and shadow pixels that threshold admits (tighter boxes;
            the region, its area and its mask are unchanged). A region with no such pixel keeps its box.
        return_masks: Attach ``(N, H, W)`` instance masks (full resolution) to the detections.

    **Touching plants** (``split_touching``): the split runs on the cleaned working-resolution mask after
    fragment merging. Sizes are relative to the frame's *reference depth*: the area-weighted median, over
    the merged plants, of each plant's largest inscribed radius (its distance-transform peak) — the depth
    of the plants holding half the vegetation area. Depth, unlike area, is not inflated when plants
    touch, and a relative size follows the crop as it grows and needs no camera (the detector has none).
    A plant whose largest region splits becomes one plant per part; its other merged fragments join the
    part nearest to them (box gap, then centroid distance). At ``scale < 1`` the full-resolution box
    refinement may move a part's edge at the cut by up to ``ceil(1 / scale) + 1`` px into its neighbour.
    Off by default: see the module docstring for the measurement.

    Raises:
        ConfigError: A parameter is out of range or an unknown name (index, threshold method).
    """

    def __init__(
        self,
        index: str = "exg_rgb",
        threshold_method: ThresholdMethod = "min_error",
        fixed_threshold: float | None = None,
        index_floor: float | None = None,
        blur_sigma_px: float = 1.0,
        hsv_h_range: Pair = (0.14, 0.50),
        hsv_s_range: Pair = (0.30, 1.0),
        hsv_v_range: Pair = (0.25, 1.0),
        hsv_s_min_coeffs: Cubic = (0.30, 0.0, 0.0, 0.0),
        hsv_v_min_coeffs: Cubic = (0.25, 0.0, 0.0, 0.0),
        illuminance_lux: float | None = None,
        speck_area_px: float = 32.0,
        open_kernel_px: int = 3,
        close_kernel_px: int = 5,
        min_area_px: float = 64.0,
        max_area_px: float | None = None,
        merge_distance_frac: float = 0.05,
        merge_max_distance_px: float | None = None,
        merge_area_ratio: float = 0.1,
        split_touching: bool = False,
        split_neck_ratio: float = 0.3,
        split_min_peak_frac: float = 1.0,
        split_min_peak_px: float = 4.0,
        split_min_distance_frac: float = 1.0,
        scale: float = 0.5,
        box_threshold: BoxThreshold = "otsu",
        return_masks: bool = False,
    ) -> None:
        self.spec = index_spec(index)
        # the declared bounds (finite numbers, kernel and blur sizes that cannot hang a frame)
        cfg = VegetationDetectorConfig(
            index, threshold_method, fixed_threshold, index_floor, blur_sigma_px, hsv_h_range, hsv_s_range,
            hsv_v_range, hsv_s_min_coeffs, hsv_v_min_coeffs, illuminance_lux, speck_area_px, open_kernel_px,
            close_kernel_px, min_area_px, max_area_px, merge_distance_frac, merge_max_distance_px,
            merge_area_ratio, split_touching, split_neck_ratio, split_min_peak_frac, split_min_peak_px,
            split_min_distance_frac, scale, box_threshold, return_masks,
        )
        _check_ranges(cfg, self.spec)
        try:
            self.hsv_base = HsvRange(*hsv_h_range, *hsv_s_range, *hsv_v_range)
            self.hsv_range = illuminance_hsv_range(
                illuminance_lux, self.hsv_base, hsv_s_min_coeffs, hsv_v_min_coeffs
            )
            self.merge = MergeParams(
                merge_distance_frac,
                None if merge_max_distance_px is None else merge_max_distance_px * scale,
                merge_area_ratio,
            )
        except (InputError, TypeError) as exc:
            raise ConfigError(f"VegetationDetector: {exc}") from None
        self.index = index
        self.threshold_method: ThresholdMethod = threshold_method
        self.fixed_threshold = self.spec.default_fixed if fixed_threshold is None else float(fixed_threshold)
        self.index_floor = self.spec.default_floor if index_floor is None else float(index_floor)
        self.blur_sigma_px = float(blur_sigma_px)
        self.illuminance_lux = illuminance_lux
        self.speck_area_px = float(speck_area_px)
        self.open_kernel_px = int(open_kernel_px)
        self.close_kernel_px = int(close_kernel_px)
        self.min_area_px = float(min_area_px)
        self.max_area_px = None if max_area_px is None else float(max_area_px)
        self.scale = float(scale)
        if box_threshold not in ("mask", "otsu"):
            raise ConfigError(f"box_threshold must be 'mask' or 'otsu', got {box_threshold!r}")
        self.box_threshold = box_threshold
        self.return_masks = bool(return_masks)
        self.split_touching = bool(split_touching)
        self.split_neck_ratio = float(split_neck_ratio)
        self.split_min_peak_frac = float(split_min_peak_frac)
        self.split_min_peak_px = float(split_min_peak_px)
        self.split_min_distance_frac = float(split_min_distance_frac)
        self._warned_grey = False

    # ------------------------------------------------------------------------------------ internals
    def _working(
        self, image_bgr: NDArray[np.uint8], nir: NDArray[np.generic] | None
    ) -> tuple[NDArray[np.uint8], NDArray[np.generic] | None]:
        check_image(image_bgr)
        if self.spec.needs_nir and self.threshold_method != "hsv" and nir is None:
            raise InputError(None, f"a NIR channel for the {self.index!r} index", "none")
        if nir is not None and np.asarray(nir).shape != image_bgr.shape[:2]:
            raise InputError(None, f"a NIR channel of shape {image_bgr.shape[:2]}", str(np.shape(nir)))
        if self.scale >= 1.0:
            return image_bgr, nir
        h, w = image_bgr.shape[:2]
        size = (max(1, round(w * self.scale)), max(1, round(h * self.scale)))
        small = cv2.resize(image_bgr, size, interpolation=cv2.INTER_AREA)
        if nir is not None and self.spec.needs_nir:
            n = np.asarray(nir)
            n = n.astype(np.float32) if n.dtype not in (np.uint8, np.uint16, np.float32) else n
            nir = cv2.resize(n, size, interpolation=cv2.INTER_AREA)
        return small, nir

    def _sigma(self) -> float:
        return self.blur_sigma_px * self.scale

    def _greenness(
        self, small: NDArray[np.uint8], nir: NDArray[np.generic] | None
    ) -> tuple[NDArray[np.uint8], float, NDArray[np.float64] | None]:
        """Smoothed greenness ``(h, w)`` uint8 at working resolution, its threshold level and its ``(256,)``
        histogram (``None`` when a fixed threshold needed none)."""
        g = index_u8(self.index, small, nir)
        if self._sigma() >= 0.3:
            g = cv2.GaussianBlur(g, (0, 0), self._sigma())
        hist = None
        if self.threshold_method == "fixed":
            level = float(self.spec.to_u8(self.fixed_threshold))
        else:
            hist = histogram_u8(g)
            floor = float(self.spec.to_u8(self.index_floor))
            auto = min_error_from_histogram(hist) if self.threshold_method == "min_error" \
                else otsu_from_histogram(hist)
            level = max(auto, floor)
        return g, level, hist

    def _hsv(self, small: NDArray[np.uint8]) -> NDArray[np.bool_]:
        if self._sigma() >= 0.3:
            small = cv2.GaussianBlur(small, (0, 0), self._sigma())
        return hsv_mask(small, self.hsv_range)

    def _empty(self, h: int, w: int) -> Detections:
        return Detections.empty((h, w) if self.return_masks else None).with_data(
            clipped=np.zeros(0, dtype=bool), fragments=np.zeros(0, dtype=np.int64)
        )

    # ------------------------------------------------------------------------------------ public
    def segment(
        self, image_bgr: NDArray[np.uint8], nir: NDArray[np.generic] | None = None
    ) -> NDArray[np.bool_]:
        """Semantic vegetation mask: every vegetation pixel of the image.

        Args:
            image_bgr: ``(H, W, 3)`` uint8 BGR image (not modified).
            nir: Optional ``(H, W)`` NIR channel (needed by the ``ndvi`` index).

        Returns:
            ``(H, W)`` bool, True = vegetation, at the image's full resolution.

        Raises:
            InputError: Not a BGR uint8 image, or a missing/mis-shaped NIR channel.
        """
        small, nir_s = self._working(image_bgr, nir)
        h, w = image_bgr.shape[:2]
        if self.threshold_method == "hsv":
            m = self._hsv(small)
            if m.shape != (h, w):
                up = cv2.resize(m.view(np.uint8) * np.uint8(255), (w, h), interpolation=cv2.INTER_LINEAR)
                m = up > 127
        else:
            g, level, _ = self._greenness(small, nir_s)
            if g.shape != (h, w):
                g = cv2.resize(g, (w, h), interpolation=cv2.INTER_LINEAR)
            m = apply_level(g, level)
        return remove_small_areas(m, self.speck_area_px)

    def detect(self, frame: Frame) -> Detections:
        """One detection per plant.

        Args:
            frame: The frame (its image is not modified).

        Returns:
            ``Detections`` with full-resolution boxes (pixel edges, inside the image), scores in
            ``[0, 1]``, ``class_ids`` 0, areas in full-res px² (pixels of the cleaned plant region),
            instance masks when ``return_masks``, and ``data`` columns ``"clipped"`` (bool: the box
            touches the image border) and ``"fragments"`` (int: mask fragments merged into the plant).

        Raises:
            InputError: The index needs a NIR channel and the frame has none.
        """
        image = frame.image
        if not self._warned_grey and (self.threshold_method == "hsv" or not self.spec.needs_nir) and is_grey(image):
            self._warned_grey = True
            log.warning("%s: the image has no colour (B = G = R: a greyscale image or camera); the %s "
                        "finds no vegetation in it (further grey frames are not reported)", frame.name or "frame",
                        "HSV threshold" if self.threshold_method == "hsv" else f"{self.index!r} index")
        small, nir_s = self._working(image, frame.nir)
        if self.threshold_method == "hsv":
            veg = self._hsv(small)
            g = index_u8("exg_rgb", small)
            level = float(index_spec("exg_rgb").to_u8(0.0))
            hist = None
        else:
            g, level, hist = self._greenness(small, nir_s)
            veg = apply_level(g, level)
        hi_level = None
        if self.box_threshold == "otsu":  # boxes and refinement; the mask level's histogram when there is one
            hi_level = otsu_from_histogram(histogram_u8(g) if hist is None else hist)
        det = self._plants(veg, g, level, image.shape[:2], hi_level)
        if hi_level is not None and hi_level > level and self.scale < 1.0 and len(det) \
                and self.spec.bgr_weights is not None:
            det = self._refine_full_res(det, image, hi_level)
        return det

    def _refine_full_res(self, det: Detections, image: NDArray[np.uint8], hi_level: float) -> Detections:
        """Box edges placed at full resolution: within a working-resolution pixel of each box edge, the extent
        of the pixels greener than *hi_level* (the working resolution quantises boxes by ``1 / scale`` px)."""
        h, w = image.shape[:2]
        pad = math.ceil(1.0 / self.scale) + 1
        boxes = det.xyxy.copy()
        for k, (x0, y0, x1, y1) in enumerate(det.xyxy.tolist()):
            c0, r0 = max(int(x0) - pad, 0), max(int(y0) - pad, 0)
            c1, r1 = min(math.ceil(x1) + pad, w), min(math.ceil(y1) + pad, h)
            crop = index_u8(self.index, image[r0:r1, c0:c1])
            if self.blur_sigma_px >= 0.3:
                crop = cv2.GaussianBlur(crop, (3, 3), 0)  # pixel noise only (a full sigma costs 2× the crop)
            _, hi = cv2.threshold(crop, math.floor(hi_level), 255, cv2.THRESH_BINARY)
            bx, by, bw, bh = cv2.boundingRect(hi)
            if bw == 0 or bh == 0:
                continue
            nb = (c0 + bx, r0 + by, c0 + bx + bw, r0 + by + bh)
            # only the edges move (by at most the padding): a neighbour's leaves in the margin cannot grow it
            boxes[k] = np.clip(nb, [x0 - pad, y0 - pad, x0, y0], [x1, y1, x1 + pad, y1 + pad])
        boxes[:, [0, 2]] = np.clip(boxes[:, [0, 2]], 0, w)
        boxes[:, [1, 3]] = np.clip(boxes[:, [1, 3]], 0, h)
        return Detections(boxes, det.scores, det.class_ids, det.masks, det.centroids, det.areas,
                          {**det.data, "clipped": touches_border(boxes, w, h)})

    def detect_mask(self, vegetation: NDArray[np.generic]) -> Detections:
        """Plants of a given full-resolution vegetation mask (e.g. from another segmenter).

        Runs the same cleanup, merging and area limits as :meth:`detect` at ``scale``. Without colour
        the scores are all 1.0.

        Args:
            vegetation: ``(H, W)`` bool mask, True = vegetation.
        """
        m = np.asarray(vegetation)
        if m.ndim != 2:
            raise InputError(None, "an (H, W) vegetation mask", f"shape {m.shape}")
        h, w = m.shape
        veg = m.astype(bool)
        if self.scale < 1.0:
            size = (max(1, round(w * self.scale)), max(1, round(h * self.scale)))
            veg = cv2.resize(veg.view(np.uint8) * np.uint8(255), size, interpolation=cv2.INTER_AREA) > 127
        return self._plants(veg, None, 0.0, (h, w))

    def _box_extents(self, comps: Any, idx: NDArray[np.int64], g: NDArray[np.uint8] | None,
                     level: float, hi_level: float | None) -> NDArray[np.float64]:
        """``(len(idx), 4)`` working-resolution boxes of components *idx*: their full extent, or (``box_threshold
        "otsu"``, *hi_level* Otsu's level of *g*) the extent of their pixels above *hi_level*."""
        cb = comps.xyxy[idx]
        if hi_level is None or g is None or hi_level <= level:
            return cb
        core = np.where(apply_level(g, hi_level), comps.labels, 0)
        slices = ndimage.find_objects(core, max_label=len(comps))
        out = cb.copy()
        for k, j in enumerate(idx.tolist()):
            sl = slices[j]
            if sl is not None:
                out[k] = (sl[1].start, sl[0].start, sl[1].stop, sl[0].stop)
        return out

    def _split(
        self, m: NDArray[np.bool_], comps: Components, idx: NDArray[np.int64], groups: NDArray[np.int64]
    ) -> tuple[Components, NDArray[np.int64], NDArray[np.int64]]:
        """Touching plants split (``split_touching``): the instances of cleaned mask *m*, the indices of those
        kept (from the kept components *idx*) and their plant numbers (from the merge's *groups*)."""
        dist = distance_to_soil(m)
        depth = np.zeros(int(groups.max()) + 1)
        np.maximum.at(depth, groups, component_depths(dist, comps)[idx])
        ref = weighted_median(depth, np.bincount(groups, weights=comps.areas_px[idx], minlength=len(depth)))
        inst = split_touching(
            m,
            min_distance_px=max(1.0, self.split_min_distance_frac * ref),
            min_peak_px=max(self.split_min_peak_px * self.scale, self.split_min_peak_frac * ref),
            neck_ratio=self.split_neck_ratio,
            components=comps,
            distance=dist,
        )
        if len(inst) == len(comps):
            return comps, idx, groups
        parent = instance_parents(inst, comps)
        group_of = np.full(len(comps), -1, dtype=np.int64)
        group_of[idx] = groups
        new_idx = np.flatnonzero(group_of[parent] >= 0)
        return inst, new_idx, regroup(inst, parent[new_idx], group_of[parent[new_idx]], new_idx)

    def _plants(
        self,
        veg: NDArray[np.bool_],
        g: NDArray[np.uint8] | None,
        level: float,
        full_hw: tuple[int, ...],
        hi_level: float | None = None,
    ) -> Detections:
        """Detections from a working-resolution vegetation mask (and its greenness, for scores; with
        *hi_level*, Otsu's level of the greenness, boxes are the extent of the pixels above it)."""
        h, w = int(full_hw[0]), int(full_hw[1])
        hs, ws = veg.shape
        if not veg.any():
            return self._empty(h, w)
        s = self.scale
        m = open_mask(veg, scaled_diameter(self.open_kernel_px, s))
        m = close_mask(m, scaled_diameter(self.close_kernel_px, s))
        comps = connected_components(m)
        keep = comps.areas_px >= self.speck_area_px * s * s
        if not keep.any():
            return self._empty(h, w)
        idx = np.flatnonzero(keep)
        groups = merge_fragments(comps.xyxy[idx], comps.areas_px[idx], self.merge)
        if self.split_touching:
            comps, idx, groups = self._split(m, comps, idx, groups)
        k = int(groups.max()) + 1
        area_s = np.bincount(groups, weights=comps.areas_px[idx], minlength=k)
        scores = np.ones(k) if g is None else _scores(comps, idx, groups, k, g, veg, level)
        # boxes and centroids back to full resolution
        sx, sy = w / ws, h / hs
        boxes = np.empty((k, 4))
        boxes[:, :2] = np.inf
        boxes[:, 2:] = -np.inf
        cb = self._box_extents(comps, idx, g, level, hi_level)
        for j, red in ((0, np.minimum), (1, np.minimum), (2, np.maximum), (3, np.maximum)):
            red.at(boxes[:, j], groups, cb[:, j])
        boxes[:, [0, 2]] = np.clip(boxes[:, [0, 2]] * sx, 0, w)
        boxes[:, [1, 3]] = np.clip(boxes[:, [1, 3]] * sy, 0, h)
        cw = comps.centroids[idx] * comps.areas_px[idx, None]
        cent_s = np.column_stack(
            [np.bincount(groups, weights=cw[:, j], minlength=k) for j in (0, 1)]
        ) / np.maximum(area_s, 1.0)[:, None]
        cents = np.column_stack([(cent_s[:, 0] + 0.5) * sx - 0.5, (cent_s[:, 1] + 0.5) * sy - 0.5])
        areas = area_s * sx * sy
        nfrag = np.bincount(groups, minlength=k)
        ok = areas >= self.min_area_px
        if self.max_area_px is not None:
            ok &= areas <= self.max_area_px
        if not ok.any():
            return self._empty(h, w)
        sel = np.flatnonzero(ok)
        masks = None
        if self.return_masks:
            remap = np.full(k, -1, dtype=np.int32)
            remap[sel] = np.arange(len(sel), dtype=np.int32)
            lut = np.zeros(len(comps) + 1, dtype=np.int32)  # label → plant number (1…), 0 = none
            lut[idx + 1] = remap[groups] + 1
            plant_map = lut[comps.labels]
            if plant_map.shape != (h, w):
                plant_map = cv2.resize(plant_map, (w, h), interpolation=cv2.INTER_NEAREST)
            masks = plant_map[None, :, :] == np.arange(1, len(sel) + 1, dtype=np.int32)[:, None, None]
        xyxy = boxes[sel]
        return Detections(
            xyxy,
            scores=scores[sel],
            class_ids=np.zeros(len(sel), dtype=np.int64),
            masks=masks,
            centroids=cents[sel],
            areas=areas[sel],
            data={
                "clipped": touches_border(xyxy, w, h),
                "fragments": nfrag[sel].astype(np.int64),
            },
        )
