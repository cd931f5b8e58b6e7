"""Drawing a fertilizing stop: each plant's class, canopy circle, NDVI and fate, and the nozzle's cone paths.

Positions come in the robot frame (metres) and are projected through the tilted camera
(:mod:`rowsight.core.camera`): the canopy circle is drawn on the soil, so through a tilted camera it is an
ellipse, as the plant's footprint is. Nothing here decides anything — it draws what the characterizer, the
need rule and the cycle recorded.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.plants import Plants
from rowsight.viz.draw import CYAN, RED, WHITE, YELLOW, draw_hud, put_label

#: Colour per class name (BGR): green cabbages green, red cabbages magenta; small ones lighter.
CLASS_COLOURS: dict[str, tuple[int, int, int]] = {
    "cabbage": (60, 200, 60), "red_cabbage": (200, 60, 200),
    "small_cabbage": (150, 255, 150), "small_red_cabbage": (255, 150, 255),
}


def _polyline(camera: Camera, pts_robot_m: NDArray[np.float64]) -> NDArray[np.int32] | None:
    uv = camera.project(pts_robot_m)
    ok = np.isfinite(uv).all(axis=1)
    if ok.sum() < 2:
        return None
    return np.round(uv[ok]).astype(np.int32).reshape(-1, 1, 2)


def canopy_circle(xyz_m: Sequence[float], radius_m: float, n: int = 48) -> NDArray[np.float64]:
    """``(n, 3)`` points of a horizontal circle of *radius_m* around *xyz_m* (same frame, metres)."""
    a = np.linspace(0.0, 2 * np.pi, n)
    x, y, z = (float(v) for v in xyz_m)
    return np.column_stack([x + radius_m * np.cos(a), y + radius_m * np.sin(a), np.full(n, z)])


def draw_stop(image_bgr: NDArray[np.uint8], camera: Camera, plants: Plants, run_ids: Sequence[int],
              fate: Mapping[int, str], paths_robot_m: Sequence[NDArray[np.float64]] = (),
              hud: Sequence[str] = ()) -> NDArray[np.uint8]:
    """One stop's overlay.

    Args:
        image_bgr: ``(H, W, 3)`` the camera image (BGR).
        camera: The camera (robot frame).
        plants: The characterised plants (robot frame; ``data["radius_m"]``, optional ``"ndvi_mean"``).
        run_ids: ``(N,)`` each plant's run id (the plant map's).
        fate: Run id → what happened (``"fertilized"``, ``"not needed"``, a reason…): fertilized plants get a
            cyan ring, excluded ones a yellow label.
        paths_robot_m: Nozzle paths to draw, each ``(K, 3)`` robot-frame metres.
        hud: Lines for the heads-up text.

    Returns:
        A new annotated image.
    """
    out = image_bgr.copy()
    radius = plants.data.get("radius_m", 0.5 * plants.max_diameter_m)
    ndvi = plants.data.get("ndvi_mean")
    for i in range(len(plants)):
        name = plants.class_names[int(plants.class_ids[i])]
        colour = CLASS_COLOURS.get(name, WHITE)
        ring = _polyline(camera, canopy_circle(plants.xyz_m[i], float(radius[i])))
        if ring is not None:
            cv2.polylines(out, [ring], True, colour, 2, cv2.LINE_AA)
        pid = int(run_ids[i])
        what = fate.get(pid, "")
        if what == "fertilized" and ring is not None:
            cv2.polylines(out, [ring], True, CYAN, 4, cv2.LINE_AA)
        c = _polyline(camera, np.vstack([plants.xyz_m[i], plants.xyz_m[i]]))
        if c is not None:
            u, v = (int(w) for w in c[0, 0])
            cv2.drawMarker(out, (u, v), colour, cv2.MARKER_CROSS, 14, 2)
            label = f"#{pid} {name} R={100 * float(radius[i]):.1f}cm"
            if ndvi is not None and np.isfinite(ndvi[i]):
                label += f" NDVI {float(ndvi[i]):.2f}"
            put_label(out, label, (u + 8, v - 8), colour)
            if what and what != "fertilized":
                put_label(out, what, (u + 8, v + 14), YELLOW)
    for p in paths_robot_m:
        line = _polyline(camera, np.asarray(p, dtype=np.float64).reshape(-1, 3))
        if line is not None:
            cv2.polylines(out, [line], False, RED, 1, cv2.LINE_AA)
    if hud:
        draw_hud(out, list(hud))
    return out
