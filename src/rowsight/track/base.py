"""The tracker plug point: the :class:`Tracker` and :class:`ResumableTracker` protocols, the registry, and
what each registered tracker needs and offers (:class:`TrackerCapabilities`), checked when an application
builds one (:func:`check_tracker`) so that an unsupported combination is refused with one line."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.core.errors import ConfigError
from rowsight.core.frame import Odometry
from rowsight.core.registry import Registry
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D


@runtime_checkable
class Tracker(Protocol):
    """Gives every plant one id across frames.

    A tracker instance follows one camera through one run; ids are unique to the instance (the counter
    lives on the instance) and never reused. ``update`` must not modify its inputs.
    """

    def update(
        self,
        detections: Detections,
        image: NDArray[np.uint8] | None = None,
        odometry: Odometry | None = None,
        t_s: float | None = None,
    ) -> Tracks:
        """Associate this frame's detections and return the plants reported now.

        Args:
            detections: This frame's detections (pixels of the current image).
            image: The ``(H, W, 3)`` BGR image, when there is one (image ego-motion uses it).
            odometry: Wheel odometry at this frame, when there is any.
            t_s: Time stamp in seconds (frame index / frame rate when unknown).
        """
        ...


class FieldPose(Protocol):
    """The robot pose a field-frame tracker estimated for its last frame."""

    @property
    def T_field_robot(self) -> Pose2D:
        """Robot pose in the field frame (metres, radians)."""
        ...


@runtime_checkable
class ResumableTracker(Tracker, Protocol):
    """A tracker that keeps a field pose and can be stopped and resumed exactly (a sprayer needs both).

    Resuming is ``load_state_dict(state_dict())`` in a new process, then ``prime`` with the last processed
    frame's image (and detections), after which ``update`` continues as the uninterrupted tracker would.
    """

    @property
    def last_pose(self) -> FieldPose:
        """The pose after the last :meth:`update` (identity before the first)."""
        ...

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume (JSON-serialisable, versioned)."""
        ...

    def load_state_dict(self, state: dict[str, Any], resume_sigma_m: float | None = ...) -> None:
        """Resume from :meth:`state_dict`; ``resume_sigma_m=None`` continues exactly (a replayed sequence)."""
        ...

    def prime(self, image: NDArray[np.uint8] | None, detections: Detections | None = None) -> None:
        """Hand over the previous frame's image after a resume (no tracking happens)."""
        ...


@dataclass(frozen=True)
class TrackerCapabilities:
    """What a registered tracker needs and offers; checked by :func:`check_tracker`.

    Attributes:
        needs_images: It cannot run on detections alone.
        uses_images: It uses images when given (image ego-motion).
        uses_camera: It projects pixels to the ground with the camera (its field positions are only as good
            as the camera model: without one it assumes the reference rig).
        uses_odometry: It uses wheel odometry when given.
        field_pose: It reports field positions (``Tracks.xy_field_m``) and a field pose (``last_pose``).
        resumable: It implements :class:`ResumableTracker`.
    """

    needs_images: bool = False
    uses_images: bool = False
    uses_camera: bool = False
    uses_odometry: bool = False
    field_pose: bool = False
    resumable: bool = False


TRACKERS: Registry[Tracker] = Registry("tracker")

#: Declared capabilities of the built-in trackers; a tracker registered without a declaration is taken as an
#: image-plane tracker that needs nothing and offers neither a field pose nor resuming.
TRACKER_CAPABILITIES: dict[str, TrackerCapabilities] = {
    "fieldmap": TrackerCapabilities(uses_images=True, uses_camera=True, uses_odometry=True, field_pose=True,
                                    resumable=True),
    "lettucetrack": TrackerCapabilities(),
    "sort": TrackerCapabilities(),
}

# Modules whose import registers the built-in trackers (a module that is absent is skipped).
_BUILTIN_MODULES = ("rowsight.track.sort", "rowsight.track.lettucetrack", "rowsight.track.fieldmap")


def load_builtin_trackers() -> None:
    for name in _BUILTIN_MODULES:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise


def tracker_capabilities(name: str) -> TrackerCapabilities:
    """The declared capabilities of a registered tracker.

    Raises:
        UnknownNameError: *name* is not registered (the message lists the known ones).
    """
    load_builtin_trackers()
    TRACKERS.get(name)
    return TRACKER_CAPABILITIES.get(name, TrackerCapabilities())


def check_tracker(name: str, *, images: bool, purpose: str = "", field_pose: bool = False,
                  resumable: bool = False) -> TrackerCapabilities:
    """Refuse, with one line, a tracker that cannot do what the caller needs.

    Args:
        name: Registered tracker name.
        images: Whether the caller can give it images.
        purpose: What the caller does, for the message (``"spray"``).
        field_pose: The caller needs field positions and a field pose.
        resumable: The caller needs :class:`ResumableTracker`.

    Raises:
        ConfigError: An unsupported combination (the message names the trackers that would do).
        UnknownNameError: *name* is not registered.
    """
    caps = tracker_capabilities(name)
    what = f"{purpose} needs" if purpose else "needed:"
    fit = [n for n in TRACKERS.names() if _fits(TRACKER_CAPABILITIES.get(n, TrackerCapabilities()), images,
                                                field_pose, resumable)]
    alternatives = f"; use {', '.join(fit)}" if fit else ""
    wants = [w for w, need, has in (("a field pose", field_pose, caps.field_pose),
                                    ("resuming after a crash", resumable, caps.resumable)) if need and not has]
    if wants:
        raise ConfigError(f"tracker {name!r} cannot be used here: {what} a tracker with "
                          f"{' and '.join(wants)}{alternatives}")
    if caps.needs_images and not images:
        raise ConfigError(f"tracker {name!r} needs images, and this source gives none (or --no-images was "
                          f"given){alternatives}")
    return caps


def _fits(caps: TrackerCapabilities, images: bool, field_pose: bool, resumable: bool) -> bool:
    return (caps.field_pose or not field_pose) and (caps.resumable or not resumable) and (
        images or not caps.needs_images)


def create_tracker(name: str = "fieldmap", camera: Camera | None = None, **kwargs: Any) -> Tracker:
    """Build a registered tracker by name. Every tracker accepts ``camera`` (unused by image-plane ones)."""
    load_builtin_trackers()
    return TRACKERS.create(name, camera=camera, **kwargs)
