"""The ``fieldmap`` tracker: ego-motion + a persistent plant map in field coordinates."""

from rowsight.track.fieldmap.config import (
    AssociationConfig,
    FieldMapTrackerConfig,
    LifecycleConfig,
    MotionConfig,
    ReportConfig,
)
from rowsight.track.fieldmap.tracker import FieldMapTracker, PoseEstimate

__all__ = [
    "AssociationConfig",
    "FieldMapTracker",
    "FieldMapTrackerConfig",
    "LifecycleConfig",
    "MotionConfig",
    "PoseEstimate",
    "ReportConfig",
]
