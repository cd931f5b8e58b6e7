"""The calibration picture: detected versus reprojected board corners and a per-view error bar chart (raster)."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.viz.draw import GREEN, RED, WHITE, put_label

GREY = (150, 150, 150)
#: How many times the reprojection error is drawn enlarged (an arrow from detected to reprojected).
ERROR_GAIN = 20.0


def draw_reprojection(image: NDArray[np.uint8], detected_px: NDArray[np.floating],
                      reprojected_px: NDArray[np.floating], title: str, scale: float = 1.0) -> NDArray[np.uint8]:
    """*image* (BGR or grey, possibly a thumbnail *scale* times the calibrated size) with each detected corner
    (green circle), its reprojection (red cross) and the error enlarged :data:`ERROR_GAIN` times (red line)."""
    out = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()
    det = np.asarray(detected_px, dtype=np.float64).reshape(-1, 2) * scale
    rep = np.asarray(reprojected_px, dtype=np.float64).reshape(-1, 2) * scale
    for d, r in zip(det, rep, strict=True):
        tip = d + (r - d) * ERROR_GAIN
        cv2.line(out, (round(d[0]), round(d[1])), (round(tip[0]), round(tip[1])), RED, 1, cv2.LINE_AA)
        cv2.circle(out, (round(d[0]), round(d[1])), 4, GREEN, 1, cv2.LINE_AA)
        cv2.drawMarker(out, (round(r[0]), round(r[1])), RED, cv2.MARKER_CROSS, 6, 1)
    put_label(out, title, (6, 18), WHITE)
    return out


def error_bars(names: Sequence[str], errors_px: Sequence[float], flagged: Sequence[bool], rms_px: float,
               width: int = 960, height: int = 260) -> NDArray[np.uint8]:
    """A bar chart image ``(height, width, 3)``: one bar per view (red when flagged), the overall RMS as a line."""
    img = np.full((height, width, 3), 255, np.uint8)
    left, right, top, bottom = 60, 12, 30, 50
    pw, ph = width - left - right, height - top - bottom
    e = np.asarray(errors_px, dtype=np.float64)
    vmax = max(float(e.max()) if len(e) else 0.0, rms_px, 1e-6) * 1.1
    cv2.putText(img, f"RMS reprojection error per view (px); overall {rms_px:.3f} px", (left, 20),
                cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    for k in range(5):
        v = vmax * k / 4
        y = top + ph - round(v / vmax * ph)
        cv2.line(img, (left, y), (left + pw, y), (225, 225, 225), 1)
        cv2.putText(img, f"{v:.2g}", (4, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (60, 60, 60), 1, cv2.LINE_AA)
    n = max(len(e), 1)
    bw = max(1, round(pw / n * 0.7))
    for i, (name, v, bad) in enumerate(zip(names, e, flagged, strict=True)):
        x = left + round((i + 0.15) * pw / n)
        h = round(v / vmax * ph)
        cv2.rectangle(img, (x, top + ph - h), (x + bw, top + ph), RED if bad else GREEN, -1)
        if n <= 40:
            label = name if len(name) <= 10 else name[:9] + "~"
            cv2.putText(img, label, (x, top + ph + 14 + 12 * (i % 2)), cv2.FONT_HERSHEY_SIMPLEX, 0.33, (0, 0, 0),
                        1, cv2.LINE_AA)
    y = top + ph - round(rms_px / vmax * ph)
    cv2.line(img, (left, y), (left + pw, y), GREY, 1, cv2.LINE_AA)
    cv2.rectangle(img, (left, top), (left + pw, top + ph), (120, 120, 120), 1)
    return img


def compose_figure(panels: Sequence[NDArray[np.uint8]], chart: NDArray[np.uint8], panel_px: int = 480
                   ) -> NDArray[np.uint8]:
    """Panels (each fitted into a *panel_px* square, the row as tall as the tallest) in one row above *chart*
    (resized to the row's width)."""
    smalls = []
    for p in panels:
        f = panel_px / max(p.shape[:2])
        smalls.append(cv2.resize(p, (max(1, round(p.shape[1] * f)), max(1, round(p.shape[0] * f))),
                                 interpolation=cv2.INTER_AREA))
    tile_h = max((s.shape[0] for s in smalls), default=0)
    tiles = []
    for small in smalls:
        tile = np.full((tile_h, panel_px, 3), 255, np.uint8)
        tile[: small.shape[0], : small.shape[1]] = small
        tiles.append(tile)
    if not tiles:
        return chart
    row = np.hstack(tiles)
    h = round(chart.shape[0] * row.shape[1] / chart.shape[1])
    return np.vstack([row, cv2.resize(chart, (row.shape[1], h), interpolation=cv2.INTER_AREA)])


__all__ = ["ERROR_GAIN", "compose_figure", "draw_reprojection", "error_bars"]
