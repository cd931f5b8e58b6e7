"""Drawing a weeding patch: plants, keep-out volumes, the pick order and the tool over the top camera's image.

Colours follow the paper's Fig. 3: crops red, weeds green, weeds the planner excluded yellow. Positions come
in the gantry frame (metres) and are projected through the top camera (:mod:`rowsight.core.camera`); nothing
here decides anything — it draws what the plan and the cycle recorded.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.plants import Plants
from rowsight.io.weeding_run import keep_out_top_m
from rowsight.viz.draw import BLACK, CYAN, GREEN, RED, WHITE, YELLOW, draw_hud, put_label


def _px(camera: Camera, xyz: Sequence[float]) -> tuple[int, int] | None:
    uv = camera.project(np.asarray(xyz, dtype=np.float64).reshape(1, 3))[0]
    return None if not np.all(np.isfinite(uv)) else (round(float(uv[0])), round(float(uv[1])))


def _keep_out(img: NDArray[np.uint8], camera: Camera, box: Mapping[str, Any]) -> None:
    uv = camera.project(keep_out_top_m(box))
    if np.all(np.isfinite(uv)):
        cv2.polylines(img, [np.round(uv).astype(np.int32).reshape(-1, 1, 2)], True, RED, 1, cv2.LINE_AA)


def draw_plan(image_bgr: NDArray[np.uint8], camera: Camera, plants: Plants,
              plan: Mapping[str, Any]) -> NDArray[np.uint8]:
    """The plan over the top image: plant boxes by class, keep-outs, pick order and bins.

    Args:
        image_bgr: ``(H, W, 3)`` the top camera's image (BGR).
        camera: The top camera (gantry frame).
        plants: What perception found (their boxes are drawn).
        plan: ``plan.json``'s content (``targets``, ``excluded``, ``keep_out``; see :mod:`rowsight.io.weeding_run`).

    Returns:
        A new annotated image.
    """
    out = image_bgr.copy()
    excluded = {int(e["plant_id"]): str(e["reason"]) for e in plan.get("excluded", [])}
    for box in plan.get("keep_out", []):
        _keep_out(out, camera, box)
    for i, pid in enumerate(plants.ids):
        x1, y1, x2, y2 = plants.detections.xyxy[i].astype(int)
        colour = RED if plants.is_crop[i] else (YELLOW if int(pid) in excluded else GREEN)
        cv2.rectangle(out, (int(x1), int(y1)), (int(x2), int(y2)), colour, 2)
    prev = None
    for t in sorted(plan.get("targets", []), key=lambda t: int(t["order"])):
        p = _px(camera, t["pick_xyz_m"])
        if p is None:
            continue
        if prev is not None:
            cv2.arrowedLine(out, prev, p, CYAN, 1, cv2.LINE_AA, tipLength=0.03)
        put_label(out, str(int(t["order"]) + 1), (p[0] + 4, p[1] - 4), WHITE, 0.5)
        prev = p
    for xy in plan.get("bins_xy_m", []):
        p = _px(camera, (float(xy[0]), float(xy[1]), 0.0))
        if p is not None:
            cv2.drawMarker(out, p, WHITE, cv2.MARKER_SQUARE, 18, 2)
    return out


def cycle_frames(base_bgr: NDArray[np.uint8], camera: Camera, path_txyz_closed: NDArray[np.float64],
                 grasps: Sequence[Mapping[str, Any]], fps: float = 10.0,
                 speedup: float = 4.0) -> list[NDArray[np.uint8]]:
    """Frames of the cycle: the tool tip's path so far and each grasp, at *speedup* × real time.

    Args:
        base_bgr: The plan overlay (:func:`draw_plan`) to draw on.
        camera: The top camera.
        path_txyz_closed: ``(N, 5)`` ``(t_s, x, y, z, gripper_closed)`` samples.
        grasps: ``cycle.json``'s grasps (``xyz_m``, ``t_s``).
        fps: Frame rate of the video.
        speedup: Simulated seconds per video second. Raising it shortens the video.

    Returns:
        The frames (BGR, the base image's size).
    """
    if not len(path_txyz_closed):
        return [base_bgr.copy()]
    t_end = float(path_txyz_closed[-1, 0])
    times = np.arange(0.0, t_end + 1e-9, speedup / fps)
    uv = camera.project(path_txyz_closed[:, 1:4])
    ok = np.all(np.isfinite(uv), axis=1)
    frames = []
    trail = base_bgr.copy()
    last = 0
    for t in times:
        k = int(np.searchsorted(path_txyz_closed[:, 0], t, side="right"))
        seg = uv[last:k][ok[last:k]]
        if len(seg) > 1:
            cv2.polylines(trail, [np.round(seg).astype(np.int32).reshape(-1, 1, 2)], False, CYAN, 1, cv2.LINE_AA)
        last = max(k - 1, 0)
        frame = trail.copy()
        for g in grasps:
            if float(g["t_s"]) <= t:
                p = _px(camera, g["xyz_m"])
                if p is not None:
                    cv2.drawMarker(frame, p, WHITE, cv2.MARKER_TILTED_CROSS, 14, 2)
        i = min(k, len(uv) - 1)
        if ok[i]:
            closed = path_txyz_closed[i, 4] > 0.5
            centre = (round(float(uv[i, 0])), round(float(uv[i, 1])))
            cv2.circle(frame, centre, 9, BLACK, 3)
            cv2.circle(frame, centre, 9, RED if closed else WHITE, 2)
        picked = sum(1 for g in grasps if float(g["t_s"]) <= t)
        frames.append(draw_hud(frame, [f"t = {t:5.1f} s", f"grasps {picked}",
                                       f"tool z {path_txyz_closed[i, 3] * 1000:.0f} mm"]))
    return frames
