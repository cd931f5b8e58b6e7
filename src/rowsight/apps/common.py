"""Shared plumbing for the application pipelines: progress callbacks, run summaries, the camera an
application acts on (never a silent guess), and the detector and tracker it builds."""

from __future__ import annotations

import dataclasses
import inspect
import json
import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rowsight.core.camera import Camera
from rowsight.core.errors import ConfigError, InputError
from rowsight.core.files import write_text_atomic
from rowsight.io.bags import is_bag
from rowsight.io.calibration import load_camera
from rowsight.io.feed import FrameDetector, FrameFeed

#: The detector an application runs when there is no detection file (``track``, ``spray``, later ``weed``).
DEFAULT_DETECTOR = "crops"
#: Frames the applications' feed decodes and detects ahead in a worker thread (overlapping the tracker).
FEED_PREFETCH = 2
#: Calibration files looked for beside a sequence, in this order.
CALIBRATION_FILES: tuple[str, ...] = ("calib.yaml", "camera.yaml", "camera_info.yaml")
#: Bounds of ``--assume-camera``: height above the ground (m) and focal length (px).
ASSUME_HEIGHT_M = (0.05, 20.0)
ASSUME_FOCAL_PX = (10.0, 100_000.0)

if TYPE_CHECKING:
    from rowsight.io.bags.source import BagTopics

Warn = Callable[[str], None]
"""Called with a one-line warning the user must see (the CLI prints it on stderr)."""


class GeometryWarning(UserWarning):
    """The camera geometry was assumed, not calibrated."""


def warn_user(message: str) -> None:
    """Default :data:`Warn`: a Python warning (shown on stderr unless filtered)."""
    warnings.warn(message, GeometryWarning, stacklevel=3)

Progress = Callable[[int, int | None], None]
"""Called as ``progress(done, total)`` after each unit of work (total ``None`` when unknown)."""


def no_progress(done: int, total: int | None) -> None:
    return None


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, Path):
        return str(v)
    return v


def write_json(path: str | Path, data: dict[str, Any]) -> None:
    """Write *data* as pretty JSON atomically (NaN → null, numpy scalars → Python)."""
    write_text_atomic(path, json.dumps(_plain(data), indent=2, sort_keys=False) + "\n", "the summary")


def find_camera(source: Path, camera: str | Path | None, *, min_depression_deg: float | None = None,
                topics: BagTopics | None = None, warn: Warn = warn_user) -> tuple[Camera | None, Path | None]:
    """The camera from *camera* (a calibration YAML), else a bag's CameraInfo with its ``/tf_static`` chain
    (:func:`rowsight.io.bags.camera_info.bag_camera`), else the sequence's own calibration file.

    Args:
        min_depression_deg: Passed to :func:`~rowsight.io.calibration.load_camera` (navigation's forward cameras
            pass :data:`~rowsight.core.camera.MIN_FORWARD_DEPRESSION_DEG`; ``None``: the downward default).
        topics: A bag's topics (its image topic picks the CameraInfo beside it).
        warn: Told when a bag's CameraInfo has no ``/tf_static`` chain to the robot (intrinsics only: no camera).

    Returns:
        The camera (``None`` when there is no calibration) and the file it came from.

    Raises:
        InputError: The calibration file is malformed (a broken calibration never falls back on a guess).
    """
    if camera is not None:
        return load_camera(camera, min_depression_deg=min_depression_deg), Path(camera)
    if is_bag(source):
        from rowsight.io.bags.camera_info import bag_camera

        found = bag_camera(source, topics, min_depression_deg=min_depression_deg)
        if found is not None and found.camera is not None:
            return found.camera, source
        if found is not None:
            warn(f"{source}: {found.topic} gives the intrinsics, but {found.note}: no T_robot_camera, so no camera "
                 "from the bag")
    folder = source if source.is_dir() else source.parent
    for name in CALIBRATION_FILES:
        p = folder / name
        if p.is_file():
            return load_camera(p, min_depression_deg=min_depression_deg), p
    return None, None


def parse_assume_camera(text: str) -> tuple[float, float]:
    """``"HEIGHT_M,FOCAL_PX"`` → ``(height_m, focal_px)``, both finite and within plausible bounds.

    Raises:
        InputError: Not two numbers, or out of bounds.
    """
    parts = [s.strip() for s in str(text).split(",")]
    try:
        h, f = (float(parts[0]), float(parts[1])) if len(parts) == 2 else (math.nan, math.nan)
    except ValueError:
        h = f = math.nan
    if not (math.isfinite(h) and math.isfinite(f)):
        raise InputError("--assume-camera", "HEIGHT_M,FOCAL_PX (e.g. 1.5,1280)", repr(text))
    if not ASSUME_HEIGHT_M[0] <= h <= ASSUME_HEIGHT_M[1]:
        raise InputError("--assume-camera", f"a camera height in {ASSUME_HEIGHT_M[0]}..{ASSUME_HEIGHT_M[1]} m",
                         f"{h:g} m")
    if not ASSUME_FOCAL_PX[0] <= f <= ASSUME_FOCAL_PX[1]:
        raise InputError("--assume-camera", f"a focal length in {ASSUME_FOCAL_PX[0]:g}..{ASSUME_FOCAL_PX[1]:g} px",
                         f"{f:g} px")
    return h, f


@dataclass(frozen=True)
class CameraChoice:
    """The camera an application uses and where it came from.

    Attributes:
        camera: The camera, or ``None`` (a tracker then assumes the reference rig; only ``track`` allows it).
        origin: ``"file"`` (a calibration file), ``"given"`` (a :class:`Camera` object), ``"assumed"``
            (``--assume-camera``) or ``"none"``.
        path: The calibration file, for ``"file"``.
    """

    camera: Camera | None
    origin: str
    path: Path | None = None


def resolve_camera(source: Path, feed: FrameFeed, camera: str | Path | Camera | None, assume: str | None,
                   *, acts: bool, warn: Warn = warn_user) -> CameraChoice:
    """The camera geometry of a run, never guessed silently.

    Args:
        source: The sequence (its folder is searched for :data:`CALIBRATION_FILES`).
        feed: The run's feed (the image size of an assumed camera comes from it).
        camera: A calibration YAML or a :class:`Camera`; ``None`` searches beside *source*.
        assume: ``"HEIGHT_M,FOCAL_PX"`` of a nadir camera to assume when there is no calibration.
        acts: The command acts on the world (``spray``): no calibration and no *assume* is refused.
        warn: Where a visible warning goes (``track`` without a calibration).

    Raises:
        InputError: A malformed calibration or ``--assume-camera``; no calibration for a command that acts; an
            assumed camera for a detections-only source without ``seqinfo.ini`` (no image size).
    """
    if isinstance(camera, Camera):
        return CameraChoice(_fit_image_size(camera, feed, source, warn), "given")
    cam, path = find_camera(source, camera, topics=feed.topics, warn=warn)
    if cam is not None:
        if assume is not None:
            warn(f"{path}: calibrated camera used; --assume-camera {assume} ignored")
        return CameraChoice(_fit_image_size(cam, feed, source, warn), "file", path)
    if assume is None:
        where = ", ".join(CALIBRATION_FILES)
        if is_bag(source):
            where = f"the bag's CameraInfo with a /tf_static mounting, {where}"
        if acts:
            raise InputError(source, f"a camera calibration ({where} beside the sequence, or --camera) — a "
                             "sprayer never acts on guessed geometry; or pass --assume-camera HEIGHT_M,FOCAL_PX",
                             "none")
        warn(f"{source}: no camera calibration ({where} or --camera): assuming the reference rig (downward "
             "camera at 1.5 m, 1280 px focal length); field positions are only as good as that guess")
        return CameraChoice(None, "none")
    height_m, focal_px = parse_assume_camera(assume)
    size = feed.image_size
    if size is None:
        raise InputError(source, "a seqinfo.ini with imWidth and imHeight (the image size of the assumed "
                         "camera) for a source without images", "none")
    warn(f"{source}: assuming a downward camera at {height_m:g} m with a {focal_px:g} px focal length "
         f"({size[0]}x{size[1]} px), as --assume-camera asked")
    return CameraChoice(Camera.nadir(height_m=height_m, width_px=size[0], height_px=size[1], fx_px=focal_px),
                        "assumed")


def _fit_image_size(camera: Camera, feed: FrameFeed, source: Path, warn: Warn) -> Camera:
    """The camera for the feed's images: unchanged when the sizes agree, scaled (with a visible warning) when
    the images are a resized view of the calibrated size; another aspect ratio is refused
    (``CalibrationError``: a calibration of another camera or sensor mode)."""
    size = feed.image_size
    if size is None:
        return camera
    message = camera.check_image_size(size[0], size[1], where=source)
    if message is None:
        return camera
    warn(message + "; using the scaled calibration")
    return camera.scaled_to(size[0], size[1])


#: Why a detector may lack an option, for :func:`check_detector_options`' messages.
_OPTION_NOTES = {"crop": "it tells no species apart", "model": "it has no model file"}


def _takes_camera(name: str) -> bool:
    from rowsight.detect.base import DETECTORS, load_builtin_detectors

    load_builtin_detectors()
    return "camera" in inspect.signature(DETECTORS.get(name)).parameters


def detector_fields(name: str) -> tuple[str, ...]:
    """The configuration keys of a registered detector (its config dataclass's fields)."""
    from rowsight.apps.settings import component_classes

    _, cfg_cls = component_classes("detector", name)
    return tuple(f.name for f in dataclasses.fields(cfg_cls))


def check_detector_options(name: str, options: Mapping[str, Any], flags: Mapping[str, str] | None = None) -> None:
    """Refuse options a detector does not have, in one line naming the option's command-line flag.

    Args:
        name: A registered detector name.
        options: Configuration keys to set (``{"model": "m.onnx", "crop": "carrot"}``).
        flags: The command-line flag of each key, for messages (``{"crop": "--crop"}``).

    Raises:
        ConfigError: ``"--crop: the 'vegetation' detector has no option 'crop' (it tells no species apart);
            detectors that have it: onnx"``.
    """
    from rowsight.detect.base import DETECTORS

    check_detector_name(name)
    fields = detector_fields(name)
    for key in options:
        if key in fields:
            continue
        having = [n for n in DETECTORS.names() if key in detector_fields(n)]
        note = f" ({_OPTION_NOTES[key]})" if key in _OPTION_NOTES else ""
        flag = (flags or {}).get(key, key)
        raise ConfigError(f"{flag}: the {name!r} detector has no option {key!r}{note}; detectors that have it: "
                          f"{', '.join(having) or 'none'}")



def build_detector(detector: str | FrameDetector | None, camera: Camera | None,
                   config: str | Path | None = None, options: Mapping[str, Any] | None = None,
                   flags: Mapping[str, str] | None = None) -> FrameDetector:
    """The detector a feed runs on images: an instance as given, else a registered name (default
    :data:`DEFAULT_DETECTOR`) built with the camera when it takes one, configured by *config* and then by
    *options* (configuration keys set on top, e.g. from command-line flags: checked with
    :func:`check_detector_options`, their bounds by the config dataclass)."""
    if detector is not None and not isinstance(detector, str):
        return detector
    from rowsight.apps.settings import build_component, component_config, registry
    from rowsight.detect.base import create_detector

    name = detector or DEFAULT_DETECTOR
    kw = {"camera": camera} if _takes_camera(name) else {}
    if options:
        check_detector_options(name, options, flags)
        cfg = dataclasses.replace(component_config("detector", name, config), **options)
        built: FrameDetector = registry("detector").build(name, cfg, **kw)
        return built
    det: FrameDetector = create_detector(name, **kw) if config is None else build_component(
        "detector", name, config, **kw)
    return det


def detector_choice(detector: str | None, config: str | Path | None, options: Mapping[str, Any],
                    flags: Mapping[str, str] | None = None) -> str | FrameDetector | None:
    """An application's ``detector`` argument for command-line choices.

    Without *options*, the name (the application builds it with its camera, configured by *config*). With them
    (``--model`` …), the detector built now, through the registry like any other (:func:`build_detector`): a
    bad model is refused before any frame is read. Options go only to detectors that take no camera.

    Raises:
        ConfigError: An unknown detector, an option it does not have, or options for a detector that needs the
            run's camera (set them in the ``--config`` file instead).
    """
    if not options:
        return detector
    name = detector or DEFAULT_DETECTOR
    check_detector_options(name, options, flags)
    if _takes_camera(name):
        first = next(iter(options))
        raise ConfigError(f"{(flags or {}).get(first, first)}: the {name!r} detector takes the run's camera; set "
                          "its options in the --config file")
    return build_detector(name, None, config, options)


def build_tracker(name: str, camera: Camera | None, config: str | Path | None = None) -> Any:
    """A registered tracker, configured by *config* (the layout of ``configs/default.yaml``)."""
    from rowsight.track.base import create_tracker

    if config is None:
        return create_tracker(name, camera=camera)
    from rowsight.apps.settings import build_component

    return build_component("tracker", name, config, camera=camera)


def check_detector_name(name: str | None) -> None:
    """Refuse an unknown detector name early (before any frame is read)."""
    if name is None:
        return
    from rowsight.detect.base import DETECTORS, load_builtin_detectors

    load_builtin_detectors()
    if name not in DETECTORS:
        raise ConfigError(f"unknown detector {name!r}; known: {', '.join(DETECTORS.names())}")
