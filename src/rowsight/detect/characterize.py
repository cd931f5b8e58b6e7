"""``PlantCharacterizer``: each crop plant seen by a tilted RGB(-D, -NIR) camera characterised in the robot frame.

Paper 001 detects cabbage, red cabbage, small cabbage and small red cabbage ("small": canopy diameter below
25 cm) and sends each plant's radius ``R`` and centre ``(X, Y)`` to the arm. Here that is classical vision,
vectorised, with the geometry done through the camera model (never in pixels):

1. **Vegetation mask** at full resolution. With registered red and NIR bands: NDVI above Otsu's level,
   clamped to ``ndvi_level_range`` (:func:`rowsight.vision.ndvi.ndvi_vegetation`) — green and red leaves alike.
   A hysteresis keeps the pixels above ``ndvi_low_level`` connected to those above that level (the paler
   leaf tips of a nitrogen-deficient plant, whose NDVI falls near Otsu's level). Without them: the chroma
   distance from the soil's colour cluster in CIELAB ``(a*, b*)`` (:mod:`rowsight.vision.chroma`), which sees
   red/purple leaves that excess-green misses.
2. **Instances** at a working resolution (``work_scale``, default ½): the mask is reduced (area), opened and
   closed, small holes filled, and touching plants are split at the necks of the distance transform
   (:func:`rowsight.vision.instances.split_touching`; the least centre spacing and peak depth are set in metres
   through the ground sampling distance at the far image edge).
   *With depth* (``topview_cell_m`` > 0) the split is done in a metric top view instead
   (:mod:`rowsight.vision.topview`): every working mask pixel is back-projected with its depth to its ground
   ``(x, y)``, the occupied ``topview_cell_m`` cells are closed (``topview_close_m``), opened at ``core_open_m``
   (thin weed leaves go) and split at their necks; each pixel takes its cell's plant, keeps only its label's
   largest image part, and pixels left without one join a neighbour (``topview_fill_steps``). A plant hidden
   in part behind a taller one is then its own instance, which the image split could not see. Canopies that
   overlap so far that the top view has no neck are split again at the necks of their *cores*, the canopy
   above ``topview_core_height_m`` over the soil plane fitted to the depth (``topview_height_neck_ratio``).
3. **Outline at full resolution**, for every plant at once (:mod:`rowsight.detect.characterize_frame`): the
   working labels are grown by the reach of the core opening over unlabelled pixels, carried up (nearest) and
   kept on the full-resolution mask; the pixels of a label with a 4-neighbour of another value are its outline
   (the leaf tips' candidates). All plants' outline pixels are processed in one vectorised pass.
4. **Geometry** (robot frame). *With depth*: each outline ray is cut by the horizontal plane at the mean height
   of the plant's interior pixels (≥ 2 px inside its edge) around it, from a half-resolution height image (an
   edge pixel's own depth may be the soil's behind the leaf), lowered by ``tip_drop`` of its height above the
   soil (leaf tips bend down below the surface seen next to them). *Without depth*: the outline rays are
   intersected with a horizontal plane at ``edge_height_ratio · R`` above the soil — the explicit assumption
   that the outline's leaf tips stand at that fraction of the canopy radius; its 1-sigma
   ``edge_height_ratio_sd`` is propagated into ``radius_sd_m`` and ``centre_sd_m``.
   The **centre** is a robust circle fit (:func:`rowsight.vision.circles.fit_circles`, batched over plants) to
   the farthest outline point in each of ``angular_bins`` sectors, refitted without the sectors beyond
   ``max_tip_ratio`` times the median tip distance (a neighbour's leaf or a weed given to the plant) and
   without the *occluded* ones (below). The **radius** is ``radius_weights · (r_max, feret/2, q90)`` (each plus
   ``edge_offset_px`` of the local pixel footprint): the farthest clear tip from the centre, half the largest
   tip-to-tip distance and the 90th percentile of the sector tips. The max alone inherits the centre's error
   (the stem is not visible; a rosette's silhouette centre is off it by ~6 mm in simulation); the blend, fitted
   by least absolute deviations on simulator tuning seeds 100–109, halves that sensitivity.
   **Occlusion**: an outline pixel is occluded when vegetation of another instance nearer the camera by more
   than ``occ_depth_m`` (any other plant without depth) or the image border lies within ``occ_reach_px``
   outside it; its share of the sectors is the data column ``"occluded_fraction"``, it inflates
   ``radius_sd_m`` by ``occ_sd · f · R`` (so a merge across views trusts the clear views) and, with
   ``occ_gain`` > 0, scales R by ``1 + occ_gain · f`` (0 by default: on the simulator the flagged share is
   small and the gain did not help).
5. **Class**: crops are the instances with ``R >= min_crop_radius_m`` (weeds and fragments are smaller and
   are reported in :attr:`CharacterizationResult.rejected`, never as crops); species by the mean leaf colour's
   projection on the green → purple axis of ``(a*, b*)`` (``s = (a* − b*)/√2``; red cabbage above
   ``species_threshold``, confidence a logistic of the margin); size "small" when ``2R < SMALL_DIAMETER_M``.
6. **NDVI** mean and 10th percentile per plant over its (eroded) mask when the bands are given.

Plants cut by the image border are left out by default (``drop_border_plants``): their radius and centre
would be biased; the robot sees them whole in another frame.

``Plants.data`` columns: ``"radius_m"``, ``"radius_sd_m"``, ``"centre_sd_m"`` (1-sigma, metres, per axis),
``"ndvi_mean"``, ``"ndvi_p10"`` (NaN without bands), ``"species_confidence"``, ``"size_confidence"``,
``"p_red"`` (P(red cabbage)), ``"label"`` (the plant's value in :attr:`CharacterizationResult.labels`),
``"depth_used"`` (bool), ``"occluded_fraction"`` (share of the outline's sectors seen against a nearer plant).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.config import bounded, check_fields
from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.core.plants import Plants
from rowsight.detect.characterize_border import TRIMMED_RADIUS_SD, touches_border_full, trim_border_appendages
from rowsight.detect.characterize_frame import (
    FrameGeometryParams,
    RayTable,
    frame_geometry,
    full_labels,
    soil_plane_fast,
)
from rowsight.detect.characterize_geometry import OutlineGeometry
from rowsight.detect.characterize_labels import inner_labels, lab_means, label_boxes, label_means
from rowsight.detect.radius_model import RADIUS_FEATURES, RadiusModel
from rowsight.vision.chroma import chroma_vegetation, lab_ab, soil_chroma
from rowsight.vision.instances import split_touching
from rowsight.vision.morphology import close_mask, fill_small_holes, open_mask
from rowsight.vision.ndvi import label_stats, ndvi_image, ndvi_vegetation
from rowsight.vision.topview import largest_part_per_label, topview_instances

#: Marks an instance cut by the image border whose geometry was not computed.
_CUT = object()

#: The paper's four classes, ids 0..3 in this order.
CLASS_NAMES: tuple[str, ...] = ("cabbage", "red_cabbage", "small_cabbage", "small_red_cabbage")
#: A plant is "small" when its canopy diameter is below this, metres (paper 001: 25 cm).
SMALL_DIAMETER_M = 0.25


@dataclass(frozen=True)
class CharacterizerConfig:
    """Configuration of :class:`PlantCharacterizer` (see the module docstring for each step).

    Attributes:
        work_scale: Working resolution of the instance step (fraction of the full image). Lower is faster
            and merges close plants sooner; the outline is always refined at full resolution.
        ndvi_level_range: Clamp of the NDVI threshold ``(lo, hi)``.
        ndvi_low_level: Hysteresis: NDVI above this is vegetation where it is connected to pixels above the
            (Otsu) level — the paler leaf tips of a nitrogen-deficient plant (1: off, a plain threshold).
        chroma_k: RGB mask: distance from the soil chroma in soil spreads.
        chroma_min_distance: RGB mask: least distance from the soil chroma, Lab units.
        open_px, close_px: Opening and closing disk diameters at the working resolution, pixels.
        core_open_m: Diameter of a second opening (metres, at the far edge's pixel size) that strips thin
            leaves of weeds touching a crop from its instance; the full-resolution mask is then kept only within
            half of it (plus one pixel) of the opened instance, so broad cabbage leaf tips stay whole.
        max_hole_m2: Holes of the mask up to this ground area are filled, m².
        depth_edge_m: With depth: a jump of more than this between neighbouring working pixels is an occlusion
            edge (a plant seen in front of another); its far side is cut from the mask, so the two are two
            instances (0, the default, turns it off: at 4 cm it also cut overlapping leaves of one cabbage on
            simulator seed 100 and doubled the radius error; a plant-level depth split is unfinished).
        min_plant_spacing_m: Least distance between two plant centres when splitting touching canopies.
        neck_ratio: Neck test of :func:`~rowsight.vision.instances.split_touching`.
        min_crop_radius_m: Smaller instances are weeds or fragments, never crops.
        species_threshold: ``s = (a* − b*)/√2`` of the mean leaf colour above which a plant is red cabbage.
        species_scale: Logistic scale of the species confidence, Lab units.
        angular_bins: Sectors of the outline for the circle fit.
        edge_offset_px: Outward correction of the radius, in local pixel footprints.
        edge_height_ratio: Without depth: assumed height of the outline's leaf tips above the soil as a fraction
            of the canopy radius.
        edge_height_ratio_sd: Its 1-sigma uncertainty (propagated).
        topview_cell_m: With depth: cell of the top-view split, metres (0: split in the image as without depth).
        topview_close_m: Closing of the top-view occupancy (fills the sampling gaps of far pixels), metres.
        topview_fill_steps: 5x5 dilations that give unlabelled mask pixels (no depth) a neighbour's label.
        topview_height_neck_ratio: With depth: neck test of the second top-view split, on each plant's core
            (the canopy at least ``topview_core_height_m`` above the fitted soil; :mod:`rowsight.vision.topview`).
            Raising it splits overlapping canopies sooner and cuts partly hidden plants in two more often; 0 off.
            The defaults of the ``topview_*`` height split and ``border_margin_px`` were chosen on simulator
            tuning seeds 100–111 (class accuracy, worst seed, 0.943 → 0.967; radius error, worst seed, 1.38 →
            1.42 %): most plants missed were a big plant merged with a small or cut neighbour, and plants
            within 2–4 px of the image border (complete, but cut by a 1-px working-resolution margin).
        topview_core_height_m: Least canopy height of the core, metres.
        topview_core_min_peak_m: Least inscribed radius of a core's seed, metres (higher keeps partly hidden
            plants, whose visible core is thin and lobed, whole).
        topview_height_sigma_m: Smoothing of the canopy height model, metres.
        topview_peak_window_m: Half-width of the window a top-view seed must be the deepest of, metres (0: the
            plant spacing). Smaller keeps the seed of a small plant beside a big one.
        topview_border_unknown: Beyond the image border the top view is unknown, not soil: a plant cut by the
            border keeps a seed as deep as its visible width and splits from a whole neighbour at their neck
            (the joined instance would touch the border and be dropped with the neighbour).
        max_tip_ratio: Outline sectors beyond this times the median tip distance are not the plant's (0: off).
        drop_border_plants: Leave out plants whose mask touches the image border.
        border_at_full_resolution: Whether a plant touches the border is decided on its full-resolution pixels
            (the vegetation mask under its label), not on its working-resolution box: a plant 1 px from the
            border is whole, though its working pixels (2 px wide at ``work_scale`` ½) reach the edge.
        border_margin_px: Width of that border at the working resolution, pixels (0: the outermost pixel, at
            full resolution with ``border_at_full_resolution``, else the outermost working pixel, i.e. the
            image's outer 1-2 px). ``topview_border_unknown`` and ``border_at_full_resolution`` were chosen on
            tuning seeds 100–111 (class accuracy, worst seed, 0.967 → 0.982; radius error unchanged, 1.42 →
            1.43 %) and checked on seeds 112–119 (worst 0.960 either way, pooled 0.983 → 0.991): most misses
            left were a whole plant joined to a neighbour cut by the border, and plants 1 px from it.
        border_trim: With ``border_at_full_resolution``: a plant that reaches the border only through a thin
            appendage (a cut neighbour's leaf tip too thin to be split off) has the appendage cut and is whole
            (:mod:`rowsight.detect.characterize_border`); off, the joined instance is dropped as cut.
        occ_reach_px: Occlusion test: how far outside an outline pixel to look for a nearer plant, full pixels.
        occ_depth_m: Occlusion test: how much nearer (z-depth) that vegetation must be, metres.
        occ_gain: Radius scale ``1 + occ_gain · f`` for an occluded share ``f`` (0: off).
        occ_sd: Added radius 1-sigma ``occ_sd · f · R`` (not calibrated; 0: off).
        min_clear_share: The centre is refitted to the clear sectors only when at least this share is clear.
        centre_passes: Sector-binning passes around the provisional centre before the final fits.
        radius_weights: Weights of (farthest clear tip, half the largest tip-to-tip distance, 90th percentile of
            the sector tips) in R; fitted by least absolute deviations on simulator tuning seeds 100–109 with
            the default ``tip_drop`` (sum ≈ 1.04).
        tip_drop: With depth: the outline rays are cut at ``z_local − tip_drop · (z_local − z_soil)`` instead of
            the local leaf height ``z_local`` seen just inside the outline — the leaf tips bend down below the
            leaf surface next to them (0: at the local height; 0.25 fitted on simulator tuning seeds 100–109,
            where it cut the radius error from 1.45 % to 1.2 % and the centre error by a third).
        radius_sd_scale, radius_sd_floor_m: Calibration of ``radius_sd_m``: the propagated 1-sigma ``s`` is
            reported as ``radius_sd_scale · √(s² + radius_sd_floor_m²)``; fitted on simulator tuning seeds
            100–109 so that 95 % of the radius errors (~97 % there) fall within 2 sigma (the propagated terms
            alone covered ~89 % before ``tip_drop``: the errors are heavy-tailed — weeds attached to a leaf,
            merged neighbours).
        radius_model: The learned radius correction (:mod:`rowsight.detect.radius_model`) of the plants measured
            with depth: ``"shipped"`` (the model in the package, trained by ``rowsight train radius`` on
            simulator seeds the benches never use), the path of one you trained, or ``"none"`` (the blend of
            ``radius_weights`` alone).
    """

    work_scale: float = bounded(0.5, gt=0.05, le=1.0)
    ndvi_level_range: tuple[float, float] = (0.25, 0.55)
    ndvi_low_level: float = bounded(0.25, ge=-1.0, le=1.0)
    chroma_k: float = bounded(4.0, gt=0.0, le=100.0)
    chroma_min_distance: float = bounded(9.0, ge=0.0, le=100.0)
    open_px: int = bounded(3, ge=0, le=63, unit="px")
    core_open_m: float = bounded(0.025, ge=0.0, le=0.5, unit="m")
    depth_edge_m: float = bounded(0.0, ge=0.0, le=5.0, unit="m")
    close_px: int = bounded(5, ge=0, le=63, unit="px")
    max_hole_m2: float = bounded(0.0025, ge=0.0, le=1.0, unit="m2")
    min_plant_spacing_m: float = bounded(0.15, gt=0.0, le=5.0, unit="m")
    neck_ratio: float = bounded(0.8, ge=0.0, le=1.0)
    min_crop_radius_m: float = bounded(0.045, ge=0.0, le=2.0, unit="m")
    species_threshold: float = bounded(0.0, ge=-100.0, le=100.0)
    species_scale: float = bounded(4.0, gt=0.0, le=100.0)
    angular_bins: int = bounded(72, ge=8, le=720)
    max_tip_ratio: float = bounded(1.25, ge=0.0, le=10.0)
    edge_offset_px: float = bounded(0.5, ge=0.0, le=3.0, unit="px")
    edge_height_ratio: float = bounded(0.15, ge=0.0, le=3.0)
    edge_height_ratio_sd: float = bounded(0.1, ge=0.0, le=3.0)
    topview_cell_m: float = bounded(0.01, ge=0.0, le=0.1, unit="m")
    topview_close_m: float = bounded(0.015, ge=0.0, le=0.2, unit="m")
    topview_fill_steps: int = bounded(2, ge=0, le=20)
    topview_height_neck_ratio: float = bounded(0.9, ge=0.0, le=1.0)
    topview_core_height_m: float = bounded(0.02, ge=0.0, le=2.0, unit="m")
    topview_height_sigma_m: float = bounded(0.01, ge=0.0, le=0.2, unit="m")
    topview_peak_window_m: float = bounded(0.03, ge=0.0, le=1.0, unit="m")
    topview_core_min_peak_m: float = bounded(0.045, ge=0.0, le=1.0, unit="m")
    topview_border_unknown: bool = True
    drop_border_plants: bool = True
    border_at_full_resolution: bool = True
    border_margin_px: int = bounded(0, ge=0, le=100, unit="px")
    border_trim: bool = True
    occ_reach_px: int = bounded(2, ge=1, le=10, unit="px")
    occ_depth_m: float = bounded(0.02, ge=0.0, le=5.0, unit="m")
    occ_gain: float = bounded(0.0, ge=0.0, le=5.0)
    occ_sd: float = bounded(0.5, ge=0.0, le=5.0)
    min_clear_share: float = bounded(0.5, ge=0.0, le=1.0)
    centre_passes: int = bounded(2, ge=1, le=5)
    radius_weights: tuple[float, float, float] = (0.188, 0.112, 0.736)
    tip_drop: float = bounded(0.25, ge=-1.0, le=1.0)
    radius_sd_scale: float = bounded(1.15, gt=0.0, le=10.0)
    radius_sd_floor_m: float = bounded(0.001, ge=0.0, le=0.1, unit="m")
    radius_model: str = "shipped"

    def __post_init__(self) -> None:
        check_fields(self)
        lo, hi = self.ndvi_level_range
        if not (-1.0 <= lo <= hi <= 1.0):
            raise InputError("CharacterizerConfig.ndvi_level_range", "-1 <= lo <= hi <= 1", repr(self.ndvi_level_range))


@dataclass(frozen=True, eq=False)
class CharacterizationResult:
    """Everything :meth:`PlantCharacterizer.characterize_full` computed.

    Attributes:
        plants: The crops, robot frame, ``class_names == CLASS_NAMES``.
        labels: ``(h, w)`` instance labels at the working resolution (0 = none, ``k`` = instance ``k``).
        mask: ``(H, W)`` bool full-resolution vegetation mask.
        rejected: ``{label: reason}`` of the instances that are not reported (weeds, border-cut plants).
        source: ``"ndvi"`` or ``"chroma"`` — which mask was used.
        timings_s: Seconds per step.
        radius_features: ``(N, F)`` float32 features of the learned radius correction of each plant
            (:data:`~rowsight.detect.radius_model.RADIUS_FEATURES`, before the correction; NaN where unknown).
    """

    plants: Plants
    labels: NDArray[np.integer]
    mask: NDArray[np.bool_]
    rejected: dict[int, str] = field(default_factory=dict)
    source: str = "chroma"
    timings_s: dict[str, float] = field(default_factory=dict)
    radius_features: NDArray[np.float32] = field(
        default_factory=lambda: np.zeros((0, len(RADIUS_FEATURES)), np.float32))


def _check_inputs(rgb: object, camera: object, bands: dict[str, object]) -> tuple[int, int]:
    if not (isinstance(rgb, np.ndarray) and rgb.dtype == np.uint8 and rgb.ndim == 3 and rgb.shape[2] == 3):
        raise InputError("characterize", "an (H, W, 3) uint8 RGB image",
                         f"{getattr(rgb, 'dtype', type(rgb).__name__)} {getattr(rgb, 'shape', '')}")
    if not isinstance(camera, Camera):
        raise InputError("characterize", "a Camera", type(camera).__name__)
    h, w = rgb.shape[:2]
    if camera.intrinsics.size != (w, h):
        raise InputError("characterize", f"an image of the camera's size {camera.intrinsics.size}", f"{w}x{h} px")
    for name, band in bands.items():
        if band is not None and np.shape(band) != (h, w):
            raise InputError("characterize", f"a {name} image of shape {(h, w)}", f"shape {np.shape(band)}")
    return h, w


class PlantCharacterizer:
    """Class, centre, canopy radius (with 1-sigma) and NDVI of each crop plant in one image (module docstring)."""

    def __init__(self, config: CharacterizerConfig | None = None) -> None:
        self.config = config if config is not None else CharacterizerConfig()
        self._rays: RayTable | None = None
        name = self.config.radius_model.strip()
        self.radius_model = (None if name.lower() in ("", "none") else
                             RadiusModel(None if name == "shipped" else Path(name)))

    def __repr__(self) -> str:
        return f"PlantCharacterizer({self.config!r})"

    def characterize(self, rgb: NDArray[np.uint8], camera: Camera, *, nir: NDArray[np.floating] | None = None,
                     red: NDArray[np.floating] | None = None, depth_m: NDArray[np.floating] | None = None) -> Plants:
        """The crops in *rgb* as :class:`~rowsight.core.plants.Plants` in the robot frame (see the module docstring).

        Args:
            rgb: ``(H, W, 3)`` uint8 RGB image of the camera's size.
            camera: The calibrated camera (``T_robot_camera``).
            nir: ``(H, W)`` NIR reflectance, pixel-registered, or ``None``.
            red: ``(H, W)`` red-band reflectance, or ``None`` (NDVI needs both).
            depth_m: ``(H, W)`` z-depth along the optical axis, metres, NaN = none; or ``None``.

        Raises:
            InputError: Wrong image types or sizes.
        """
        return self.characterize_full(rgb, camera, nir=nir, red=red, depth_m=depth_m).plants

    def characterize_full(self, rgb: NDArray[np.uint8], camera: Camera, *, nir: NDArray[np.floating] | None = None,
                          red: NDArray[np.floating] | None = None,
                          depth_m: NDArray[np.floating] | None = None) -> CharacterizationResult:
        """As :meth:`characterize`, with the labels, the mask, the rejected instances and timings."""
        cfg = self.config
        h, w = _check_inputs(rgb, camera, {"nir": nir, "red": red, "depth": depth_m})
        t = {"start": time.perf_counter()}
        ndvi = ndvi_image(nir, red) if nir is not None and red is not None else None
        work_hw = (max(round(h * cfg.work_scale), 1), max(round(w * cfg.work_scale), 1))
        rgb_w: NDArray[np.uint8] | None = None  # with NDVI: the colour is only needed at the plants' pixels
        if ndvi is not None:
            rgb_w = cv2.resize(rgb, work_hw[::-1], interpolation=cv2.INTER_AREA)
            mask, _ = ndvi_vegetation(ndvi, cfg.ndvi_level_range, step=4, low_level=cfg.ndvi_low_level)
            source = "ndvi"
        else:
            a, b = lab_ab(rgb)
            a_w = cv2.resize(a, work_hw[::-1], interpolation=cv2.INTER_AREA)
            b_w = cv2.resize(b, work_hw[::-1], interpolation=cv2.INTER_AREA)
            soil = soil_chroma(a_w, b_w, step=2)
            mask = chroma_vegetation(a, b, soil, k=cfg.chroma_k, min_distance=cfg.chroma_min_distance)
            source = "chroma"
        t["mask"] = time.perf_counter()
        depth = None if depth_m is None else np.asarray(depth_m, dtype=np.float32)
        soil_fit = soil_plane_fast(self._ray_table(camera), depth, mask) if depth is not None else None
        labels, n = self._instances(mask, camera, work_hw, depth, soil_fit)
        labels, border, trimmed = self._border(labels, n, mask)
        t["instances"] = time.perf_counter()
        geos, occluded = self._geometry(labels, n, mask, camera, depth, soil_fit, border, trimmed)
        t["geometry"] = time.perf_counter()
        inner = inner_labels(labels)
        if rgb_w is not None:
            colour_a, colour_b = lab_means(inner, n, rgb_w)
        else:
            colour_a, colour_b = label_means(inner, n, a_w, b_w)
        if ndvi is not None:
            hh, ww = labels.shape
            nd = cv2.resize(ndvi, (ww, hh), interpolation=cv2.INTER_NEAREST)
            stats = label_stats(nd[::2, ::2], inner[::2, ::2], n)  # every other working pixel: ample for a mean
            ndvi_mean, ndvi_p10 = stats.mean, stats.p10
        else:
            ndvi_mean = ndvi_p10 = np.full(n, np.nan)
        plants, rejected, feats = self._assemble(geos, occluded, colour_a, colour_b, ndvi_mean, ndvi_p10)
        t["classes"] = time.perf_counter()
        keys = list(t)
        timings = {k: t[k] - t[p] for p, k in itertools.pairwise(keys)}
        timings["total"] = t[keys[-1]] - t["start"]
        return CharacterizationResult(plants, labels, mask, rejected, source, timings, feats)

    # ------------------------------------------------------------------ steps
    def _ray_table(self, camera: Camera) -> RayTable:
        if self._rays is None or self._rays.camera is not camera:
            self._rays = RayTable(camera)
        return self._rays

    def _instances(self, mask: NDArray[np.bool_], camera: Camera, work_hw: tuple[int, int],
                   depth: NDArray[np.float32] | None = None, soil_fit: tuple[float, float, float] | None = None
                   ) -> tuple[NDArray[np.integer], int]:
        cfg = self.config
        hh, ww = work_hw
        m = cv2.resize(mask.view(np.uint8) * np.uint8(255), (ww, hh), interpolation=cv2.INTER_AREA) >= 128
        if cfg.open_px:
            m = open_mask(m, cfg.open_px)
        if cfg.close_px:
            m = close_mask(m, cfg.close_px)
        # metres per working pixel: at the far (top) edge for the spacing (the fewest pixels per metre there),
        # at the principal point for areas
        k = camera.intrinsics
        far = camera.pixel_to_ground([[k.cx_px, 0.0], [k.cx_px + 1.0, 0.0]])
        gsd_far = float(np.linalg.norm(far[1] - far[0])) if np.isfinite(far).all() else camera.metres_per_pixel()
        s = cfg.work_scale
        gsd_far_w, gsd_w = gsd_far / s, camera.metres_per_pixel() / s
        if cfg.max_hole_m2 > 0:
            m = fill_small_holes(m, cfg.max_hole_m2 / gsd_w ** 2)
        self._core_px = max(round(cfg.core_open_m / gsd_far_w), 0)
        if depth is not None and cfg.topview_cell_m > 0:
            labels, n = self._topview_labels(m, camera, depth, soil_fit)
            if n:
                return labels, n
        if self._core_px >= 2:
            m = open_mask(m, self._core_px)
        if depth is not None and cfg.depth_edge_m > 0:
            m &= ~_depth_edges(cv2.resize(depth, (ww, hh), interpolation=cv2.INTER_NEAREST), cfg.depth_edge_m)
        inst = split_touching(m, min_distance_px=cfg.min_plant_spacing_m / gsd_far_w,
                              min_peak_px=0.5 * cfg.min_crop_radius_m / gsd_far_w, neck_ratio=cfg.neck_ratio)
        labels = np.asarray(inst.labels)
        labels = labels.astype(np.uint16 if len(inst) < 65535 else np.int32)
        return labels, len(inst)

    def _topview_labels(self, m: NDArray[np.bool_], camera: Camera, depth: NDArray[np.float32],
                        soil_fit: tuple[float, float, float] | None = None) -> tuple[NDArray[np.uint16], int]:
        """Working-resolution labels of the mask *m* split in the metric top view (:mod:`rowsight.vision.topview`).

        The top view decides how many plants there are and where their cores are; which plant owns the pixels
        where two canopies overlap (a leaf of the front plant over the hidden near leaves of the one behind) is
        decided in the image: a watershed from the cores over the depth gradient, whose ridges are the occlusion
        edges.
        """
        cfg = self.config
        li = np.flatnonzero(m)
        plane = soil_fit if cfg.topview_height_neck_ratio > 0 else None  # heights only for the core split
        xyz = self._ray_table(camera).xyz_at(depth, m.shape, li, dims=2 if plane is None else 3)
        height = None
        if plane is not None:
            a, b, c = plane
            height = xyz[:, 2] - (a * xyz[:, 0] + b * xyz[:, 1] + c)
        tv = topview_instances(xyz[:, :2], cell_m=cfg.topview_cell_m, close_m=cfg.topview_close_m,
                               open_m=cfg.core_open_m, min_spacing_m=cfg.min_plant_spacing_m,
                               min_peak_m=0.5 * cfg.min_crop_radius_m, neck_ratio=cfg.neck_ratio,
                               height_m=height, height_neck_ratio=cfg.topview_height_neck_ratio,
                               core_height_m=cfg.topview_core_height_m,
                               height_sigma_m=cfg.topview_height_sigma_m,
                               peak_window_m=cfg.topview_peak_window_m or None,
                               core_min_peak_m=cfg.topview_core_min_peak_m,
                               view_xy_m=self._ray_table(camera).view_boundary_xy(depth, m.shape, soil_fit)
                               if cfg.topview_border_unknown else None)
        if tv.n == 0:
            return np.zeros(m.shape, np.uint16), 0
        dtype = np.uint16 if tv.n < 65535 else np.int32
        labels = np.zeros(m.shape, dtype)
        labels.reshape(-1)[li] = tv.point_labels
        labels = largest_part_per_label(labels, tv.n).astype(dtype)
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
        for _ in range(cfg.topview_fill_steps):  # pixels without depth or cut from their label join a neighbour
            grown = cv2.dilate(labels, k)
            labels = np.where((labels == 0) & m, grown, labels)
        return labels, tv.n

    def _border(self, labels: NDArray[np.integer], n: int, mask: NDArray[np.bool_]
                ) -> tuple[NDArray[np.integer], NDArray[np.bool_], NDArray[np.bool_]]:
        """The labels, ``(n,)`` whether each instance touches the image border and ``(n,)`` whether it was freed
        from it by ``border_trim`` (thin appendages joining it to a cut plant cut off;
        :mod:`rowsight.detect.characterize_border`)."""
        cfg = self.config
        hh, ww = labels.shape
        m = cfg.border_margin_px
        if cfg.border_at_full_resolution:
            band = 1 + round(m * mask.shape[1] / ww)
            border = touches_border_full(labels, mask, n, band)
            if cfg.border_trim and cfg.drop_border_plants:
                labels, after = trim_border_appendages(labels, n, border, mask, band,
                                                       max(getattr(self, "_core_px", 0), 2))
                return labels, after, border & ~after
            return labels, border, np.zeros(n, bool)
        boxes = label_boxes(labels, n)
        present = boxes[:, 2] > boxes[:, 0]
        return labels, present & ((boxes[:, 0] <= m) | (boxes[:, 1] <= m) | (boxes[:, 2] >= ww - m)
                                  | (boxes[:, 3] >= hh - m)), np.zeros(n, bool)

    def _geometry(self, labels: NDArray[np.integer], n: int, mask: NDArray[np.bool_], camera: Camera,
                  depth: NDArray[np.float32] | None, soil_fit: tuple[float, float, float] | None,
                  border: NDArray[np.bool_], trimmed: NDArray[np.bool_]
                  ) -> tuple[list[OutlineGeometry | object | None], NDArray[np.float64]]:
        """Geometry of every instance in one vectorised pass
        (:func:`~rowsight.detect.characterize_frame.frame_geometry`) and the occluded share of each outline;
        instances that touch the border (*border*, ``(n,)``) are ``_CUT`` (with ``drop_border_plants``)."""
        cfg = self.config
        hh, ww = labels.shape
        count = np.bincount(labels.reshape(-1), minlength=n + 1)[1:]  # working pixels per label
        present = count > 0
        border = border & present
        reach = 2 * (getattr(self, "_core_px", 0) // 2) + 3
        lab_full = full_labels(labels, mask, reach)
        keep = np.r_[False, present & ~(border & cfg.drop_border_plants)]
        params = FrameGeometryParams(
            bins=cfg.angular_bins, edge_offset_px=cfg.edge_offset_px, edge_height_ratio=cfg.edge_height_ratio,
            edge_height_ratio_sd=cfg.edge_height_ratio_sd, max_tip_ratio=cfg.max_tip_ratio,
            occ_reach_px=cfg.occ_reach_px, occ_depth_m=cfg.occ_depth_m, occ_gain=cfg.occ_gain, occ_sd=cfg.occ_sd,
            min_clear_share=cfg.min_clear_share,
            centre_passes=cfg.centre_passes, radius_weights=tuple(cfg.radius_weights),
            tip_drop=cfg.tip_drop)
        geos, occ = frame_geometry(lab_full, n, keep, mask, self._ray_table(camera), depth, soil_fit, params,
                                   self.radius_model.ratio if self.radius_model is not None else None)
        area = count * (mask.shape[0] * mask.shape[1] / (hh * ww))
        out: list[OutlineGeometry | object | None] = []
        for i, g in enumerate(geos):
            if border[i] and cfg.drop_border_plants:
                out.append(_CUT)
            elif g is None:
                out.append(None)
            else:
                g = replace(g, area_px=int(area[i]))
                if trimmed[i]:
                    g = replace(g, radius_sd_m=math.hypot(g.radius_sd_m, TRIMMED_RADIUS_SD * g.radius_m))
                out.append(g.cut() if border[i] else g)
        return out, occ

    def _assemble(self, geos: list[OutlineGeometry | object | None], occluded: NDArray[np.float64],
                  colour_a: NDArray[np.float64],
                  colour_b: NDArray[np.float64], ndvi_mean: NDArray[np.float64], ndvi_p10: NDArray[np.float64],
                  ) -> tuple[Plants, dict[int, str], NDArray[np.float32]]:
        """The reported plants, the rejected instances' reasons and ``(N, F)`` the plants' radius features."""
        cfg = self.config
        rejected: dict[int, str] = {}
        keep: list[int] = []
        for i, g in enumerate(geos):
            if g is _CUT:
                rejected[i + 1] = "cut by the image border"
            elif g is None:
                rejected[i + 1] = "no outline"
            elif cfg.drop_border_plants and g.border_cut:
                rejected[i + 1] = "cut by the image border"
            elif g.radius_m < cfg.min_crop_radius_m:
                rejected[i + 1] = f"radius {g.radius_m:.3f} m below min_crop_radius_m (weed or fragment)"
            else:
                keep.append(i)
        if not keep:
            return Plants.empty("robot", CLASS_NAMES), rejected, np.zeros((0, len(RADIUS_FEATURES)), np.float32)
        sel = [geos[i] for i in keep]
        idx = np.asarray(keep)
        r = np.array([g.radius_m for g in sel])
        r_sd = cfg.radius_sd_scale * np.hypot(np.array([g.radius_sd_m for g in sel]), cfg.radius_sd_floor_m)
        s = (colour_a[idx] - colour_b[idx]) / math.sqrt(2.0)
        p_red = 1.0 / (1.0 + np.exp(-np.clip((s - cfg.species_threshold) / cfg.species_scale, -50, 50)))
        red_cab = p_red >= 0.5
        z = (2 * r - SMALL_DIAMETER_M) / np.maximum(2 * r_sd, 1e-9)
        size_conf = 0.5 * (1.0 + np.vectorize(math.erf)(np.abs(z) / math.sqrt(2.0)))
        small = 2 * r < SMALL_DIAMETER_M
        class_ids = red_cab.astype(np.int64) + 2 * small.astype(np.int64)
        species_conf = np.where(red_cab, p_red, 1 - p_red)
        xyxy = np.array([g.xyxy_px for g in sel], dtype=np.float64)
        det = Detections(xyxy, scores=species_conf * size_conf, class_ids=class_ids,
                         centroids=np.array([g.centroid_px for g in sel]),
                         areas=np.array([g.area_px for g in sel], dtype=np.float64))
        xyz = np.array([[g.cx_m, g.cy_m, g.soil_z_m] for g in sel])
        plants = Plants(
            ids=np.arange(1, len(sel) + 1), detections=det, xyz_m=xyz,
            min_diameter_m=np.array([g.min_diameter_m for g in sel]),
            max_diameter_m=np.array([g.max_diameter_m for g in sel]),
            area_m2=np.array([g.area_m2 for g in sel]), height_m=np.array([g.height_m for g in sel]),
            soil_z_m=xyz[:, 2], top_z_m=np.array([g.top_z_m for g in sel]), p_crop=np.ones(len(sel)),
            frame="robot", class_names=CLASS_NAMES,
            data={"radius_m": r, "radius_sd_m": r_sd, "centre_sd_m": np.array([g.centre_sd_m for g in sel]),
                  "ndvi_mean": ndvi_mean[idx], "ndvi_p10": ndvi_p10[idx], "species_confidence": species_conf,
                  "size_confidence": size_conf, "p_red": p_red, "label": idx + 1,
                  "depth_used": np.array([g.depth_used for g in sel]),
                  "occluded_fraction": np.asarray(occluded, dtype=np.float64)[idx]},
        )
        feats = np.array([np.full(len(RADIUS_FEATURES), np.nan, np.float32) if g.radius_features is None
                          else g.radius_features for g in sel], np.float32)
        return plants, rejected, feats


def _depth_edges(depth: NDArray[np.float32], jump_m: float) -> NDArray[np.bool_]:
    """``(H, W)`` bool: the farther pixel of every 4-neighbour pair whose depths differ by more than *jump_m*."""
    d = np.where(np.isfinite(depth), depth, np.float32(0))
    edge = np.zeros(d.shape, bool)
    for axis in (0, 1):
        a = d[:-1, :] if axis == 0 else d[:, :-1]
        b = d[1:, :] if axis == 0 else d[:, 1:]
        jump = np.abs(a - b) > jump_m
        far_a, far_b = jump & (a > b), jump & (b > a)
        if axis == 0:
            edge[:-1, :] |= far_a
            edge[1:, :] |= far_b
        else:
            edge[:, :-1] |= far_a
            edge[:, 1:] |= far_b
    return edge
