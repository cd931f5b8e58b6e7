"""The tracker plug point: a small Protocol and its registry."""

from __future__ import annotations

import importlib
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.core.frame import Odometry
from rowsight.core.registry import Registry
from rowsight.core.tracks import Tracks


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


TRACKERS: Registry[Tracker] = Registry("tracker")

# Modules whose import registers the built-in trackers (a module that is absent is skipped).
_BUILTIN_MODULES = ("rowsight.track.sort", "rowsight.track.lettucetrack", "rowsight.track.fieldmap")


def load_builtin_trackers() -> None:
    for name in _BUILTIN_MODULES:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise


def create_tracker(name: str = "fieldmap", camera: Camera | None = None, **kwargs: Any) -> Tracker:
    """Build a registered tracker by name. Every tracker accepts ``camera`` (unused by image-plane ones)."""
    load_builtin_trackers()
    return TRACKERS.create(name, camera=camera, **kwargs)
