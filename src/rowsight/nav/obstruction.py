"""Leaf obstruction (paper 003, § 3.3): is the view ahead clear, covered by a leaf (drive on) or blocked (stop)?

Pipeline, as in the paper: Gaussian blur → SLIC superpixels (:func:`~rowsight.nav.obstruction_features.superpixels`;
the paper's Fast-SLIC with 1,100 segments and compactness 15 at full resolution is
:meth:`Segmentation.paper() <rowsight.nav.obstruction_features.Segmentation.paper>`) → colour,
vegetation-index, texture and position statistics per superpixel
(:func:`~rowsight.nav.obstruction_features.superpixel_features`) → a Random Forest through ONNX Runtime
(:class:`~rowsight.nav.obstruction_model.LeafClassifier`) gives each superpixel one of
:data:`~rowsight.nav.obstruction_model.CLASSES`: the paper's leaf (every plant part) / ground / sky, plus
*obstacle* (anything else: a crate, a stalk lodged across the corridor, a fallen tool).

A model carries the segmentation it was trained on and runs with it. The shipped models: with fast-slic
installed, ``leaf_rf_fastslic.onnx`` (800 Fast-SLIC superpixels on a 320-pixel-wide working image); otherwise
``leaf_rf.onnx`` (300 scikit-image superpixels at 160 pixels: scikit-image's SLIC is ~10× slower, so it runs
coarser to stay above 20 frames per second on one core, and is less accurate). ``bench/sim_obstruction.py``
measures both.

The decision (beyond the paper, which only removed leaf superpixels from the image):

* The *corridor ahead* is a region of the image: with a camera, the image of the space the robot drives
  into (the convex hull of the ground from ``roi_near_m`` to ``roi_far_m`` ahead, ``±roi_half_width_m`` wide,
  and of the far face up to ``roi_height_m``); without one, the fixed fractions ``roi_u_frac × roi_v_frac``
  of the image.
* **blocked** (stop) when obstacle superpixels cover at least ``blocked_fraction`` of it, or one connected
  obstacle region spans at least ``blocked_span`` of its width (a thin stalk lodged across the corridor):
  something that is neither leaf, ground nor sky is in the way;
* otherwise **leaf** (drive on: a leaf hangs over the lens or the path; the robot pushes through) when leaf
  superpixels cover at least ``leaf_fraction`` of it;
* otherwise **clear**.

``confidence`` is the classifier's mean top probability over the corridor region times a margin term in
[0.5, 1] that grows with the deciding fraction's distance from its threshold (0.5 exactly at a threshold).

The classifier runs in ONNX Runtime through :func:`rowsight.core.runtime.cpu_session` (the one home of sessions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Literal, Protocol, Self

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.arrays import frozen
from rowsight.core.camera import Camera
from rowsight.core.config import bounded, check_fields
from rowsight.core.errors import ConfigError, InputError
from rowsight.core.registry import Registry
from rowsight.nav.obstruction_features import Segmentation, SuperpixelFeatures, frame_features
from rowsight.nav.obstruction_model import CLASSES, PAPER_CLASS, LeafClassifier

Decision = Literal["clear", "leaf", "blocked"]
Pair = tuple[float, float]
_OBSTACLE = CLASSES.index("obstacle")
_LEAF = CLASSES.index("leaf")


@dataclass(frozen=True)
class ObstructionRegionConfig:
    """The settings every pixel-classifying obstruction detector shares: its model, the corridor region ahead and
    the decision thresholds (fields mirror the detectors' constructors; see :class:`LeafObstructionDetector`)."""

    model: str | None = None
    roi_near_m: float = bounded(0.6, ge=0.0, le=20.0, unit="m")
    roi_far_m: float = bounded(1.8, gt=0.0, le=50.0, unit="m")
    roi_half_width_m: float = bounded(0.2, gt=0.0, le=5.0, unit="m")
    roi_height_m: float = bounded(0.3, ge=0.0, le=5.0, unit="m")
    roi_u_frac: Pair = (0.3, 0.7)
    roi_v_frac: Pair = (0.45, 1.0)
    blocked_fraction: float = bounded(0.2, gt=0.0, le=1.0)
    blocked_span: float = bounded(0.6, gt=0.0, le=1.0)
    leaf_fraction: float = bounded(0.45, gt=0.0, le=1.0)
    threads: int = bounded(1, ge=1, le=64)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.roi_far_m <= self.roi_near_m:
            raise ConfigError(f"obstruction detector: roi_far_m ({self.roi_far_m}) must exceed roi_near_m "
                              f"({self.roi_near_m})")
        for name in ("roi_u_frac", "roi_v_frac"):
            lo, hi = getattr(self, name)
            if not 0.0 <= lo < hi <= 1.0:
                raise ConfigError(f"obstruction detector.{name}: expected 0 <= lo < hi <= 1, got {(lo, hi)}")


@dataclass(frozen=True)
class LeafObstructionConfig(ObstructionRegionConfig):
    """Configuration of :class:`LeafObstructionDetector` (fields mirror its constructor; see there)."""

    segmentation: Segmentation | None = None


@dataclass(frozen=True, eq=False)
class ObstructionResult:
    """What the obstruction check saw in one frame.

    Attributes:
        decision: ``"clear"``, ``"leaf"`` (a leaf over the view or the path: drive on) or ``"blocked"``
            (something rigid fills the corridor ahead: stop).
        confidence: In [0, 1] (see the module docstring).
        reason: One line saying why, with the deciding fraction.
        fractions: Fraction of the whole image of each class of :data:`CLASSES` (sums to 1).
        roi_fractions: The same over the corridor-ahead region.
        class_map: ``(h, w)`` uint8 class id (index into :data:`CLASSES`) of each working-resolution pixel.
        image_size: ``(width_px, height_px)`` of the input image.
    """

    decision: Decision
    confidence: float
    reason: str
    fractions: dict[str, float]
    roi_fractions: dict[str, float]
    class_map: NDArray[np.uint8]
    image_size: tuple[int, int]

    def __post_init__(self) -> None:
        if self.decision not in ("clear", "leaf", "blocked"):
            raise InputError(None, "decision 'clear', 'leaf' or 'blocked'", repr(self.decision))
        if not 0.0 <= float(self.confidence) <= 1.0:
            raise InputError(None, "confidence in [0, 1]", repr(self.confidence))
        object.__setattr__(self, "confidence", float(self.confidence))
        object.__setattr__(self, "class_map", frozen(np.array(self.class_map, np.uint8)))  # a copy, read-only

    @property
    def drive_on(self) -> bool:
        """True unless blocked: a leaf over the view is no reason to stop."""
        return self.decision != "blocked"

    def full_class_map(self) -> NDArray[np.uint8]:
        """``(H, W)`` class ids at the input image's resolution (nearest-neighbour upsampling)."""
        w, h = self.image_size
        if self.class_map.shape == (h, w):
            return np.array(self.class_map)
        return cv2.resize(self.class_map, (w, h), interpolation=cv2.INTER_NEAREST)

    def paper_class_map(self) -> NDArray[np.int8]:
        """``(H, W)`` int8 in the paper's classes (0 sky, 1 ground, 2 leaf; obstacles -1)."""
        return np.asarray(PAPER_CLASS, np.int8)[self.full_class_map()]


def class_fractions(class_map: NDArray[np.uint8], mask: NDArray[np.bool_] | None = None) -> dict[str, float]:
    """Fraction of each class of :data:`CLASSES` among the pixels of *class_map* (inside *mask*)."""
    v = class_map[mask] if mask is not None else class_map.ravel()
    n = np.bincount(v.ravel(), minlength=len(CLASSES))[: len(CLASSES)].astype(np.float64)
    total = max(float(n.sum()), 1.0)
    return {c: float(x / total) for c, x in zip(CLASSES, n, strict=True)}


def _camera_roi(camera: Camera, w: int, h: int, near_m: float, far_m: float, half_m: float, height_m: float
                ) -> NDArray[np.bool_] | None:
    """The image of the corridor ahead: the convex hull of the ground rectangle ``[near, far] × ±half`` and
    of the far face up to *height_m* (not the near face: close to the camera it would fill the image)."""
    cam = camera if camera.intrinsics.size == (w, h) else camera.scaled_to(w, h)
    corners = np.array([[near_m, -half_m, 0.0], [near_m, half_m, 0.0], [far_m, -half_m, 0.0], [far_m, half_m, 0.0],
                        [far_m, -half_m, height_m], [far_m, half_m, height_m]])
    uv = cam.project(corners)
    uv = uv[np.all(np.isfinite(uv), axis=1)]
    if len(uv) < 3:
        return None
    hull = cv2.convexHull(np.clip(uv, -4 * w, 4 * w).astype(np.float32)).astype(np.int32)
    mask = np.zeros((h, w), np.uint8)
    cv2.fillPoly(mask, [hull], 1)
    return mask.astype(bool) if mask.any() else None


def corridor_roi(shape_hw: tuple[int, int], config: ObstructionRegionConfig, camera: Camera | None = None
                 ) -> NDArray[np.bool_]:
    """``(h, w)`` bool mask of the corridor ahead in an image of *shape_hw* (see the module docstring).

    Args:
        shape_hw: The mask's ``(h, w)`` (e.g. the working resolution).
        config: The region's settings (``roi_*``).
        camera: The image's camera (any resolution of the same aspect); ``None`` or a box that is not in view
            gives the fixed fractions ``roi_u_frac × roi_v_frac``.
    """
    h, w = shape_hw
    c = config
    if camera is not None:
        mask = _camera_roi(camera, w, h, c.roi_near_m, c.roi_far_m, c.roi_half_width_m, c.roi_height_m)
        if mask is not None:
            return mask
    mask = np.zeros((h, w), bool)
    u0, u1 = (round(f * w) for f in c.roi_u_frac)
    v0, v1 = (round(f * h) for f in c.roi_v_frac)
    mask[v0:max(v1, v0 + 1), u0:max(u1, u0 + 1)] = True
    return mask


def obstacle_span(class_map: NDArray[np.uint8], roi: NDArray[np.bool_]) -> float:
    """How far the widest 8-connected obstacle region inside *roi* reaches across it: its width over the
    region's width over the same rows (0 to 1; 1 = from one side of the corridor to the other)."""
    mask = ((class_map == _OBSTACLE) & roi).astype(np.uint8)
    if not mask.any():
        return 0.0
    _, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    best = 0.0
    for _left, top, width, height, _ in stats[1:]:
        cols = np.flatnonzero(roi[top: top + height].any(axis=0))
        best = max(best, width / max(cols[-1] - cols[0] + 1, 1))
    return float(min(best, 1.0))


def decide(class_map: NDArray[np.uint8], top_probability: NDArray[np.float32], roi: NDArray[np.bool_],
       image_size: tuple[int, int], config: ObstructionRegionConfig) -> ObstructionResult:
    """The clear / leaf / blocked call of the module docstring.

    Args:
        class_map: ``(h, w)`` uint8 class ids (:data:`CLASSES`).
        top_probability: ``(h, w)`` the classifier's probability of each pixel's class (1 for ground truth).
        roi: ``(h, w)`` bool, the corridor ahead.
        image_size: ``(width_px, height_px)`` of the input image.
        config: The thresholds (``blocked_fraction``, ``leaf_fraction``).
    """
    c = config
    whole, inside = class_fractions(class_map), class_fractions(class_map, roi)
    blocking = inside[CLASSES[_OBSTACLE]]
    leaf = inside[CLASSES[_LEAF]]
    span = obstacle_span(class_map, roi)
    if blocking >= c.blocked_fraction or span >= c.blocked_span:
        decision: Decision = "blocked"
        margin = max((blocking - c.blocked_fraction) / max(1.0 - c.blocked_fraction, 1e-9),
                     (span - c.blocked_span) / max(1.0 - c.blocked_span, 1e-9))
        reason = (f"obstacle fills {blocking:.0%} of the corridor ahead (≥ {c.blocked_fraction:.0%})"
                  if blocking >= c.blocked_fraction else
                  f"an obstacle spans {span:.0%} of the corridor's width (≥ {c.blocked_span:.0%})")
    elif leaf >= c.leaf_fraction:
        decision = "leaf"
        margin = (leaf - c.leaf_fraction) / max(1.0 - c.leaf_fraction, 1e-9)
        reason = f"leaf covers {leaf:.0%} of the corridor ahead (≥ {c.leaf_fraction:.0%}): drive on"
    else:
        decision = "clear"
        margin = min((c.blocked_fraction - blocking) / c.blocked_fraction, (c.blocked_span - span) / c.blocked_span,
                     (c.leaf_fraction - leaf) / c.leaf_fraction)
        reason = f"corridor ahead {leaf:.0%} leaf, {blocking:.0%} obstacle"
    sure = float(top_probability[roi].mean()) if roi.any() else 0.0
    conf = float(np.clip(sure * (0.5 + 0.5 * min(max(margin, 0.0), 1.0)), 0.0, 1.0))
    return ObstructionResult(decision, conf if math.isfinite(conf) else 0.0, reason, whole, inside, class_map,
                             image_size)


class PixelObstructionDetector:
    """The part every pixel-classifying obstruction detector shares: the corridor region ahead and the
    clear / leaf / blocked call from a class map (:func:`decide`). A subclass sets :attr:`config` and
    implements :meth:`classify`, :attr:`model_path` and :attr:`provenance`."""

    config: ObstructionRegionConfig

    @classmethod
    def from_config(cls, config: ObstructionRegionConfig) -> Self:
        """The detector of *config* (its config class: fields named as the constructor's parameters)."""
        return cls(**{f.name: getattr(config, f.name) for f in fields(config)})

    @property
    def model_path(self) -> Path:
        """The model file in use."""
        raise NotImplementedError

    @property
    def provenance(self) -> dict[str, Any]:
        """What the model's metadata says it was trained on (seeds, settings)."""
        raise NotImplementedError

    def classify(self, image_bgr: NDArray[np.uint8]) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
        """``(h, w)`` uint8 class map (ids of :data:`CLASSES`) and ``(h, w)`` float32 top probability."""
        raise NotImplementedError

    def roi_mask(self, shape_hw: tuple[int, int], camera: Camera | None = None) -> NDArray[np.bool_]:
        """``(h, w)`` mask of the corridor ahead at resolution *shape_hw* (:func:`corridor_roi`)."""
        return corridor_roi(shape_hw, self.config, camera)

    def detect(self, image_bgr: NDArray[np.uint8], camera: Camera | None = None) -> ObstructionResult:
        """Clear, leaf or blocked for one BGR frame ``(H, W, 3)`` uint8.

        Args:
            image_bgr: The forward camera's image.
            camera: Its calibration (any resolution of the same aspect): the corridor region is then the image
                of the box ahead of the robot; ``None`` uses the fixed image fractions.

        Raises:
            InputError: Not a BGR uint8 image.
        """
        cmap, top = self.classify(image_bgr)
        h, w = image_bgr.shape[:2]
        if camera is not None and camera.intrinsics.size != (w, h):
            camera = camera.scaled_to(w, h)
        roi = self.roi_mask(cmap.shape, camera)
        return self.decide(cmap, top, roi, (w, h))

    def decide(self, class_map: NDArray[np.uint8], top_probability: NDArray[np.float32], roi: NDArray[np.bool_],
               image_size: tuple[int, int]) -> ObstructionResult:
        """:func:`decide` with this detector's thresholds."""
        return decide(class_map, top_probability, roi, image_size, self.config)


class LeafObstructionDetector(PixelObstructionDetector):
    """Superpixel leaf / ground / sky (+ obstacle) classification and the clear / leaf / blocked call.

    Args:
        model: The classifier ``.onnx`` (``None``: the shipped one, :func:`~rowsight.nav.obstruction_model.
            shipped_model`: the Fast-SLIC model where fast-slic is installed, else the scikit-image one).
        roi_near_m: Near edge of the corridor region ahead, robot x (m), used with a camera (keep it beyond
            the ground seen at the image bottom).
        roi_far_m: Far edge (m). Farther looks ahead sooner and sees more row-side leaves in the region.
        roi_half_width_m: Half the corridor region's width (m); about the robot's half width.
        roi_height_m: Height of the region's far face (m): how much of an upright obstacle at the far edge
            counts.
        roi_u_frac: Without a camera: the region's horizontal extent, fractions of the width.
        roi_v_frac: Without a camera: its vertical extent, fractions of the height (0 = top).
        blocked_fraction: Obstacle share of the region that makes it blocked. Lower stops sooner (and on a
            few misclassified superpixels).
        blocked_span: Width of one connected obstacle band, as a share of the region's width, that makes it
            blocked whatever its area (a thin stalk lodged across the corridor).
        leaf_fraction: Leaf share of the region that makes the call "leaf" instead of "clear". The default (a
            little under the 50 % the bench's truth uses: the classifier calls some dark leaf ground) was tuned
            on corridor seeds 100-119.
        threads: ONNX Runtime threads.
        segmentation: How frames become superpixels
            (:class:`~rowsight.nav.obstruction_features.Segmentation`); ``None``: the one the model was
            trained with (the right choice unless comparing).

    Attributes:
        segmentation: The segmentation in use.

    Raises:
        ConfigError: A parameter out of its bounds.
        InputError: The model cannot be loaded or is not a leaf-obstruction model.
    """

    def __init__(self, model: str | Path | None = None, roi_near_m: float = 0.6, roi_far_m: float = 1.8,
                 roi_half_width_m: float = 0.2, roi_height_m: float = 0.3, roi_u_frac: Pair = (0.3, 0.7),
                 roi_v_frac: Pair = (0.45, 1.0), blocked_fraction: float = 0.2, blocked_span: float = 0.6,
                 leaf_fraction: float = 0.45, threads: int = 1, segmentation: Segmentation | None = None) -> None:
        self.config = LeafObstructionConfig(
            None if model is None else str(model), roi_near_m, roi_far_m, roi_half_width_m,
            roi_height_m, tuple(roi_u_frac), tuple(roi_v_frac), blocked_fraction,  # type: ignore[arg-type]
            blocked_span, leaf_fraction, threads, segmentation)
        self.classifier = LeafClassifier(model, threads)
        self.segmentation = segmentation or Segmentation.from_mapping(self.classifier.info.trained_with)

    def __repr__(self) -> str:
        s = self.segmentation
        return (f"LeafObstructionDetector({self.classifier.path.name}: {s.n_segments} {s.superpixel_backend} "
                f"superpixels at {s.work_width_px or 'full'} px)")

    @property
    def model_path(self) -> Path:
        """The forest's ``.onnx`` file."""
        return self.classifier.path

    @property
    def provenance(self) -> dict[str, Any]:
        """The forest's provenance, with the segmentation it was trained with (``trained_with``)."""
        return {**self.classifier.info.provenance, "trained_with": self.classifier.info.trained_with}

    def features(self, image_bgr: NDArray[np.uint8]) -> SuperpixelFeatures:
        """Superpixels of the working image and their features (the classifier's columns)."""
        info = self.classifier.info
        return frame_features(image_bgr, self.segmentation, info.channels, info.stats)

    def classify(self, image_bgr: NDArray[np.uint8]) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
        """``(h, w)`` uint8 class map (ids of :data:`CLASSES`) and ``(h, w)`` float32 top probability."""
        f = self.features(image_bgr)
        p = self.classifier.probabilities(f.values)
        best = np.argmax(p, axis=1)
        cls = self.classifier.class_ids[best].astype(np.uint8)
        return cls[f.labels], p[np.arange(len(p)), best].astype(np.float32)[f.labels]


class ObstructionDetector(Protocol):
    """Tells "clear", "leaf, drive on" and "blocked, stop" apart in one forward frame."""

    def detect(self, image_bgr: NDArray[np.uint8], camera: Camera | None = None) -> ObstructionResult: ...


#: Registry of obstruction detectors (``segnet``: the per-pixel network, the default; ``forest``: paper 003's
#: superpixel forest).
OBSTRUCTION_DETECTORS: Registry[ObstructionDetector] = Registry("obstruction detector")
OBSTRUCTION_DETECTORS.register("forest", config=LeafObstructionConfig)(LeafObstructionDetector)


def load_obstruction_detectors() -> Registry[ObstructionDetector]:
    """Import the built-in obstruction detectors (which registers them) and return the registry."""
    from rowsight.nav import obstruction_seg  # noqa: F401  (registers "segnet")

    return OBSTRUCTION_DETECTORS


__all__ = ["OBSTRUCTION_DETECTORS", "Decision", "LeafObstructionConfig", "LeafObstructionDetector",
           "ObstructionDetector", "ObstructionRegionConfig", "ObstructionResult", "PixelObstructionDetector",
           "Segmentation", "class_fractions", "corridor_roi", "decide", "load_obstruction_detectors",
           "obstacle_span"]
