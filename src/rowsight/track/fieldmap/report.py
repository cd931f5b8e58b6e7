"""The field-map tracker's output step: which plants are reported in a frame, with which box."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from rowsight.core.detections import Detections
from rowsight.core.tracks import Tracks
from rowsight.track.fieldmap.config import ReportConfig
from rowsight.track.fieldmap.frame_view import FrameView
from rowsight.track.fieldmap.geometry import visible_fraction
from rowsight.track.fieldmap.plant_map import PlantMap

#: A plant is filled in (reported without a detection) only when predicted at least this much in view.
_FILL_VISIBILITY = 0.6
#: Size observations a plant needs before its map box replaces the detection's.
_REFINE_AFTER = 3
#: Matched frames after which a plant seen only cut by the border may be filled in.
_FILL_PARTIAL_AFTER = 5
#: Score of a filled-in (predicted) box.
_FILL_SCORE = 0.5

BoxPredictor = Callable[[NDArray[np.int64], NDArray[np.float64]], NDArray[np.float64]]


def report_tracks(m: PlantMap, cfg: ReportConfig, v: FrameView, det_to_row: NDArray[np.int64],
                  cand: NDArray[np.int64], px_now: NDArray[np.float64], detections: Detections,
                  pose_ok: bool, predicted_boxes: BoxPredictor) -> Tracks:
    """The confirmed plants in view as :class:`Tracks`.

    A plant matched to a detection is reported with the detection's box, or (``refine_boxes``) the map's
    box once its size is known — except at the image border, where the detection's partial box is blended
    in by ``border_blend``. A confirmed plant the detector missed is filled in with its predicted box when
    it is well inside the image and usually detected. Every box is clipped to the image (the visible part);
    plants whose predicted box is less than ``min_visibility`` inside the image are not reported. The
    ``visibility`` data column holds that fraction. A plant's class (``Tracks.class_ids``) is that of its latest
    matched detection, recorded here in the map for every row matched this frame (a filled-in box keeps it).

    Args:
        m: The plant map.
        cfg: Reporting settings.
        v: This frame's view.
        det_to_row: ``(K,)`` map row of each detection, or −1.
        cand: Map rows near the view this frame.
        px_now: ``(R, 2)`` pixel position of each map row's plant now (NaN where unknown).
        detections: This frame's detections.
        pose_ok: Whether the pose was registered this frame (fill-ins need it).
        predicted_boxes: ``(rows, px) -> (N, 4)`` full boxes of map rows at pixel positions.
    """
    W, H = v.width_px, v.height_px
    di = np.flatnonzero(det_to_row >= 0)
    rows = det_to_row[di]
    m.class_id[rows] = detections.class_ids[di]
    keep = m.ids[rows] >= 0
    d_arr, r_arr = di[keep].astype(np.int64), rows[keep].astype(np.int64)
    if cfg.fill_missing and pose_ok and len(cand):
        vis_c = visible_fraction(predicted_boxes(cand, px_now[cand]), W, H)
        # plants with a known size, or seen often enough (cut by the border so far: a side lane)
        known = (m.n_size[cand] >= _REFINE_AFTER) | (m.hits[cand] >= _FILL_PARTIAL_AFTER)
        c = cand[(vis_c >= _FILL_VISIBILITY) & (m.ids[cand] >= 0) & (m.last_frame[cand] != v.frame) & known]
        ratio = m.hits[c] / np.maximum(m.in_view[c], 1)
        c = c[(ratio >= cfg.min_detection_ratio) & (m.filled[c] < cfg.max_fill_frames) & (m.hits[c] >= 3)]
        if len(c):
            m.filled[c] += 1
            r_arr = np.concatenate([r_arr, c])
            d_arr = np.concatenate([d_arr, np.full(len(c), -1, dtype=np.int64)])
    if len(r_arr) == 0:  # the same columns as any other frame
        return Tracks(np.zeros(0, np.int64), np.zeros((0, 4)), data={
            "radius_m": np.zeros(0), "hits": np.zeros(0, np.int64), "filled": np.zeros(0, bool),
            "visibility": np.zeros(0)})
    px = px_now[r_arr]
    boxes = predicted_boxes(r_arr, px)
    use_det = d_arr >= 0
    det_boxes = detections.xyxy[np.maximum(d_arr, 0)]
    refine = (m.n_size[r_arr] >= _REFINE_AFTER) if cfg.refine_boxes else np.zeros(len(r_arr), dtype=bool)
    final = np.where((use_det & ~refine)[:, None], det_boxes, boxes)
    # at the image border the detection's partial box is more exact than the map's clipped box
    cut = v.edges[np.maximum(d_arr, 0)].any(axis=1) if v.n else np.zeros(len(d_arr), dtype=bool)
    at_border = use_det & refine & cut
    final[at_border] = (1 - cfg.border_blend) * final[at_border] + cfg.border_blend * det_boxes[at_border]
    vis = visible_fraction(boxes, W, H)
    np.clip(final, 0.0, np.array([W, H, W, H], dtype=np.float64), out=final)
    sel = (final[:, 2] - final[:, 0] >= 1.0) & (final[:, 3] - final[:, 1] >= 1.0) & (vis >= cfg.min_visibility)
    scores = np.where(use_det, detections.scores[np.maximum(d_arr, 0)], _FILL_SCORE)
    radius = 0.25 * (m.size_px[r_arr, 0] + m.size_px[r_arr, 1]) * v.mpp
    return Tracks(
        ids=m.ids[r_arr][sel],
        xyxy=final[sel],
        scores=scores[sel],
        det_index=d_arr[sel],
        xy_field_m=m.xy_field_m[r_arr][sel],
        data={"radius_m": radius[sel], "hits": m.hits[r_arr][sel], "filled": (~use_det)[sel],
              "visibility": vis[sel]},
        class_ids=m.class_id[r_arr][sel],
    )
