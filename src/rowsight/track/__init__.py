"""Trackers (image-plane and field-map) and ego-motion estimation."""

from rowsight.track.base import TRACKERS, Tracker, create_tracker

__all__ = ["TRACKERS", "Tracker", "create_tracker"]
