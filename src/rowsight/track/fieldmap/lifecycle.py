"""Plant lifecycle, the field-map tracker's steps 5 and 6, and its map housekeeping.

**Spawn**: an unmatched detection becomes a candidate only when it is no known plant seen badly: not within
a fraction of a plant of one, not holding a known plant's centre (a merged view of two plants holds both),
not lying mostly inside a known plant's box (a fragment). **Confirm**: a candidate gets an id after
``min_hits`` matched frames with a registered pose, and only if no confirmed plant is there already — so an
id, once given, is the plant's for good. Plants seen only cut by the image border learn their size from
the axis the border does not cut.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from rowsight.track.fieldmap.frame_view import FrameView
from rowsight.track.fieldmap.geometry import inferred_ground
from rowsight.track.fieldmap.state import HOUSEKEEPING_EVERY, Step, TrackerState

#: Plants absent this many frames start again from the map's projection (their offset is reset).
_OFFSET_RESET_FRAMES = 30
#: An unmatched detection closer to a known plant than this fraction of the typical plant size is a fragment.
_FRAGMENT_SPAN = 0.6
#: A box whose inner part (this fraction in from each side) holds a known plant's centre is not a new plant.
_CENTRE_INSET = 0.1


def _cut_axes(edges: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``(N, 2)`` whether each box is cut by the border along x (left/right) and along y (top/bottom)."""
    return np.column_stack([edges[:, [0, 2]].any(axis=1), edges[:, [1, 3]].any(axis=1)])


def _partial_size(size: NDArray[np.float64], seen: NDArray[np.float64],
                  uncut: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Full box sizes ``(N, 2)`` of plants seen cut by the border: along a cut axis a plant is at least its visible
    extent and, when the other axis is whole, taken as round (as wide as it is long)."""
    out = size.copy()
    for a, b in ((0, 1), (1, 0)):
        cut_a = ~uncut[:, a]
        guess = np.where(uncut[:, b], out[:, b], out[:, a])  # round plant, else what it was
        out[:, a] = np.where(cut_a, np.maximum(seen[:, a], guess), out[:, a])
    return out


class LifecycleSteps(TrackerState):
    """Steps 5 (spawn) and 6 (confirm) of :class:`~rowsight.track.fieldmap.FieldMapTracker`, partial-view sizes and
    the map's housekeeping."""

    def _learn_partial_size(self, v: FrameView, di: NDArray[np.int64], rows: NDArray[np.int64]) -> None:
        """Sizes of plants seen only cut by the border (e.g. a lane cut by the image's side for a whole pass):
        an axis the border does not cut is measured as it is; along a cut axis the plant is at least as large as
        its visible part."""
        m, r = self.map, self.config.report
        size = m.size_px[rows].copy()
        gain = max(r.size_smoothing, 0.25)
        uncut = ~_cut_axes(v.edges[di])
        size = np.where(uncut, size + gain * (v.sizes[di] - size), size)
        m.size_px[rows] = _partial_size(size, v.sizes[di], uncut)

    def _housekeeping(self) -> None:
        """Every ``HOUSEKEEPING_EVERY`` frames: drop stale candidates, reset stale offsets, the spacing."""
        m, lc = self.map, self.config.lifecycle
        if self.frame % HOUSEKEEPING_EVERY:
            return
        rows = np.flatnonzero(m.alive[: m.n])
        stale = rows[(m.ids[rows] < 0) & (self.frame - m.last_frame[rows] > 2 * lc.max_tentative_misses + 2)]
        m.alive[stale] = False
        away = rows[self.frame - m.last_frame[rows] > _OFFSET_RESET_FRAMES]
        m.offset_px[away] = 0.0  # a plant back after a long absence starts from the map's projection
        conf = m.confirmed_rows()
        if len(conf) >= 4:  # the typical distance between neighbouring plants (caps the gates)
            d, _ = cKDTree(m.xy_field_m[conf]).query(m.xy_field_m[conf], k=2)
            self._spacing_m = float(np.median(d[:, 1]))

    def _compact(self) -> None:
        """At the start of a frame, now and then: drop dead candidates (rows are renumbered; nothing refers to
        them across frames)."""
        m = self.map
        if self.frame % HOUSEKEEPING_EVERY == 0 and m.n > 64 and (~m.alive[: m.n]).sum() > m.n // 4:
            m.compact()
            self._local = None

    def _overlap_with(self, boxes: NDArray[np.float64], rows: NDArray[np.int64],
                      px: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(K,)`` fraction of each box covered by the predicted boxes of *rows* (summed, capped at 1)."""
        if len(rows) == 0 or len(boxes) == 0:
            return np.zeros(len(boxes))
        pred = self._predicted_boxes(rows, px)
        lo = np.maximum(boxes[:, None, :2], pred[None, :, :2])
        hi = np.minimum(boxes[:, None, 2:], pred[None, :, 2:])
        inter = np.prod(np.clip(hi - lo, 0.0, None), axis=2).sum(axis=1)
        area = np.prod(np.maximum(boxes[:, 2:] - boxes[:, :2], 1e-9), axis=1)
        return np.minimum(inter / area, 1.0)

    def _novel(self, xy: NDArray[np.float64], box: NDArray[np.float64], size_px: NDArray[np.float64],
               rows: NDArray[np.int64], px: NDArray[np.float64], mpp: float) -> bool:
        """Whether a plant at *xy* (field m) with *box* is none of the plants *rows* (nor part of them)."""
        if len(rows) == 0:
            return True
        lc = self.config.lifecycle
        # fragments of one plant lie about half a plant apart: the typical plant's size counts, not only this one's
        typical = float(np.mean(self._median_size())) if self.map.n else 0.0
        sep = max(lc.min_separation_m, 0.5 * float(np.mean(size_px)) * mpp, _FRAGMENT_SPAN * typical * mpp)
        if math.isfinite(self._spacing_m):  # never as far as the neighbouring plants (dense rows, coarse pixels)
            sep = min(sep, 0.45 * self._spacing_m)
        d = np.linalg.norm(self.map.xy_field_m[rows] - xy, axis=1)
        if (d < sep).any():
            return False
        # a box around a known plant's centre is that plant seen badly (a merged view of two plants holds both)
        c = px + self.map.offset_px[rows]
        inset = _CENTRE_INSET * (box[2:] - box[:2])
        if ((c >= box[:2] + inset) & (c <= box[2:] - inset)).all(axis=1).any():
            return False
        return bool(self._overlap_with(box[None], rows, px)[0] < lc.fragment_overlap)

    def _spawn(self, v: FrameView, s: Step, px_now: NDArray[np.float64]) -> None:
        """New candidates from unmatched detections that are not fragments or merged views of known plants."""
        m = self.map
        assert s.det_to_row is not None and s.T_corr is not None and s.cand is not None
        new = np.flatnonzero((s.det_to_row < 0) & v.valid_g)
        if len(new) == 0:
            return
        med = self._median_size()
        xy_new = s.T_corr.apply(v.g_robot[new])
        size_new = v.sizes[new].astype(np.float64)
        part = ~v.full[new]
        if part.any():
            pn = new[part]
            uncut = ~_cut_axes(v.edges[pn])
            size_new[part] = _partial_size(np.where(uncut, v.sizes[pn], np.tile(med, (len(pn), 1))), v.sizes[pn],
                                           uncut)
            xy_new[part] = s.T_corr.apply(inferred_ground(v.camera, v.xyxy[pn], v.edges[pn], size_new[part]))
        known = s.cand[m.alive[s.cand]]
        # biggest first: of two fragments of one plant, the larger becomes the candidate
        for k in np.argsort(-np.prod(v.sizes[new], axis=1), kind="stable"):
            di = new[k]
            if not self._novel(xy_new[k], v.xyxy[di], size_new[k], known, px_now[known], v.mpp):
                continue
            r = m.add(xy_new[k], size_new[k], v.frame, position_known=bool(v.full[di]))
            s.det_to_row[di] = r
            px_now[r] = v.centers[di] if v.full[di] else v.camera.field_to_pixel(xy_new[k][None], s.T_corr)[0]
            known = np.append(known, r)

    def _confirm(self, v: FrameView, s: Step, px_now: NDArray[np.float64]) -> None:
        """Ids for candidates seen ``min_hits`` times with a registered pose that are no known plant."""
        m, lc = self.map, self.config.lifecycle
        assert s.det_to_row is not None and s.cand is not None
        if not s.pose_ok or (s.lost and self._lost_frames <= lc.lost_patience_frames):
            return
        seen = np.unique(s.det_to_row[s.det_to_row >= 0])  # matched or created this frame
        ready = seen[(m.ids[seen] < 0) & (m.hits[seen] >= lc.min_hits) & m.alive[seen]]
        if len(ready) == 0:
            return
        conf = s.cand[(m.ids[s.cand] >= 0)]
        conf = conf[np.isfinite(px_now[conf]).all(axis=1)]
        for r in ready[np.argsort(-m.hits[ready], kind="stable")]:
            box = self._predicted_boxes(np.array([r]), px_now[[r]])[0]
            if not self._novel(m.xy_field_m[r], box, m.size_px[r], conf, px_now[conf], v.mpp):
                m.alive[r] = False  # a second view of a plant that has an id: never a second id
                continue
            m.ids[r] = self._next_id
            self._next_id += 1
            conf = np.append(conf, r)
