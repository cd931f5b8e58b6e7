"""Drawing helpers: annotate images with detections and tracks (returns new images)."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.detections import Detections
from rowsight.core.tracks import Tracks

# The palette's one home is rowsight.io.overlay (the bag and live-view sinks use it too); re-exported here.
from rowsight.io.overlay import BLACK as BLACK
from rowsight.io.overlay import CYAN as CYAN
from rowsight.io.overlay import GREEN as GREEN
from rowsight.io.overlay import RED as RED
from rowsight.io.overlay import WHITE as WHITE
from rowsight.io.overlay import YELLOW as YELLOW
from rowsight.io.overlay import id_rgb


def id_color(track_id: int) -> tuple[int, int, int]:
    """A stable, well-separated BGR colour for an id (:func:`rowsight.io.overlay.id_rgb`, the one home of id
    colours, shared with the bag and live-view sinks)."""
    r, g, b = id_rgb(track_id)
    return (b, g, r)


def put_label(img: NDArray[np.uint8], text: str, org: tuple[int, int], color: tuple[int, int, int],
              scale: float = 0.6) -> None:
    """Text with a dark background box at *org* (top-left), drawn in place on *img*."""
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x, y = int(org[0]), int(org[1])
    y = max(y, h + 2)
    cv2.rectangle(img, (x, y - h - 3), (x + w + 4, y + base - 1), BLACK, -1)
    cv2.putText(img, text, (x + 2, y - 1), cv2.FONT_HERSHEY_SIMPLEX, scale, color, 1, cv2.LINE_AA)


def draw_mask(image: NDArray[np.uint8], mask: NDArray[np.bool_], color: tuple[int, int, int] = GREEN,
              alpha: float = 0.35) -> NDArray[np.uint8]:
    """Blend *color* over the pixels of *mask* ``(H, W)``; returns a new image."""
    out = image.copy()
    if mask.any():
        tint = np.empty_like(out)
        tint[:] = color
        blended = cv2.addWeighted(out, 1.0 - alpha, tint, alpha, 0.0)
        out[mask] = blended[mask]
    return out


def draw_detections(image: NDArray[np.uint8], detections: Detections, color: tuple[int, int, int] = GREEN,
                    show_scores: bool = False) -> NDArray[np.uint8]:
    """Boxes (and masks if present) of *detections* on a copy of *image*."""
    has_masks = detections.masks is not None and len(detections) > 0
    out = draw_mask(image, detections.union_mask()) if has_masks else image.copy()
    for i, (x1, y1, x2, y2) in enumerate(detections.xyxy.astype(int)):
        cv2.rectangle(out, (x1, y1), (x2, y2), color, 2)
        if show_scores:
            put_label(out, f"{detections.scores[i]:.2f}", (x1, y1), color, 0.5)
    return out


def draw_tracks(image: NDArray[np.uint8], tracks: Tracks, treated: set[int] | None = None) -> NDArray[np.uint8]:
    """Boxes coloured by id with id labels; ids in *treated* get a filled marker. Predicted boxes dashed."""
    out = image.copy()
    for i, tid in enumerate(tracks.ids.tolist()):
        x1, y1, x2, y2 = (int(v) for v in tracks.xyxy[i])
        color = id_color(tid)
        predicted = tracks.det_index[i] < 0
        if predicted:
            for k in range(x1, x2, 12):
                cv2.line(out, (k, y1), (min(k + 6, x2), y1), color, 2)
                cv2.line(out, (k, y2), (min(k + 6, x2), y2), color, 2)
            for k in range(y1, y2, 12):
                cv2.line(out, (x1, k), (x1, min(k + 6, y2)), color, 2)
                cv2.line(out, (x2, k), (x2, min(k + 6, y2)), color, 2)
        else:
            cv2.rectangle(out, (x1, y1), (x2, y2), color, 2)
        label = f"#{tid}"
        if treated is not None and tid in treated:
            cv2.circle(out, ((x1 + x2) // 2, (y1 + y2) // 2), 7, CYAN, -1)
            label += " sprayed"
        put_label(out, label, (x1, y1), color, 0.55)
    return out


def draw_hud(image: NDArray[np.uint8], lines: list[str]) -> NDArray[np.uint8]:
    """Status lines in the top-left corner, drawn on a copy."""
    out = image.copy()
    for k, text in enumerate(lines):
        put_label(out, text, (8, 24 + 24 * k), WHITE, 0.6)
    return out


def draw_boom(image: NDArray[np.uint8], nozzles: list[int], open_nozzles: dict[int, int],
              faulted: bool = False) -> NDArray[np.uint8]:
    """A strip at the bottom of a copy of *image*: one cell per nozzle, lit while its valve is open."""
    out = image.copy()
    h, w = out.shape[:2]
    n = max(len(nozzles), 1)
    cell = w // n
    y0 = h - 34
    cv2.rectangle(out, (0, y0), (w, h), BLACK, -1)
    # nozzle 0 is the leftmost on the robot (largest y): draw left to right
    for k, nz in enumerate(nozzles):
        x0 = k * cell + 4
        on = nz in open_nozzles
        color = CYAN if on else (70, 70, 70)
        cv2.rectangle(out, (x0, y0 + 5), (x0 + cell - 8, h - 5), color, -1 if on else 2)
        label = f"nozzle {nz}" + (f" #{open_nozzles[nz]}" if on and open_nozzles[nz] >= 0 else "")
        put_label(out, label, (x0 + 4, h - 8), WHITE, 0.45)
    if faulted:
        put_label(out, "VALVE FAULT: spraying stopped", (8, y0 - 8), RED, 0.6)
    return out
