"""Configuration of the ``fieldmap`` tracker: one frozen dataclass per step, grouped in one.

Every constant the tracker's steps use is named here, with what raising or lowering it does. The groups
mirror the steps of :meth:`rowsight.track.fieldmap.FieldMapTracker.update`: predict the motion
(:class:`MotionConfig`), register and associate (:class:`AssociationConfig`), turn candidates into ids
(:class:`LifecycleConfig`), and report boxes (:class:`ReportConfig`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from rowsight.core.config import bounded, check_fields
from rowsight.core.errors import ConfigError
from rowsight.core.rig import DEFAULT_FRAME_RATE_HZ


def _check(obj: object) -> None:
    """Validate the declared bounds (:func:`rowsight.core.config.check_fields`) and that integer fields hold
    integers (a config built in Python skips :func:`~rowsight.core.config.from_mapping`'s coercion)."""
    check_fields(obj)
    for f in fields(obj):  # type: ignore[arg-type]
        if f.type in ("int", int) and not isinstance(getattr(obj, f.name), int | bool):
            raise ConfigError(f"{type(obj).__name__}.{f.name}: expected an integer, got {getattr(obj, f.name)!r}")


@dataclass(frozen=True)
class MotionConfig:
    """How the robot's motion between frames is predicted.

    Attributes:
        use_images: Estimate ego-motion from images when they are given (LK flow on the soil).
        frame_rate_hz: Frames per second, for time stamps when ``t_s`` is not given.
        vo_weight: Weight of image ego-motion against wheel odometry when both are available (0–1).
        max_speed_mps: Fastest plausible robot speed. While the velocity is unknown (the first frames, after
            a resume) the search for the motion spans this speed; raising it tolerates faster robots or lower
            frame rates, lowering it makes the first frames' search tighter.
        max_accel_mps2: Largest plausible change of speed per second. It sets how fast the velocity estimate
            may move away from what it was (the motion model's process noise); lower resists bad
            registrations, higher follows abrupt stops.
        max_yaw_rate_rad_s: Fastest plausible turn rate (the yaw-rate uncertainty at start).
    """

    use_images: bool = True
    frame_rate_hz: float = bounded(DEFAULT_FRAME_RATE_HZ, gt=0, le=10_000, unit="Hz")
    vo_weight: float = bounded(0.7, ge=0, le=1)
    max_speed_mps: float = bounded(3.0, gt=0, le=100, unit="m/s")
    max_accel_mps2: float = bounded(3.0, gt=0, le=1000, unit="m/s²")
    max_yaw_rate_rad_s: float = bounded(1.5, gt=0, le=100, unit="rad/s")

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class AssociationConfig:
    """How detections are registered against the map and assigned to plants.

    Attributes:
        gate_m: Largest ground distance (m) between a detection and its predicted plant when the pose is
            certain. Raising it tolerates worse predictions but risks swapping neighbours.
        max_gate_m: The gate's ceiling while the pose is uncertain.
        gate_spacing_fraction: The gate never exceeds this fraction of the typical distance between
            neighbouring plants (measured from the map), so dense plantings get a tighter gate.
        border_margin_px: Boxes within this many pixels of the image edge count as cut by the border.
        position_window: Observations averaged into a plant's position; higher is smoother, lower adapts
            faster to pose drift.
        coarse_sigma_m: Pose uncertainty (m) beyond which the detections are first registered against the map
            by a search over translations (start of a run, fast motion, after missed frames), before the
            one-to-one assignment. Lower runs the search more often.
        relocalize_sigma_m: Pose uncertainty (m) beyond which the search may also turn a little (a few yaw
            offsets) and only confirmed plants may anchor the pose.
        relocalize_tol_m: Inlier distance of the search (widened automatically for noisy detectors).
        global_search_sigma_m: Pose uncertainty (m) beyond which the search also tries every heading (long
            blind stretches without images or odometry, where the robot may have turned).
        min_inlier_fraction: Fewest detections (as a fraction) that must land on map plants for a search to
            be accepted.
    """

    gate_m: float = bounded(0.05, gt=0, le=10, unit="m")
    max_gate_m: float = bounded(0.12, gt=0, le=10, unit="m")
    gate_spacing_fraction: float = bounded(0.35, gt=0, le=1)
    border_margin_px: float = bounded(8.0, ge=0, le=1000, unit="px")
    position_window: int = bounded(40, ge=1, le=1_000_000)
    coarse_sigma_m: float = bounded(0.03, gt=0, le=10, unit="m")
    relocalize_sigma_m: float = bounded(0.06, gt=0, le=10, unit="m")
    relocalize_tol_m: float = bounded(0.02, gt=0, le=1, unit="m")
    global_search_sigma_m: float = bounded(0.3, gt=0, le=100, unit="m")
    min_inlier_fraction: float = bounded(0.5, gt=0, le=1)

    def __post_init__(self) -> None:
        _check(self)
        if self.max_gate_m < self.gate_m:
            raise ConfigError(f"AssociationConfig.max_gate_m: expected >= gate_m ({self.gate_m}), "
                              f"got {self.max_gate_m}")


@dataclass(frozen=True)
class LifecycleConfig:
    """When a candidate becomes a plant with an id (ids are final: never given to a second plant).

    Attributes:
        min_hits: Frames a candidate must be matched, with the pose registered, before it gets an id.
            Raising it suppresses false positives but reports new plants later.
        max_tentative_misses: In-view frames a candidate may be missed before it is dropped.
        min_separation_m: An unmatched detection this close to a known plant is a fragment of it, never a new
            plant (also scaled up to half the plant's own size).
        fragment_overlap: An unmatched detection whose box lies this much (intersection over its own area)
            inside a known plant's box is a fragment or a merged view, never a new plant.
        lost_patience_frames: While the pose cannot be told among rival alignments near mapped plants, new
            ids are withheld for at most this many frames with detections.
    """

    min_hits: int = bounded(2, ge=1, le=10_000)
    max_tentative_misses: int = bounded(3, ge=0, le=10_000)
    min_separation_m: float = bounded(0.07, ge=0, le=10, unit="m")
    fragment_overlap: float = bounded(0.5, gt=0, le=1)
    lost_patience_frames: int = bounded(45, ge=0, le=1_000_000)

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class ReportConfig:
    """Which plants are reported in a frame, and with which box.

    Attributes:
        refine_boxes: Report boxes from the map (smoothed size, projected position plus a smoothed offset)
            instead of raw detections, where the map's box has been the better predictor of the detections.
        offset_smoothing: EMA gain of each plant's offset between its detected centre and the map's
            projection. Higher follows the detections more closely (and their noise); lower trusts the map.
        size_smoothing: EMA gain of each plant's box size (after the first ``1/size_smoothing`` observations,
            which are averaged). Higher adapts faster to a plant's apparent size changes.
        border_blend: Weight of the detection's own box (against the map's clipped box) for plants cut by the
            image border, where a few pixels matter most.
        fill_missing: Report confirmed plants the detector missed in this frame (predicted boxes).
        max_fill_frames: Longest run of consecutive filled-in frames for one plant.
        min_detection_ratio: Least fraction of in-view frames a plant was detected in to be filled in.
        min_visibility: Plants whose box is less than this fraction inside the image are tracked but not
            reported (MOTChallenge-style ground truth leaves them out). 0 reports every plant in view.
    """

    refine_boxes: bool = True
    offset_smoothing: float = bounded(0.25, ge=0, le=1)
    size_smoothing: float = bounded(0.1, gt=0, le=1)
    border_blend: float = bounded(1.0, ge=0, le=1)
    fill_missing: bool = True
    max_fill_frames: int = bounded(8, ge=0, le=1_000_000)
    min_detection_ratio: float = bounded(0.6, ge=0, le=1)
    min_visibility: float = bounded(0.25, ge=0, le=1)

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class FieldMapTrackerConfig:
    """Parameters of :class:`~rowsight.track.fieldmap.FieldMapTracker` (mirrors its constructor, ``camera``
    aside): one group per step."""

    motion: MotionConfig = field(default_factory=MotionConfig)
    association: AssociationConfig = field(default_factory=AssociationConfig)
    lifecycle: LifecycleConfig = field(default_factory=LifecycleConfig)
    report: ReportConfig = field(default_factory=ReportConfig)

    def __post_init__(self) -> None:
        for name, cls in (("motion", MotionConfig), ("association", AssociationConfig),
                          ("lifecycle", LifecycleConfig), ("report", ReportConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"FieldMapTrackerConfig.{name}: expected a {cls.__name__}, "
                                  f"got {type(getattr(self, name)).__name__}")

