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
    image, and must be deterministic for a given frame. A detector whose ``class_ids`` mean more than "plant"
    names them in a ``class_names`` attribute (a tuple indexed by class id; see :func:`class_names`).
    """

    def detect(self, frame: Frame) -> Detections:
        """Detections for *frame* (boxes in pixels of ``frame.image``)."""
        ...


DETECTORS: Registry[Detector] = Registry("detector")

#: Class names of a detector without a ``class_names`` attribute: one class, 0 = plant.
DEFAULT_CLASS_NAMES: tuple[str, ...] = ("plant",)


def class_names(detector: object) -> tuple[str, ...]:
    """The names of a detector's ``class_ids`` (index = class id).

    A detector's ``class_names`` attribute when it has one (``onnx``: the model's classes, or ``crop``/``weed``),
    else :data:`DEFAULT_CLASS_NAMES` (``vegetation`` and ``crops`` find plants of one class, 0). Names are a
    property of the detector, not of each frame's ``Detections`` (whose ``data`` holds per-row columns only).
    """
    names = getattr(detector, "class_names", None)
    return tuple(str(n) for n in names) if names else DEFAULT_CLASS_NAMES


def load_builtin_detectors() -> None:
    """Import the built-in detectors, which registers them (``onnx`` imports no ONNX Runtime until it loads a
    model)."""
    import rowsight.detect.crops
    import rowsight.detect.onnx
    import rowsight.detect.vegetation  # noqa: F401  (registers "vegetation")


def create_detector(name: str = "vegetation", **kwargs: Any) -> Detector:
    """Build a registered detector by name (importing the built-in ones first)."""
    load_builtin_detectors()
    return DETECTORS.create(name, **kwargs)
