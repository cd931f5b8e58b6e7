"""Write a :class:`~rowsight.sim.topdown.simulator.SimRun` as a MOTChallenge sequence folder.

Layout (frames are 1-based everywhere on disk, ``frame k`` is the run's ``index k-1``)::

    out_dir/
      img1/000001.jpg …      JPEG images
      gt/gt.txt              crops only: frame,id,left,top,width,height,1,1,visibility (rows less
                             visible than min_visibility left out; 0 keeps every plant in view)
      seqinfo.ini            MOTChallenge [Sequence] section
      poses.csv              frame,t_s,x_field_m,y_field_m,yaw_rad (true T_field_robot), then
                             x_camera_field_m,y_camera_field_m,yaw_camera_rad (camera centre, image-up)
      odometry.csv           frame,t_s,x_odom_m,y_odom_m,yaw_odom_rad,speed_mps (noisy wheel odometry)
      plants.csv             id,kind,x_field_m,y_field_m,radius_m,stage (crops and weeds)
      calib.yaml             OpenCV YAML with T_robot_camera
      sim.yaml               scenario, seed and the simulator configuration (to re-create the run)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
import yaml

from rowsight.core.config import to_mapping
from rowsight.core.errors import InputError
from rowsight.io.calibration import save_opencv_yaml
from rowsight.io.mot import MotRecords, SeqInfo, write_mot, write_seqinfo
from rowsight.io.odometry import OdometryTrack, write_odometry_csv

if TYPE_CHECKING:
    from rowsight.sim.topdown.simulator import SimRun


def _check_visibility(min_visibility: float) -> float:
    v = float(min_visibility)
    if not (0.0 <= v <= 1.0):
        raise InputError("min_visibility", "a visible fraction in [0, 1]", repr(min_visibility))
    return v


def gt_records(run: SimRun, min_visibility: float = 0.0) -> MotRecords:
    """The crops' ground truth of every frame as MOTChallenge records (class 1, score 1).

    Args:
        run: The run.
        min_visibility: Leave out boxes whose visible fraction (column 9: clipped area / full area) is
            below this. 0 (default) keeps every crop in view; MOTChallenge-style ground truth omits
            objects under about 0.3 visible, so a tracker box on a plant mostly cut by the image border
            then counts as a false positive.

    Raises:
        InputError: *min_visibility* outside ``[0, 1]``.
    """
    thr = _check_visibility(min_visibility)
    frames, ids, boxes, vis = [], [], [], []
    for i in range(len(run)):
        t = run.truth(i).crops()
        if thr > 0:
            t = t.select(t.visibility >= thr)
        frames.append(np.full(len(t), i + 1, dtype=np.int64))
        ids.append(t.ids)
        boxes.append(t.xyxy)
        vis.append(t.visibility)
    if not frames or sum(len(f) for f in frames) == 0:
        return MotRecords.empty()
    n = sum(len(f) for f in frames)
    return MotRecords(
        np.concatenate(frames),
        np.concatenate(ids),
        np.concatenate(boxes).reshape(n, 4),
        np.ones(n),
        np.ones(n, dtype=np.int64),
        np.concatenate(vis),
    )


def _write_csv(path: Path, header: str, rows: list[str]) -> None:
    path.write_text(header + "\n" + "".join(r + "\n" for r in rows))


def write_sequence(
    run: SimRun,
    out_dir: str | Path,
    progress: Callable[[int], None] | None = None,
    *,
    jpeg_quality: int = 90,
    name: str | None = None,
    min_visibility: float = 0.0,
    extra_meta: dict[str, object] | None = None,
    write_images: bool = True,
) -> Path:
    """Render every frame of *run* and write the sequence folder (see the module docs).

    Args:
        run: The run.
        out_dir: Folder to write (created; existing files of the same names are replaced).
        progress: Called with the number of frames written so far after each frame.
        jpeg_quality: JPEG quality 1-100; higher → larger files, fewer artefacts.
        name: Sequence name in ``seqinfo.ini`` (default: the folder name).
        min_visibility: ``gt.txt`` leaves out boxes less visible than this (see :func:`gt_records`);
            recorded in ``sim.yaml``.
        extra_meta: More entries for ``sim.yaml`` (e.g. the look seed a config was drawn from).
        write_images: ``False`` renders nothing and leaves ``img1/`` to the caller (one that already
            encoded the frames, e.g. a benchmark scoring the very JPEGs it saves); *progress* is then
            not called.

    Returns:
        The folder.

    Raises:
        InputError: A JPEG quality outside 1-100, a visibility outside 0-1, or the folder cannot be
            written.
    """
    if not 1 <= int(jpeg_quality) <= 100:
        raise InputError("jpeg_quality", "an integer in 1-100", repr(jpeg_quality))
    min_visibility = _check_visibility(min_visibility)
    out = Path(out_dir)
    img_dir = out / "img1"
    try:
        img_dir.mkdir(parents=True, exist_ok=True)
        (out / "gt").mkdir(exist_ok=True)
    except OSError as exc:
        raise InputError(out, "a writable output folder", exc.strerror or str(exc)) from None
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
    for i in range(len(run) if write_images else 0):
        ok, buf = cv2.imencode(".jpg", run.render(i), params)
        if not ok:  # pragma: no cover - OpenCV always encodes uint8 BGR
            raise InputError(img_dir / f"{i + 1:06d}.jpg", "a JPEG-encodable image", "an encoder failure")
        (img_dir / f"{i + 1:06d}.jpg").write_bytes(buf.tobytes())
        if progress is not None:
            progress(i + 1)

    k = run.camera.intrinsics
    write_mot(out / "gt" / "gt.txt", gt_records(run, min_visibility), kind="gt")
    write_seqinfo(
        out / "seqinfo.ini",
        SeqInfo(
            name or out.resolve().name, len(run), k.width_px, k.height_px, run.frame_rate_hz, "img1", ".jpg"
        ),
    )
    tr = run.trajectory
    Tc = run.camera.T_robot_camera
    cam_xy = Tc.t_m[:2]
    # yaw of the image "up" direction: the camera's -y axis expressed in the robot frame
    up = -Tc.R[:2, 1]
    cam_yaw = math.atan2(up[1], up[0])
    rows = []
    for i in range(len(tr)):
        pose = tr.pose(i)
        cx, cy = pose.apply(cam_xy[None, :])[0]
        rows.append(
            f"{i + 1},{tr.t_s[i]:.6f},{pose.x_m:.6f},{pose.y_m:.6f},{pose.yaw_rad:.6f},"
            f"{cx:.6f},{cy:.6f},{math.remainder(pose.yaw_rad + cam_yaw, math.tau):.6f}"
        )
    _write_csv(
        out / "poses.csv",
        "frame,t_s,x_field_m,y_field_m,yaw_rad,x_camera_field_m,y_camera_field_m,yaw_camera_rad",
        rows,
    )
    od = run.odometry
    write_odometry_csv(
        out / "odometry.csv",
        OdometryTrack(np.arange(1, len(tr) + 1), tr.t_s, od.x_m, od.y_m, od.yaw_rad, od.speed_mps),
    )
    p = run.plants
    kinds = p.kind
    _write_csv(
        out / "plants.csv",
        "id,kind,x_field_m,y_field_m,radius_m,stage",
        [
            f"{p.ids[i]},{kinds[i]},{p.x_field_m[i]:.5f},{p.y_field_m[i]:.5f},{p.radius_m[i]:.5f},{p.stage[i]}"
            for i in range(len(p))
        ],
    )
    save_opencv_yaml(run.camera, out / "calib.yaml")
    meta: dict[str, object] = {"scenario": run.scenario, "seed": run.seed, "frames": len(run)}
    meta["min_visibility"] = min_visibility
    meta.update(extra_meta or {})
    meta["config"] = to_mapping(run.config)
    (out / "sim.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    return out
