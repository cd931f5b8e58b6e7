"""``rowsight vo`` and ``rowsight eval vo``: monocular visual odometry of a forward camera to a TUM file.

:func:`run_vo` reads frames from any source :func:`rowsight.io.sources.open_source` opens (a video, an image
folder, or a corridor sequence folder with ``rgb/`` and ``scene.json``), runs
:class:`rowsight.nav.vo.MonocularVO` and writes the robot base_link pose per frame as a TUM trajectory
(``t x y z qx qy qz qw``; metres in the default ground mode) atomically. :func:`run_eval_vo` scores a TUM
estimate against a TUM ground truth (:func:`rowsight.eval.vo.evaluate_vo`).
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rowsight.apps.common import find_camera
from rowsight.core.camera import MIN_FORWARD_DEPRESSION_DEG
from rowsight.core.config import from_mapping, load_yaml
from rowsight.core.errors import InputError
from rowsight.core.files import write_text_atomic
from rowsight.core.trajectory import Trajectory
from rowsight.eval.vo import evaluate_vo
from rowsight.io.bags.source import BagTopics
from rowsight.io.overlay import FrameResults, t_ns_of
from rowsight.io.sources import open_source
from rowsight.io.tum import read_tum, write_tum
from rowsight.nav.vo import MonocularVO, VOConfig

Progress = Callable[[int, int | None], None]


def load_vo_config(path: Path | None) -> VOConfig:
    """A :class:`VOConfig` from a YAML file (its keys at the top level or under ``vo:``); defaults for ``None``.

    Raises:
        ConfigError: Unreadable YAML, an unknown key or a value out of range (one line naming the file).
    """
    if path is None:
        return VOConfig()
    data = load_yaml(path)
    block = data["vo"] if isinstance(data.get("vo"), dict) else data
    return from_mapping(VOConfig, block, where=f"{path}: vo" if block is not data else str(path))


def _resolve_source(source: Path, fps: float | None) -> tuple[Path, float | None]:
    """A corridor sequence folder (``scene.json`` + ``rgb/``) → its ``rgb/`` and, unless given, its fps."""
    scene = source / "scene.json"
    if source.is_dir() and scene.is_file() and (source / "rgb").is_dir():
        if fps is None:
            try:
                value = json.loads(scene.read_text(encoding="utf-8")).get("fps")
            except (OSError, ValueError, AttributeError):
                value = None
            if isinstance(value, int | float) and math.isfinite(value) and value > 0:
                fps = float(value)
        return source / "rgb", fps
    return source, fps


def run_vo(source: Path, camera_path: Path | None, out_path: Path, *, fps: float | None = None,
           config_path: Path | None = None, progress: Progress | None = None, topics: BagTopics | None = None,
           on_frame: Callable[[FrameResults], None] | None = None) -> str:
    """Run visual odometry over *source* and write the TUM trajectory to *out_path*.

    Args:
        source: Video file, image folder or corridor sequence folder.
        camera_path: Calibration YAML with ``T_robot_camera`` (the forward camera; 3° minimum depression);
            ``None``: a bag's ``CameraInfo`` with its ``/tf_static`` mounting, else ``calib.yaml`` beside the
            source (:func:`rowsight.apps.common.find_camera`), else a one-line refusal: VO never guesses the
            camera's height and pitch, which give its metric scale.
        out_path: TUM file to write (robot base_link poses in ``odom``; the first frame is the origin).
        fps: Frame rate for the timestamps (``t = frame / fps``); default: the source's own (a video's
            container rate, a sequence's ``scene.json``), else 30 Hz.
        config_path: Optional YAML with :class:`VOConfig` keys (top level or under ``vo:``).
        progress: Called as ``progress(done, total)`` after each frame.
        topics: A ROS bag source's topics (its images' time stamps are the frames'; *fps* only sets the nominal
            rate).
        on_frame: A sink given each frame's image and VO pose (frame ``odom``; a bag, the live view).

    Returns:
        A one-line summary (frames, lost frames and why, skipped undecodable frames, path length).

    Raises:
        InputError: Missing or unusable source, an invalid calibration, images of another size than the
            calibration (one line naming both sizes), or no decodable frame.
        ConfigError: A bad config file.
    """
    source, out_path = Path(source), Path(out_path)
    config = load_vo_config(config_path)
    src_path, fps = _resolve_source(source, fps)
    camera, found_at = find_camera(source, camera_path, min_depression_deg=MIN_FORWARD_DEPRESSION_DEG, topics=topics)
    if camera is None:
        raise InputError(source, "a camera calibration with T_robot_camera (--camera calib.yaml, calib.yaml beside "
                         "the source, or a bag's CameraInfo with its /tf_static mounting)", "none")
    camera_path = found_at if found_at is not None else source
    vo = MonocularVO(config, camera)
    t_list: list[float] = []
    mats: list[np.ndarray] = []
    lost: Counter[str] = Counter()
    w, h = camera.intrinsics.size
    with open_source(src_path, frame_rate_hz=fps, topics=topics) as src:
        total = src.num_frames
        for k, frame in enumerate(src):
            if k == 0 and frame.image.shape[:2] != (h, w):
                raise InputError(camera_path, f"a calibration for the images' size "
                                 f"{frame.image.shape[1]}x{frame.image.shape[0]} px ({src_path})",
                                 f"one for {w}x{h} px")
            step = vo.process(frame.image, frame.t_s)
            if not step.ok and k > 0:
                lost[step.reason.split(" (")[0]] += 1
            t_list.append(frame.t_s)
            mats.append(step.T_world_robot.matrix())
            if on_frame is not None:
                on_frame(FrameResults(k + 1, t_ns_of(frame.t_s), frame.image, T_field_robot=step.pose2d,
                                      pose_frame="odom"))
            if progress is not None:
                progress(k + 1, total)
        stats = src.stats
    if not mats:
        raise InputError(src_path, "at least one decodable frame", f"none ({stats.undecodable} undecodable)")
    traj = Trajectory.from_matrices(np.asarray(t_list), np.stack(mats), frame="odom", body="base_link")
    write_tum(traj, out_path)
    why = ", ".join(f"{n} {r}" for r, n in lost.most_common()) or "none"
    return (f"{out_path}: {len(traj)} poses over {traj.path_length_m:.2f} "
            f"{'m' if config.mode == 'ground' else 'unit steps (scale-less paper mode)'}; "
            f"lost frames: {why}; skipped {stats.undecodable} undecodable frame(s)")


def run_eval_vo(est_path: Path, gt_path: Path, json_out: Path | None = None, report: Path | None = None,
                command: str = "") -> dict[str, Any]:
    """Score a TUM estimate against a TUM ground truth (``rowsight eval vo EST GT [--json OUT] [--report HTML]``;
    the report shows *command*).

    Returns:
        :meth:`rowsight.eval.vo.VOMetrics.as_dict` plus ``passes`` (the issue's floors).

    Raises:
        InputError: A missing or malformed TUM file, or trajectories that do not overlap in time.
    """
    est, gt = read_tum(est_path), read_tum(gt_path)
    metrics = evaluate_vo(est, gt)
    out: dict[str, Any] = {**metrics.as_dict(), "passes": metrics.passes()}
    if json_out is not None:
        clean = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}
        write_text_atomic(json_out, json.dumps(clean, indent=1) + "\n", "the VO metrics")
    if report is not None:
        from rowsight.apps.eval_reports import write_vo_report

        write_vo_report(report, est, gt, out, est_path=Path(est_path), gt_path=Path(gt_path), command=command)
    return out
