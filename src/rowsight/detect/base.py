"""The detector plug point: a small Protocol and its registry."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from rowsight.core.detections import Detections
from rowsight.core.frame import Frame
from rowsight.core.registry import Registry


@runtime_checkable
class Detector(Protocol):
    """Finds plants in one frame.

    Implementations must not modify the frame, must return ``Detections`` whose boxes lie inside the
    image, and must be deterministic for a given frame.
    """

    def detect(self, frame: Frame) -> Detections:
        """Detections for *frame* (boxes in pixels of ``frame.image``)."""
        ...


DETECTORS: Registry[Detector] = Registry("detector")


def load_builtin_detectors() -> None:
    """Import the built-in detectors, which registers them."""
    import rowsight.detect.crops
    import rowsight.detect.vegetation  # noqa: F401  (registers "vegetation")


def create_detector(name: str = "vegetation", **kwargs: Any) -> Detector:
    """Build a registered detector by name (importing the built-in ones first)."""
    load_builtin_detectors()
    return DETECTORS.create(name, **kwargs)
