"""Detectors: from a :class:`~rowsight.core.frame.Frame` to :class:`~rowsight.core.detections.Detections`."""

from rowsight.detect.base import DETECTORS, Detector, create_detector

__all__ = ["DETECTORS", "Detector", "create_detector"]
