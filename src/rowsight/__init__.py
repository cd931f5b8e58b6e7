"""rowsight: perception and task planning for row-crop field robots.

The public Python API re-exports the core types; applications live in
:mod:`rowsight.apps`, algorithms in :mod:`rowsight.vision`, :mod:`rowsight.detect`
and :mod:`rowsight.track`.
"""

from importlib import metadata as _metadata

from rowsight.core.camera import Camera, CameraIntrinsics
from rowsight.core.detections import Detections
from rowsight.core.errors import ConfigError, InputError, RowsightError
from rowsight.core.frame import Frame, Odometry
from rowsight.core.transforms import Pose2D, Transform3D

try:
    __version__: str = _metadata.version("rowsight")  # one home: pyproject.toml's [project] version
except _metadata.PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "Camera",
    "CameraIntrinsics",
    "ConfigError",
    "Detections",
    "Frame",
    "InputError",
    "Odometry",
    "Pose2D",
    "RowsightError",
    "Transform3D",
    "__version__",
]
