"""LettuceTrack: neighbour-geometry features and an object library for re-identifying plants.

After Hu et al., "LettuceTrack: Detection and tracking of lettuce for robotic precision spray in
agriculture" (Frontiers in Plant Science, 2022), section 3.2. Plants are fixed on the ground, so a
plant's geometry relative to its lane neighbours is a fingerprint that survives leaving the view:

1. **Lanes.** A centre line ``x = k·y + b`` (eq. 1) is fitted through the detection centres; with two
   lanes a plant's lane is the side of the line it lies on (eq. 2), with more lanes its signed distance
   to the line is clustered into ``num_lanes`` groups.
2. **Feature.** A plant with a complete upper and lower neighbour in its lane (a *middle* plant) gets
   ``F = [c1·d1, c2·d2, cw·w1/w2, ch·h1/h2]`` (eq. 3): the centre distances to the upper and lower
   neighbour and their width and height ratios. Features are compared by Euclidean distance (eq. 4).
3. **Association.** Middle plants are matched to plants of the *object library* (every plant that ever
   got an id, ordered by id) by the Hungarian method on ``Matrix_final = Matrix_feat − Matrix_IoU``
   (eq. 5), where the IoU is between the detection and the plant's Kalman-predicted box
   (:mod:`rowsight.track.kalman`; 0 for plants no longer followed by a filter). Candidates are the
   library ids from ``max_prev − id_window_below`` to ``max_prev + id_window_above`` (``max_prev``: the
   largest id reported in the previous frame). A cost above ``new_id_threshold`` is no match.
4. **Border plants.** Plants at the top and bottom of a lane have no complete neighbours. Those that
   were already followed (and middle plants left unmatched) are matched with the previous frame on IoU
   with the Kalman prediction. Those newly appearing are either new plants or plants seen before (the
   robot reversed): see "new or seen before" below. The paper tells entering from leaving plants by
   the travel direction, estimated from the image motion of the tracked middle plants.

Readings chosen where the paper is open:

* *Complete neighbour*: a neighbour whose box touches the top or bottom image edge is incomplete (its
  centre and size are cut), so it gives no feature; lane-end plants have no feature at all.
* *Library features*: a library plant keeps the running mean of the features seen while it was matched
  as a middle plant (exponential, weight ``feature_momentum``, after the first ``1 / feature_momentum``;
  after 5, only stage-1 matches within ``new_id_threshold`` of the mean are blended in).
* *Feature cost*: ``Matrix_feat`` entries are capped at ``missing_feature_cost``, the cost of a library
  plant that has no feature yet. A feature spoiled by a missed or false neighbour then counts as "no
  feature" and the IoU decides, instead of pushing a followed plant over the threshold onto an old id.
* *Scale*: ``c1 = c2 = 0.01`` per pixel and ``cw = ch = 1`` put a 10 px distance change and a 0.1 ratio
  change on the scale of IoU. ``new_id_threshold = 0.2`` is about the 95th percentile of the distance
  between a plant's library feature and a new observation of it under 3 px / 5 % detector noise
  (typically 0.1), while plants of one 810 × 1080 LettuceMOT row differ by about 0.4.
* *Candidates*: besides the id window, every plant still followed by a filter is a candidate, so the
  window cannot cut off a live track; candidates in another lane than the detection are excluded.
* *New or seen before* (the paper: a new id if the nearest tracked middle plant's id equals the
  library's max id, else match with "local neighbours" of that plant). With two interleaved lanes the
  max-id test is ill-posed: the newest plant may be in the other lane, and the plant next to an
  entering one is never a middle plant while its neighbour is cut by the edge. It is read per lane
  and without relying on id order: the library records, for each plant, which plants were seen next
  to it in its lane, above and below (majority vote), and at what image offset. For a newly appearing
  plant these records are followed from the plants matched in this frame in its lane towards it (up
  to 3 plants); a recorded plant not in view whose box, placed at the summed offsets, overlaps the new
  one with IoU >= ``iou_threshold`` gives it its id (the "local neighbour"). If the records end before
  (the paper's "reference is the max id", which it is in the paper's one-pass numbering), the plant
  is new. The rule is applied at both lane ends, so it also covers the frames just after a reversal,
  when the direction estimate still lags; the direction and the ground's image motion estimated from
  the tracked middle plants set the initial velocity of new filters and the order of new ids.
* *New ids* go only to plants seen ``min_hits`` frames in a row (until then a plant is tentative, has
  no id and is not reported), so one-frame false positives never enter the library or the id window.
  When a tentative plant is confirmed the library is searched once more (its feature if it is a middle
  plant, else the neighbour records) before a new id is given.
* *Output*: like SORT, the plants with an id matched in this frame, with the corrected Kalman boxes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rowsight.core.assignment import assign
from rowsight.core.boxes import box_centers, box_iou, clip_boxes
from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.core.frame import Odometry
from rowsight.core.rig import RIG_IMAGE_HEIGHT_PX, RIG_IMAGE_WIDTH_PX
from rowsight.core.tracks import Tracks
from rowsight.track.base import TRACKERS
from rowsight.track.kalman import BoxKalman

_ABOVE, _BELOW = -1, 1
_MAX_HOPS = 3  # recorded neighbours followed from a tracked plant to a newly appearing one


@dataclass(frozen=True)
class LettuceTrackConfig:
    """Settings of :class:`LettuceTracker` (mirrors its constructor, less ``camera``)."""

    num_lanes: int = 2
    image_size: tuple[int, int] = (RIG_IMAGE_WIDTH_PX, RIG_IMAGE_HEIGHT_PX)
    c1: float = 0.01
    c2: float = 0.01
    cw: float = 1.0
    ch: float = 1.0
    new_id_threshold: float = 0.2
    missing_feature_cost: float = 0.5
    id_window_below: int = 16
    id_window_above: int = 4
    iou_threshold: float = 0.3
    max_age: int = 3
    min_hits: int = 3
    feature_momentum: float = 0.1
    border_margin_px: float = 2.0
    min_speed_px: float = 1.0


def neighbour_features(
    boxes: NDArray[np.float64],
    lanes: NDArray[np.int64],
    weights: tuple[float, float, float, float] | NDArray[np.float64] = (0.01, 0.01, 1.0, 1.0),
    height_px: int = RIG_IMAGE_HEIGHT_PX,
    border_margin_px: float = 2.0,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """In-lane neighbours and the LettuceTrack feature (eq. 3) of each plant.

    Args:
        boxes: ``(N, 4)`` boxes ``[x1, y1, x2, y2]`` in pixels.
        lanes: ``(N,)`` lane index of each box.
        weights: ``(c1, c2, cw, ch)``.
        height_px: Image height; a box within *border_margin_px* of the top or bottom edge is cut.
        border_margin_px: See *height_px*.

    Returns:
        ``upper`` and ``lower``: ``(N,)`` index of the adjacent box above / below in the same lane (-1:
        none); ``features``: ``(N, 4)`` ``[c1·d1, c2·d2, cw·w1/w2, ch·h1/h2]`` (distances in pixels from
        the centre to the upper and lower neighbour's centre, their width and height ratios), NaN rows
        for plants without two complete (uncut) neighbours.
    """
    n = len(boxes)
    c = box_centers(boxes)
    upper = np.full(n, -1, dtype=np.int64)
    lower = np.full(n, -1, dtype=np.int64)
    for lane in np.unique(lanes):
        idx = np.flatnonzero(lanes == lane)
        idx = idx[np.argsort(c[idx, 1], kind="stable")]
        upper[idx[1:]] = idx[:-1]
        lower[idx[:-1]] = idx[1:]
    cut = (boxes[:, 1] <= border_margin_px) | (boxes[:, 3] >= height_px - border_margin_px)
    feats = np.full((n, 4), np.nan)
    mid = (upper >= 0) & (lower >= 0)
    mid[mid] &= ~cut[upper[mid]] & ~cut[lower[mid]]
    i = np.flatnonzero(mid)
    if len(i):
        u, low = upper[i], lower[i]
        w = boxes[:, 2] - boxes[:, 0]
        h = boxes[:, 3] - boxes[:, 1]
        feats[i] = np.column_stack([
            np.linalg.norm(c[u] - c[i], axis=1),
            np.linalg.norm(c[low] - c[i], axis=1),
            w[u] / np.maximum(w[low], 1e-6),
            h[u] / np.maximum(h[low], 1e-6),
        ]) * np.asarray(weights, dtype=np.float64)
    return upper, lower, feats


@dataclass
class _Plant:
    """One library entry: a plant that got an id."""

    id: int
    lane: int
    wh: NDArray[np.float64]
    feature: NDArray[np.float64] | None = None
    n_features: int = 0
    # (side, other id) -> [votes, mean dx, mean dy]: plants seen next to this one in its lane.
    links: dict[tuple[int, int], list[float]] = field(default_factory=dict)

    def neighbour(self, side: int) -> tuple[int, NDArray[np.float64]] | None:
        """The plant most often seen next to this one on *side*, with its mean offset (pixels)."""
        best = None
        for (s, other), (votes, dx, dy) in self.links.items():
            if s == side and (best is None or votes > best[0]):
                best = (votes, other, np.array([dx, dy]))
        return None if best is None else (best[1], best[2])


@TRACKERS.register("lettucetrack", config=LettuceTrackConfig)
class LettuceTracker:
    """LettuceTrack data association (see the module docstring for the method and its readings).

    Args:
        camera: Accepted for the common tracker interface; unused (image-plane tracker).
        num_lanes: Plant lanes in view. 2 uses the sign rule (eq. 2); more cluster the distance to the
            centre line; 1 puts every plant in one lane.
        image_size: ``(width, height)`` in pixels, used to tell cut (border) boxes when ``update`` gets
            no image; LettuceMOT images are 810 × 1080.
        c1: Weight of the distance to the upper neighbour, per pixel (eq. 3).
        c2: Weight of the distance to the lower neighbour, per pixel.
        cw: Weight of the neighbours' width ratio.
        ch: Weight of the neighbours' height ratio. Raising a weight makes that part of the feature
            decide more of the match.
        new_id_threshold: Largest ``Matrix_final`` cost that is still a match. Raising it re-identifies
            more plants from their feature alone (and risks joining two plants).
        missing_feature_cost: ``Matrix_feat`` entry for a library plant that has no feature yet; above
            ``new_id_threshold`` so such a plant is matched only when the IoU term supports it.
        id_window_below: ``x1``: library ids down to ``max_prev − x1`` are candidates.
        id_window_above: ``x2``: library ids up to ``max_prev + x2`` are candidates.
        iou_threshold: Least IoU for border plants to match the previous frame's prediction, and for
            a plant's recorded-neighbour box to re-identify a newly appearing plant.
        max_age: Frames a plant's Kalman filter survives without a match (the library keeps it
            forever). Raising it bridges missed detections.
        min_hits: Consecutive matched frames before a new plant gets an id (and is reported).
        feature_momentum: Weight of a new observation in the library feature's running mean once more
            than ``1 / feature_momentum`` were seen. Raising it follows changing plants faster.
        border_margin_px: A box within this distance of the top or bottom image edge is cut.
        min_speed_px: Least median image motion (pixels per frame) of the middle plants that changes the
            travel direction estimate; below it the robot is taken as standing.
    """

    def __init__(
        self,
        camera: Camera | None = None,
        num_lanes: int = 2,
        image_size: tuple[int, int] = (RIG_IMAGE_WIDTH_PX, RIG_IMAGE_HEIGHT_PX),
        c1: float = 0.01,
        c2: float = 0.01,
        cw: float = 1.0,
        ch: float = 1.0,
        new_id_threshold: float = 0.2,
        missing_feature_cost: float = 0.5,
        id_window_below: int = 16,
        id_window_above: int = 4,
        iou_threshold: float = 0.3,
        max_age: int = 3,
        min_hits: int = 3,
        feature_momentum: float = 0.1,
        border_margin_px: float = 2.0,
        min_speed_px: float = 1.0,
    ) -> None:
        if num_lanes < 1:
            raise ValueError("num_lanes must be >= 1")
        if max_age < 0 or min_hits < 0 or id_window_below < 0 or id_window_above < 0:
            raise ValueError("max_age, min_hits and the id windows must be >= 0")
        if not 0.0 < feature_momentum <= 1.0:
            raise ValueError("feature_momentum must be in (0, 1]")
        self.camera = camera
        self.num_lanes = int(num_lanes)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.weights = np.array([c1, c2, cw, ch], dtype=np.float64)
        self.new_id_threshold = float(new_id_threshold)
        self.missing_feature_cost = float(missing_feature_cost)
        self.id_window = (int(id_window_below), int(id_window_above))
        self.iou_threshold = float(iou_threshold)
        self.max_age = int(max_age)
        self.min_hits = int(min_hits)
        self.feature_momentum = float(feature_momentum)
        self.border_margin_px = float(border_margin_px)
        self.min_speed_px = float(min_speed_px)

        self.library: dict[int, _Plant] = {}
        self._next_id = 1
        self._frame = 0
        self._max_prev = 0
        self._line = (0.0, self.image_size[0] / 2.0)  # (k, b) of x = k·y + b
        self._fitted = False
        self._lane_centres: NDArray[np.float64] | None = None
        self.direction = 1  # +1: plants move down the image (enter at the top); -1: up
        self._velocity = np.zeros(2)  # image motion of the ground, pixels per frame
        # Live filters, one row each (id -1: tentative).
        self._kf = BoxKalman()
        self._ids = np.zeros(0, dtype=np.int64)
        self._tsu = np.zeros(0, dtype=np.int64)
        self._streak = np.zeros(0, dtype=np.int64)
        self._last_c = np.zeros((0, 2))

    # ------------------------------------------------------------------ lanes and features
    def _fit_lanes(self, c: NDArray[np.float64]) -> NDArray[np.int64]:
        """Fit the centre line (eq. 1) to centres ``c`` ``(N, 2)`` and return lane indices ``(N,)``."""
        n = len(c)
        if self.num_lanes == 1 or n == 0:
            return np.zeros(n, dtype=np.int64)
        x, y = c[:, 0], c[:, 1]
        if self.num_lanes == 2:
            self._line = self._fit_two_lanes(x, y)
            return (self._line[0] * y + self._line[1] - x > 0).astype(np.int64) ^ 1  # left lane 0
        k, b = self._line
        if n >= 3 and np.ptp(y) > 1.0:
            k, b = np.polyfit(y, x, 1)
        # More lanes: cluster the signed distance to the line.
        self._line = (float(k), float(b))
        r = (x - (k * y + b)) / np.hypot(1.0, k)
        centres = self._lane_centres
        if centres is None or n >= self.num_lanes:
            centres = np.quantile(r, (np.arange(self.num_lanes) + 0.5) / self.num_lanes)
            for _ in range(10):
                lab = np.argmin(np.abs(r[:, None] - centres[None, :]), axis=1)
                centres = np.array([r[lab == j].mean() if np.any(lab == j) else centres[j]
                                    for j in range(self.num_lanes)])
            self._lane_centres = np.sort(centres)
        return np.argmin(np.abs(r[:, None] - self._lane_centres[None, :]), axis=1).astype(np.int64)

    def _fit_two_lanes(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[float, float]:
        """Centre line between two lanes: one slope, one intercept per lane (least squares, eq. 1).

        Starts from the previous frame's line (or, at the first fit, from the widest gap between
        sorted ``x``), alternates lane split and fit, takes median intercepts so that a stray detection
        does not pull a lane, and blends the result half-way with the previous line.
        """
        k0, b0 = self._line
        if not self._fitted:
            xs = np.sort(x)
            if len(xs) < 2:
                return k0, b0
            gap = int(np.argmax(np.diff(xs)))
            k0, b0 = 0.0, float(xs[gap] + xs[gap + 1]) / 2
        k, b = k0, b0
        for _ in range(10):
            left = k * y + b - x > 0
            if left.all() or not left.any():
                return self._line
            if left.sum() >= 2 and (~left).sum() >= 2 and np.ptp(y) > 1.0:
                yc = y - np.where(left, y[left].mean(), y[~left].mean())
                xc = x - np.where(left, x[left].mean(), x[~left].mean())
                k = float(np.clip(np.sum(xc * yc) / max(np.sum(yc * yc), 1e-9), -1.0, 1.0))
            r = x - k * y
            b_new = 0.5 * float(np.median(r[left]) + np.median(r[~left]))
            if abs(b_new - b) < 0.1:
                b = b_new
                break
            b = b_new
        if not self._fitted:
            self._fitted = True
            return k, b
        return 0.5 * (k + k0), 0.5 * (b + b0)

    def _lanes_of(self, c: NDArray[np.float64]) -> NDArray[np.int64]:
        """Lane indices ``(N,)`` of centres under the current line (no refit)."""
        if self.num_lanes == 1 or len(c) == 0:
            return np.zeros(len(c), dtype=np.int64)
        k, b = self._line
        if self.num_lanes == 2:
            return (k * c[:, 1] + b - c[:, 0] > 0).astype(np.int64) ^ 1
        r = (c[:, 0] - (k * c[:, 1] + b)) / np.hypot(1.0, k)
        centres = self._lane_centres if self._lane_centres is not None else np.zeros(1)
        return np.argmin(np.abs(r[:, None] - centres[None, :]), axis=1).astype(np.int64)

    # ------------------------------------------------------------------ helpers
    def _feature_cost(self, feats: NDArray[np.float64], cand: list[int]) -> NDArray[np.float64]:
        """``Matrix_feat`` ``(N, C)``: eq. 4 between detection features and library features."""
        lib = np.array([
            self.library[j].feature if self.library[j].feature is not None else np.full(4, np.nan)
            for j in cand
        ]).reshape(-1, 4)
        d = np.linalg.norm(feats[:, None, :] - lib[None, :, :], axis=2)
        return np.where(np.isnan(d), self.missing_feature_cost, np.minimum(d, self.missing_feature_cost))

    def _window(self) -> list[int]:
        lo, hi = self._max_prev - self.id_window[0], self._max_prev + self.id_window[1]
        live = {int(i) for i in self._ids if i > 0}
        return sorted({j for j in self.library if lo <= j <= hi} | live)

    def _add_filters(self, boxes: NDArray[np.float64], ids: NDArray[np.int64]) -> NDArray[np.int64]:
        rows = self._kf.add(boxes, velocity=self._velocity)
        k = len(rows)
        self._ids = np.concatenate([self._ids, ids])
        self._tsu = np.concatenate([self._tsu, np.zeros(k, np.int64)])
        self._streak = np.concatenate([self._streak, np.ones(k, np.int64)])
        self._last_c = np.concatenate([self._last_c, box_centers(boxes)])
        return rows

    def _bind(self, row: int, plant_id: int) -> None:
        """Give filter *row* the library id *plant_id*, retiring any other filter that had it."""
        self._tsu[(self._ids == plant_id) & (np.arange(len(self._ids)) != row)] = self.max_age + 1
        self._ids[row] = plant_id

    def _neighbour_rule(
        self, boxes: NDArray[np.float64], lanes: NDArray[np.int64], taken: set[int], size: tuple[int, int]
    ) -> NDArray[np.int64]:
        """Re-identify newly appearing plants from the recorded neighbours of plants tracked now.

        From every plant matched in this frame in the same lane, the library's neighbour records are
        followed towards the new plant (up to ``_MAX_HOPS`` plants, adding the recorded offsets); each
        plant reached that is not in view is a candidate, its box placed at the summed offset. The
        candidates are assigned to the new plants on IoU (at least ``iou_threshold``).

        Args:
            boxes: ``(N, 4)`` boxes of the newly appearing plants.
            lanes: ``(N,)`` their lanes.
            taken: Ids matched in this frame (never candidates).
            size: ``(width, height)`` of the image, to cut expected boxes like the detector does.

        Returns:
            ``(N,)`` library ids (-1: none; the plant is new or unknown).
        """
        out = np.full(len(boxes), -1, dtype=np.int64)
        refs = np.flatnonzero((self._ids > 0) & (self._tsu == 0))
        if len(boxes) == 0 or len(refs) == 0:
            return out
        ref_c = box_centers(self._kf.boxes(refs))
        ref_lane = self._lanes_of(ref_c)
        c = box_centers(boxes)
        best: dict[tuple[int, int], float] = {}
        for i in range(len(boxes)):
            for j in np.flatnonzero(ref_lane == lanes[i]):
                side = _BELOW if c[i, 1] > ref_c[j, 1] else _ABOVE
                cur, pos = int(self._ids[refs[j]]), ref_c[j].copy()
                for _ in range(_MAX_HOPS):
                    link = self.library[cur].neighbour(side)
                    if link is None or link[0] in taken or link[0] not in self.library:
                        break  # nothing known beyond (the paper's "max id"), or a plant in view
                    cur, pos = link[0], pos + link[1]
                    if (pos[1] - c[i, 1]) * side > self.library[cur].wh[1]:
                        break  # walked past the new plant
                    wh = self.library[cur].wh
                    box = clip_boxes(np.r_[pos - wh / 2, pos + wh / 2], *size)
                    iou = float(box_iou(box, boxes[i])[0, 0])
                    best[(i, cur)] = max(best.get((i, cur), 0.0), iou)
        cands = sorted({pid for _, pid in best})
        if not cands:
            return out
        cost = np.full((len(boxes), len(cands)), np.inf)
        for (i, pid), iou in best.items():
            cost[i, cands.index(pid)] = -iou
        res = assign(cost, -self.iou_threshold)
        out[res.rows] = np.asarray(cands, dtype=np.int64)[res.cols]
        return out

    def _new_id(self) -> int:
        pid = self._next_id
        self._next_id += 1
        return pid

    # ------------------------------------------------------------------ the frame step
    def update(
        self,
        detections: Detections,
        image: NDArray[np.uint8] | None = None,
        odometry: Odometry | None = None,
        t_s: float | None = None,
    ) -> Tracks:
        """Associate this frame's detections; see :class:`rowsight.track.base.Tracker`.

        Returns:
            The plants with an id matched in this frame (``det_index`` set, corrected Kalman boxes) and
            a ``"lane"`` data column.
        """
        self._frame += 1
        size = (image.shape[1], image.shape[0]) if image is not None else self.image_size
        kf = self._kf
        predicted = kf.predict()
        self._streak[self._tsu > 0] = 0
        self._tsu += 1

        boxes = detections.xyxy
        n = len(boxes)
        c = box_centers(boxes)
        lanes = self._fit_lanes(c)
        upper, lower, feats = neighbour_features(boxes, lanes, self.weights, size[1], self.border_margin_px)
        mid = np.flatnonzero(~np.isnan(feats[:, 0]))
        det_row = np.full(n, -1, dtype=np.int64)  # filter row matched to each detection
        stage1 = np.zeros(n, dtype=bool)

        # Stage 1 (middle plants): Matrix_final = Matrix_feat - Matrix_IoU over the library window.
        cand = self._window()
        if len(mid) and cand:
            row_of = {int(pid): r for r, pid in enumerate(self._ids) if pid > 0}
            iou = np.zeros((len(mid), len(cand)))
            live = [(j, row_of[pid]) for j, pid in enumerate(cand) if pid in row_of]
            if live:
                cols, rows = zip(*live, strict=True)
                iou[:, list(cols)] = box_iou(boxes[mid], predicted[list(rows)])
            cost = self._feature_cost(feats[mid], cand) - iou
            cand_lane = np.array([self.library[j].lane for j in cand])
            cost[lanes[mid][:, None] != cand_lane[None, :]] = np.inf
            res = assign(cost, self.new_id_threshold)
            for i, j in res.matches:
                d, pid = mid[i], cand[j]
                r = row_of.get(pid)
                if r is None:  # re-identified from the library by its feature
                    r = int(self._add_filters(boxes[d:d + 1], np.array([pid]))[0])
                    self._bind(r, pid)
                    self._streak[r] = self.min_hits
                det_row[d] = r
                stage1[d] = True

        # Stage 2 (everything else): IoU with the Kalman prediction of the previous frame's plants.
        free_d = np.flatnonzero(det_row < 0)
        used = set(det_row[det_row >= 0].tolist())
        free_r = np.array([r for r in range(len(predicted)) if r not in used], dtype=np.int64)
        if len(free_d) and len(free_r):
            res = assign(-box_iou(predicted[free_r], boxes[free_d]), -self.iou_threshold)
            det_row[free_d[res.cols]] = free_r[res.rows]

        # Correct the matched filters; estimate the ground's image motion and the travel direction.
        matched = np.flatnonzero(det_row >= 0)
        r = det_row[matched]
        was_live = (self._tsu[r] == 1) & (self._ids[r] > 0)
        motion = c[matched][was_live] - self._last_c[r][was_live]
        ref = stage1[matched][was_live]
        if np.any(ref):
            motion = motion[ref]
        if len(motion):
            self._velocity = np.median(motion, axis=0)
            if abs(self._velocity[1]) >= self.min_speed_px:
                self.direction = 1 if self._velocity[1] > 0 else -1
        kf.update(r, boxes[matched])
        self._tsu[r] = 0
        self._streak[r] += 1
        self._last_c[r] = c[matched]

        # Stage 3: newly appearing plants — seen before (recorded neighbours) or new (tentative).
        free_d = np.flatnonzero(det_row < 0)
        taken = {int(p) for p in self._ids[self._tsu == 0] if p > 0}
        if len(free_d):
            reid = self._neighbour_rule(boxes[free_d], lanes[free_d], taken, size)
            rows = self._add_filters(boxes[free_d], np.full(len(free_d), -1, dtype=np.int64))
            det_row[free_d] = rows
            for row, pid in zip(rows, reid, strict=True):
                if pid > 0:
                    self._bind(int(row), int(pid))
                    self._streak[row] = self.min_hits

        self._confirm(boxes, lanes, feats, det_row, size)
        self._learn(boxes, c, lanes, feats, upper, lower, det_row, stage1, size[1])

        report = np.flatnonzero((self._tsu == 0) & (self._ids > 0))
        det_of_row = np.full(len(self._ids), -1, dtype=np.int64)
        det_of_row[det_row] = np.arange(n)
        out_det = det_of_row[report]
        tracks = Tracks(
            ids=self._ids[report],
            xyxy=kf.boxes(report),
            scores=detections.scores[out_det],
            det_index=out_det,
            data={"lane": lanes[out_det]},
            class_ids=detections.class_ids[out_det],  # reported plants are matched this frame
        )
        self._max_prev = int(self._ids[report].max()) if len(report) else self._max_prev

        alive = self._tsu <= self.max_age
        if not alive.all():
            kf.keep(alive)
            self._ids, self._tsu = self._ids[alive], self._tsu[alive]
            self._streak, self._last_c = self._streak[alive], self._last_c[alive]
        return tracks

    def _confirm(
        self,
        boxes: NDArray[np.float64],
        lanes: NDArray[np.int64],
        feats: NDArray[np.float64],
        det_row: NDArray[np.int64],
        size: tuple[int, int],
    ) -> None:
        """Give ids to tentative plants matched ``min_hits`` frames in a row (library first, else new)."""
        det_of_row = {int(r): d for d, r in enumerate(det_row)}
        ready = [
            r for r in np.flatnonzero((self._ids < 0) & (self._tsu == 0))
            if self._streak[r] >= self.min_hits or self._frame <= self.min_hits
        ]
        if not ready:
            return
        taken = {int(p) for p in self._ids[self._tsu == 0] if p > 0}
        dets = np.array([det_of_row[int(r)] for r in ready], dtype=np.int64)
        found = np.full(len(ready), -1, dtype=np.int64)
        # Middle plants: the feature alone against library plants not seen in this frame.
        cand = [j for j in self._window() if j not in taken]
        has_f = np.flatnonzero(~np.isnan(feats[dets, 0]))
        if len(has_f) and cand:
            cost = self._feature_cost(feats[dets[has_f]], cand)
            cand_lane = np.array([self.library[j].lane for j in cand])
            cost[lanes[dets[has_f]][:, None] != cand_lane[None, :]] = np.inf
            res = assign(cost, self.new_id_threshold)
            found[has_f[res.rows]] = np.asarray(cand, dtype=np.int64)[res.cols]
            taken |= {int(p) for p in found if p > 0}
        rest = np.flatnonzero(found < 0)
        if len(rest):
            found[rest] = self._neighbour_rule(boxes[dets[rest]], lanes[dets[rest]], taken, size)
        # New ids in order along the travel direction (plants met first get the smaller ids).
        order = np.argsort(-self.direction * box_centers(boxes[dets])[:, 1], kind="stable")
        for k in order:
            row = int(ready[k])
            pid = int(found[k]) if found[k] > 0 else self._new_id()
            if pid not in self.library:
                d = int(dets[k])
                self.library[pid] = _Plant(pid, int(lanes[d]), boxes[d, 2:] - boxes[d, :2])
            self._bind(row, pid)

    def _learn(
        self,
        boxes: NDArray[np.float64],
        c: NDArray[np.float64],
        lanes: NDArray[np.int64],
        feats: NDArray[np.float64],
        upper: NDArray[np.int64],
        lower: NDArray[np.int64],
        det_row: NDArray[np.int64],
        stage1: NDArray[np.bool_],
        height: int,
    ) -> None:
        """Update library features, sizes, lanes and neighbour records from this frame's matches."""
        pid_of = np.where(det_row >= 0, self._ids[np.maximum(det_row, 0)], -1)
        cut = (boxes[:, 1] <= self.border_margin_px) | (boxes[:, 3] >= height - self.border_margin_px)
        a = self.feature_momentum
        for d in np.flatnonzero(pid_of > 0):
            p = self.library[int(pid_of[d])]
            p.lane = int(lanes[d])
            if not cut[d]:
                p.wh = 0.8 * p.wh + 0.2 * (boxes[d, 2:] - boxes[d, :2])
            f = feats[d]
            if np.isnan(f[0]):
                pass
            elif p.feature is None:
                p.feature, p.n_features = f.copy(), 1
            elif p.n_features < 5 or (stage1[d] and np.linalg.norm(f - p.feature) <= self.new_id_threshold):
                p.n_features += 1
                w = max(1.0 / p.n_features, a)
                p.feature = (1 - w) * p.feature + w * f
            for side, nb in ((_ABOVE, upper[d]), (_BELOW, lower[d])):
                if nb < 0 or pid_of[nb] <= 0 or cut[d] or cut[nb]:
                    continue
                key = (side, int(pid_of[nb]))
                off = c[nb] - c[d]
                rec = p.links.setdefault(key, [0.0, off[0], off[1]])
                rec[0] += 1
                w = max(1.0 / rec[0], a)
                rec[1] += w * (off[0] - rec[1])
                rec[2] += w * (off[1] - rec[2])
