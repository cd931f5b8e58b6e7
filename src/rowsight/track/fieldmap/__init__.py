"""The ``fieldmap`` tracker: ego-motion + a persistent plant map in field coordinates."""

from rowsight.track.fieldmap.tracker import FieldMapTracker, FieldMapTrackerConfig, PoseEstimate

__all__ = ["FieldMapTracker", "FieldMapTrackerConfig", "PoseEstimate"]
