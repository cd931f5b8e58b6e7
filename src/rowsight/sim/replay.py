"""Replay ground truth as noisy detections, to test trackers without a detector.

:func:`replay_detections` turns ground-truth boxes (:class:`rowsight.io.mot.MotRecords`, e.g. a
LettuceMOT ``gt.txt``) into per-frame :class:`~rowsight.core.detections.Detections` with the errors a
real detector makes. The default :class:`ReplayNoise` is the "white" model: independent per-frame centre
and size jitter, independently missed plants, false positives at uniformly random places that never
persist, and optionally whole frames lost. Four field-like models can be switched on (all off by
default; :data:`NOISE_PRESETS` ``"field"`` turns them all on):

* correlated jitter: the centre and size errors of each plant follow an AR(1) process (same marginal
  standard deviation), so a box is off the same way for several frames;
* burst misses: per plant, a Gilbert–Elliott two-state chain adds runs of consecutive misses; per
  image, shadow/blur bursts drop a large share of every box for a few consecutive frames;
* persistent false positives: weeds fixed in the *field*, placed between the plants, that move with
  the plants in the image (by the image motion the ground truth implies,
  :func:`rowsight.sim.trajectories.gt_image_motion`) and are detected in most frames;
* merged neighbours: two ground-truth boxes closer than a gap are, for a few consecutive frames,
  reported as one union box (the two originals removed).

Determinism: the run is deterministic per seed. The white errors of frame ``f`` come from a stream
seeded by ``(seed, f)`` (so, with the field models off, a frame's detections are what they always
were); each field model draws from its own streams ``(seed, f, k)``, and the weed layout from
``(seed, 0, k)``. The correlated models carry state from frame to frame, so frame ``f`` depends on the
frames before it but never on those after it: replaying fewer frames gives a prefix of a longer replay.

Detection scores carry no information: true and false detections alike draw them uniformly from
``[0.5, 1.0]``. Data columns (for tests and analysis; trackers must not use them): ``"gt_id"``, the
ground-truth id a box came from (for a merged box the member with the larger box), or -1 for a false
positive; ``"origin"``, one of :data:`ORIGIN_PLANT`, :data:`ORIGIN_MERGED`, :data:`ORIGIN_WEED`,
:data:`ORIGIN_RANDOM_FP`; ``"origin_id"``, the plant id, the other member of a merged box, the weed's
index, or -1 for a random false positive.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping
from dataclasses import dataclass, fields, replace
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from rowsight.core.boxes import clip_boxes
from rowsight.core.detections import Detections
from rowsight.core.tracks import Tracks
from rowsight.io.mot import MotRecords, tracks_to_mot
from rowsight.sim.trajectories import gt_image_motion

_SCORE_RANGE = (0.5, 1.0)

#: ``"origin"`` codes of the detections.
ORIGIN_PLANT, ORIGIN_MERGED, ORIGIN_WEED, ORIGIN_RANDOM_FP = 0, 1, 2, 3

# Stream tags k of the field models: frame f draws from default_rng([seed, f, k]).
_S_AR, _S_BURST, _S_SHADOW, _S_MERGE, _S_WEED = 1, 2, 3, 4, 5
_WEED_TRIES = 50


@dataclass(frozen=True)
class ReplayNoise:
    """Detector errors to simulate. The defaults are the white model; every field model is off.

    Attributes:
        jitter_px: Standard deviation (pixels) of the Gaussian error added to each box centre, per axis.
        size_jitter: Standard deviation of the relative Gaussian error of each box's width and height
            (independently): 0.05 scales a side by ``1 + N(0, 0.05)``.
        drop_rate: Probability that a ground-truth box is missed, independently per box and frame.
        fp_per_frame: Mean number of false positives per frame (Poisson), placed uniformly in the image
            with the size of a random ground-truth box; they never persist.
        frame_drop_rate: Probability that a whole frame has no detections at all (a lost frame).
        jitter_corr: Frame-to-frame correlation coefficient (0–1) of each plant's (and weed's) centre
            and size errors, an AR(1) process with the marginal standard deviations above; after a gap
            of ``g`` frames the correlation is ``jitter_corr ** g``. 0 is white jitter; raising it makes
            the error drift slowly (a box stays off the same way for about ``1 / (1 − jitter_corr)``
            frames), which a tracker cannot average away.
        burst_rate: Probability per plant and frame that a burst of misses starts (Gilbert–Elliott:
            a "bad" state in which the plant is never detected; in the good state ``drop_rate``
            applies). 0 turns bursts off. The share of plant-frames in bursts is
            ``burst_rate / (burst_rate + 1 / burst_len_frames)``; a plant entering view starts in that
            stationary mix.
        burst_len_frames: Mean length (frames, ≥ 1, geometric) of a burst of misses. Raising it gives
            fewer but longer gaps at the same ``burst_rate``.
        shadow_rate: Probability per frame that a shadow/blur burst starts, during which every box
            (plants, weeds, merged boxes) is missed with probability ``shadow_drop_rate``. 0 turns
            shadows off.
        shadow_len_frames: Mean length (frames, ≥ 1, geometric) of a shadow burst.
        shadow_drop_rate: Probability (0–1) that a box is missed in a shadow frame.
        weeds_per_image: Mean number of weeds (persistent false positives fixed in the field) in one
            image footprint. Weeds are placed uniformly (Poisson) over the ground the sequence sweeps,
            never overlapping a plant, and move with the field in the image. 0 turns weeds off.
        weed_detect_rate: Probability (0–1) that a visible weed is detected in a frame. Raising it makes
            weeds look more like plants to a tracker (they confirm after ``min_hits`` frames).
        weed_size: A weed's box size relative to a randomly chosen ground-truth box (> 0).
        merge_rate: Probability per frame that a pair of ground-truth boxes closer than
            ``merge_gap_px`` starts being reported as one union box. 0 turns merges off.
        merge_len_frames: Mean length (frames, ≥ 1, geometric) of a merge; it ends early when the pair
            is no longer close.
        merge_gap_px: Largest gap (pixels; the larger of the horizontal and vertical gaps between the
            boxes, 0 when they overlap) between two boxes that can merge. LettuceMOT B&F1 plants never
            touch (smallest gap 87 px, neighbours in a row 130–160 px), so the "field" preset uses
            140 px to reach the nearest neighbours in a row.
    """

    jitter_px: float = 3.0
    size_jitter: float = 0.05
    drop_rate: float = 0.05
    fp_per_frame: float = 0.3
    frame_drop_rate: float = 0.0
    jitter_corr: float = 0.0
    burst_rate: float = 0.0
    burst_len_frames: float = 4.0
    shadow_rate: float = 0.0
    shadow_len_frames: float = 3.0
    shadow_drop_rate: float = 0.5
    weeds_per_image: float = 0.0
    weed_detect_rate: float = 0.7
    weed_size: float = 0.6
    merge_rate: float = 0.0
    merge_len_frames: float = 3.0
    merge_gap_px: float = 140.0

    def __post_init__(self) -> None:
        for name in ("jitter_px", "size_jitter", "fp_per_frame", "weeds_per_image", "merge_gap_px"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"ReplayNoise.{name} must be >= 0")
        for name in ("drop_rate", "frame_drop_rate", "burst_rate", "shadow_rate", "shadow_drop_rate",
                     "weed_detect_rate", "merge_rate"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"ReplayNoise.{name} must be in [0, 1]")
        for name in ("burst_len_frames", "shadow_len_frames", "merge_len_frames"):
            if not getattr(self, name) >= 1.0:
                raise ValueError(f"ReplayNoise.{name} must be >= 1 (frames)")
        if not 0.0 <= self.jitter_corr < 1.0:
            raise ValueError("ReplayNoise.jitter_corr must be in [0, 1)")
        if not self.weed_size > 0:
            raise ValueError("ReplayNoise.weed_size must be > 0")

    def scaled(self, factor: float) -> ReplayNoise:
        """The same model *factor* times as strong (the benchmark's 1×, 2×, 4×).

        Multiplied by *factor*: the jitters, ``drop_rate`` (at most 0.9), ``fp_per_frame``,
        ``frame_drop_rate``, ``burst_rate``, ``shadow_rate``, ``weeds_per_image`` and ``merge_rate``
        (rates at most 1): more errors of each kind. Unchanged: the correlation, the mean lengths, the
        shadow and weed detection probabilities, the weed size and the merge gap, which describe what
        one error looks like rather than how many there are.
        """
        k = float(factor)
        if not k >= 0:
            raise ValueError("the noise factor must be >= 0")
        return replace(
            self,
            jitter_px=self.jitter_px * k,
            size_jitter=self.size_jitter * k,
            drop_rate=min(self.drop_rate * k, 0.9),
            fp_per_frame=self.fp_per_frame * k,
            frame_drop_rate=min(self.frame_drop_rate * k, 0.9),
            burst_rate=min(self.burst_rate * k, 1.0),
            shadow_rate=min(self.shadow_rate * k, 1.0),
            weeds_per_image=self.weeds_per_image * k,
            merge_rate=min(self.merge_rate * k, 1.0),
        )

    def as_dict(self) -> dict[str, float]:
        """The parameters as a plain ``dict``."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


#: Named noise models at 1× strength. ``"white"`` is the default :class:`ReplayNoise`. ``"field"`` turns on
#: all four field models with about the white model's error budget, so the two differ in structure, not
#: in amount: 3 px / 5 % jitter, now AR(1) with correlation 0.8; about 5 % of plant boxes lost (1.5 %
#: independent misses, per-plant bursts that start in 0.5 % of plant-frames and last 4 frames on average
#: (≈ 2 % of plant-frames), shadows that start in 0.7 % of frames, last 3 and drop half the boxes (≈ 1 %),
#: merges of boxes closer than 140 px that start in 0.5 % of close pairs per frame and last 3 frames
#: (≈ 1 %)); and about 0.3 false positives per frame (0.3 weeds per image detected in 70 % of frames,
#: ≈ 0.2 boxes per frame, plus 0.1 random ones). On LettuceMOT B&F1 over 10 seeds: 5.2 % of plant boxes
#: lost, 0.06 merged, 0.22 weed and 0.09 random boxes per frame (white: 4.9 % lost, 0.29 random).
NOISE_PRESETS: dict[str, ReplayNoise] = {
    "white": ReplayNoise(),
    "field": ReplayNoise(
        jitter_px=3.0, size_jitter=0.05, drop_rate=0.015, fp_per_frame=0.1, jitter_corr=0.8,
        burst_rate=0.005, burst_len_frames=4.0, shadow_rate=0.007, shadow_len_frames=3.0,
        shadow_drop_rate=0.5, weeds_per_image=0.3, weed_detect_rate=0.7, weed_size=0.6,
        merge_rate=0.005, merge_len_frames=3.0, merge_gap_px=140.0,
    ),
}


def noise_preset(name: str, scale: float = 1.0) -> ReplayNoise:
    """The preset *name* of :data:`NOISE_PRESETS`, scaled by :meth:`ReplayNoise.scaled`.

    Raises:
        KeyError: Unknown name (the message lists the known ones).
    """
    if name not in NOISE_PRESETS:
        raise KeyError(f"unknown noise preset {name!r}; known: {', '.join(NOISE_PRESETS)}")
    return NOISE_PRESETS[name].scaled(scale)


def _stationary(p: float, q: float) -> float:
    return p / (p + q) if p + q > 0 else 0.0


class _OnOffChains:
    """Two-state Markov chains keyed by object: off → on with probability *p* per frame, on → off with
    *q*. A key not seen for ``g`` frames moves ``g`` steps at once; a new key starts stationary."""

    def __init__(self, p: float, mean_len: float) -> None:
        self.p, self.q = float(p), 1.0 / float(mean_len)
        self.pi = _stationary(self.p, self.q)
        self.lam = 1.0 - self.p - self.q
        self.state: dict[Hashable, tuple[int, bool]] = {}

    def step(self, keys: list[Hashable], frame: int, u: NDArray[np.float64]) -> NDArray[np.bool_]:
        on = np.zeros(len(keys), dtype=bool)
        for i, key in enumerate(keys):
            prev = self.state.get(key)
            prob = self.pi if prev is None else self.pi + (float(prev[1]) - self.pi) * self.lam ** (frame - prev[0])
            on[i] = u[i] < prob
            self.state[key] = (frame, bool(on[i]))
        return on


class _AR1:
    """AR(1) errors keyed by object, with unit-free innovations given as the white errors of the frame:
    ``e = a · e_prev + sqrt(1 − a²) · w`` with ``a = rho ** gap``; a new key starts at ``e = w``."""

    def __init__(self, rho: float) -> None:
        self.rho = float(rho)
        self.state: dict[Hashable, tuple[int, NDArray[np.float64]]] = {}

    def step(self, keys: list[Hashable], frame: int, white: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.array(white, dtype=np.float64, copy=True)
        for i, key in enumerate(keys):
            prev = self.state.get(key)
            if prev is not None:
                a = self.rho ** (frame - prev[0])
                out[i] = a * prev[1] + np.sqrt(1.0 - a * a) * white[i]
            self.state[key] = (frame, out[i].copy())
        return out


def _box_gaps(b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(N, N)`` gap between boxes: the larger of the horizontal and vertical gaps, 0 if they overlap."""
    dx = np.maximum(b[None, :, 0], b[:, None, 0]) - np.minimum(b[None, :, 2], b[:, None, 2])
    dy = np.maximum(b[None, :, 1], b[:, None, 1]) - np.minimum(b[None, :, 3], b[:, None, 3])
    return np.maximum(np.maximum(dx, dy), 0.0)


@dataclass(frozen=True, eq=False)
class WeedField:
    """Weeds of one replay in field coordinates (pixels of frame 1's image).

    Attributes:
        xy_px: ``(K, 2)`` weed centres: a weed is at ``xy_px + offset_px[f - 1]`` in frame ``f``.
        wh_px: ``(K, 2)`` weed box sizes, pixels.
        offset_px: ``(T, 2)`` the field's image offset per frame (:func:`gt_image_motion`).
    """

    xy_px: NDArray[np.float64]
    wh_px: NDArray[np.float64]
    offset_px: NDArray[np.float64]

    def boxes_at(self, frame: int) -> NDArray[np.float64]:
        """``(K, 4)`` unclipped weed boxes in frame *frame* (the last offset holds past the end)."""
        off = self.offset_px[min(frame, len(self.offset_px)) - 1] if len(self.offset_px) else np.zeros(2)
        c = self.xy_px + off
        return np.column_stack([c - self.wh_px / 2, c + self.wh_px / 2])


def weed_field(
    gt: MotRecords, noise: ReplayNoise, seed: int, image_size: tuple[int, int], num_frames: int | None = None
) -> WeedField:
    """Where the weeds of ``replay_detections(gt, noise, seed, image_size, num_frames)`` are.

    ``noise.weeds_per_image × (swept area / image area)`` weeds (Poisson) are placed uniformly over the
    ground that frames ``1..gt.max_frame()`` sweep, each redrawn (up to 50 times, else left out) until
    its box overlaps no ground-truth box brought into field coordinates. Sizes are ``noise.weed_size``
    times a random ground-truth box. The layout depends on *gt*, *noise* and *seed* only, not on
    *num_frames* (which only sets how long *offset_px* is).

    The integrated image motion is a pure translation and drifts: on LettuceMOT B&F1 a plant's field
    position computed this way spreads by a median 6 × 10 px (at most 26 × 21 px) while it is in view,
    and by up to ~110 px between the forward and the reverse pass. So a weed keeps its place among the
    plants while it is in view, and may sit that much elsewhere when the robot comes back.
    """
    width, height = int(image_size[0]), int(image_size[1])
    n_gt = gt.max_frame()
    last = max(n_gt, 0 if num_frames is None else int(num_frames))
    offset = gt_image_motion(gt, image_size, last).offset_px
    rng = np.random.default_rng([int(seed), 0, _S_WEED])
    if noise.weeds_per_image <= 0 or n_gt == 0:
        return WeedField(np.zeros((0, 2)), np.zeros((0, 2)), offset)
    span = offset[:n_gt]
    lo = -span.max(axis=0)
    hi = np.array([width, height], dtype=np.float64) - span.min(axis=0)
    ratio = float(np.prod(hi - lo)) / (width * height)
    count = int(rng.poisson(noise.weeds_per_image * ratio))
    sizes = gt.xyxy[:, 2:] - gt.xyxy[:, :2]
    plants = gt.xyxy - np.tile(offset[gt.frame - 1], 2)  # every ground-truth box in field coordinates
    xy, wh = [], []
    for _ in range(count):
        size = sizes[rng.integers(0, len(sizes))] * noise.weed_size
        for _try in range(_WEED_TRIES):
            c = lo + rng.random(2) * (hi - lo)
            b = np.r_[c - size / 2, c + size / 2]
            hit = (plants[:, 0] < b[2]) & (plants[:, 2] > b[0]) & (plants[:, 1] < b[3]) & (plants[:, 3] > b[1])
            if not hit.any():
                xy.append(c)
                wh.append(size)
                break
    return WeedField(np.array(xy).reshape(-1, 2), np.array(wh).reshape(-1, 2), offset)


def _empty_frame() -> Detections:
    none = np.zeros(0, dtype=np.int64)
    return Detections.empty().with_data(gt_id=none, origin=none, origin_id=none)


def replay_detections(
    gt: MotRecords,
    noise: ReplayNoise,
    seed: int,
    image_size: tuple[int, int] = (810, 1080),
    num_frames: int | None = None,
) -> dict[int, Detections]:
    """Noisy detections for every frame of a ground truth.

    Args:
        gt: Ground-truth boxes (1-based frames, pixels).
        noise: The errors to simulate.
        seed: Random seed; the same seed gives the same detections.
        image_size: ``(width, height)`` in pixels; boxes are clipped to it and boxes left empty by the
            clipping are dropped.
        num_frames: Frames to produce, ``1..num_frames``; default the last frame of *gt*.

    Returns:
        ``{frame: Detections}`` for every frame ``1..num_frames`` (empty ``Detections`` where there are
        none), with the ``"gt_id"``, ``"origin"`` and ``"origin_id"`` columns.
    """
    width, height = int(image_size[0]), int(image_size[1])
    last = gt.max_frame() if num_frames is None else int(num_frames)
    rows_of = gt.by_frame()
    sizes = gt.xyxy[:, 2:] - gt.xyxy[:, :2]
    if len(sizes) == 0:
        sizes = np.array([[0.1 * width, 0.1 * height]])
    ar = _AR1(noise.jitter_corr) if noise.jitter_corr > 0 else None
    bursts = _OnOffChains(noise.burst_rate, noise.burst_len_frames) if noise.burst_rate > 0 else None
    shadow = _OnOffChains(noise.shadow_rate, noise.shadow_len_frames) if noise.shadow_rate > 0 else None
    merging: dict[tuple[int, int], int] = {}  # pair -> last frame it was merged
    weeds = weed_field(gt, noise, seed, image_size, last) if noise.weeds_per_image > 0 else None
    out: dict[int, Detections] = {}
    for frame in range(1, last + 1):
        rng = np.random.default_rng([int(seed), frame])
        rows = rows_of.get(frame, np.zeros(0, dtype=np.int64))
        n = len(rows)
        # Draw every white random number of the frame in a fixed order, whatever is kept afterwards.
        lost = rng.random() < noise.frame_drop_rate
        box = gt.xyxy[rows]
        keep = rng.random(n) >= noise.drop_rate
        d_centre = rng.normal(0.0, noise.jitter_px, (n, 2))
        d_size = rng.normal(0.0, noise.size_jitter, (n, 2))
        n_fp = int(rng.poisson(noise.fp_per_frame))
        fp_wh = sizes[rng.integers(0, len(sizes), n_fp)] * np.maximum(
            1.0 + rng.normal(0.0, noise.size_jitter, (n_fp, 2)), 0.05
        )
        fp_centre = rng.random((n_fp, 2)) * np.array([width, height])
        scores = rng.uniform(*_SCORE_RANGE, n + n_fp)

        # Weeds visible in this frame, with their white errors.
        w_idx = np.zeros(0, dtype=np.int64)
        w_box, w_dc, w_ds = np.zeros((0, 4)), np.zeros((0, 2)), np.zeros((0, 2))
        w_seen, w_scores = np.zeros(0, dtype=bool), np.zeros(0)
        if weeds is not None and len(weeds.xy_px):
            wb = weeds.boxes_at(frame)
            cb = clip_boxes(wb, width, height)
            w_idx = np.flatnonzero((cb[:, 2] > cb[:, 0]) & (cb[:, 3] > cb[:, 1]))
            w_box = wb[w_idx]
            wrng = np.random.default_rng([int(seed), frame, _S_WEED])
            w_seen = wrng.random(len(w_idx)) < noise.weed_detect_rate
            w_dc = wrng.normal(0.0, noise.jitter_px, (len(w_idx), 2))
            w_ds = wrng.normal(0.0, noise.size_jitter, (len(w_idx), 2))
            w_scores = wrng.uniform(*_SCORE_RANGE, len(w_idx))
        keys: list[Hashable] = [("p", int(i)) for i in gt.ids[rows]] + [("w", int(k)) for k in w_idx]
        all_box = np.concatenate([box, w_box])
        d_all = np.concatenate([np.column_stack([d_centre, d_size]), np.column_stack([w_dc, w_ds])])
        if ar is not None:
            d_all = ar.step(keys, frame, d_all)
        centre = (all_box[:, :2] + all_box[:, 2:]) / 2 + d_all[:, :2]
        wh = (all_box[:, 2:] - all_box[:, :2]) * np.maximum(1.0 + d_all[:, 2:], 0.05)
        noisy = np.column_stack([centre - wh / 2, centre + wh / 2])
        keep_all = np.concatenate([keep, w_seen])

        if bursts is not None:
            u = np.random.default_rng([int(seed), frame, _S_BURST]).random(n)
            keep_all[:n] &= ~bursts.step(keys[:n], frame, u)
        if shadow is not None:
            srng = np.random.default_rng([int(seed), frame, _S_SHADOW])
            dark = shadow.step(["image"], frame, srng.random(1))[0]
            drop = srng.random(len(keys)) < noise.shadow_drop_rate
            if dark:
                keep_all &= ~drop

        # Merged neighbours: close pairs reported as one union box.
        member = np.zeros(n, dtype=bool)
        m_box, m_ids, m_other, m_keep = [], [], [], []
        if noise.merge_rate > 0 and n >= 2:
            gaps = _box_gaps(box)
            ids = gt.ids[rows]
            ii, jj = np.nonzero(np.triu(gaps < noise.merge_gap_px, 1) & (ids[:, None] != ids[None, :]))
            pairs = sorted(
                ((min(int(ids[i]), int(ids[j])), max(int(ids[i]), int(ids[j]))), int(i), int(j))
                for i, j in zip(ii, jj, strict=True)
            )
            u = np.random.default_rng([int(seed), frame, _S_MERGE]).random(len(pairs))
            for k, (key, i, j) in enumerate(pairs):
                going = merging.get(key) == frame - 1
                on = u[k] < (1.0 - 1.0 / noise.merge_len_frames if going else noise.merge_rate)
                if not on or member[i] or member[j]:
                    continue
                merging[key] = frame
                member[i] = member[j] = True
                big, small = (i, j) if np.prod(wh[i]) >= np.prod(wh[j]) else (j, i)
                m_box.append(np.r_[np.minimum(noisy[i, :2], noisy[j, :2]), np.maximum(noisy[i, 2:], noisy[j, 2:])])
                m_ids.append(int(ids[big]))
                m_other.append(int(ids[small]))
                m_keep.append(bool(keep_all[i] or keep_all[j]))
        if lost:
            out[frame] = _empty_frame()
            continue
        plant = keep_all[:n] & ~member
        m_keep_a = np.asarray(m_keep, dtype=bool)
        m_scores = (np.random.default_rng([int(seed), frame, _S_MERGE, 1]).uniform(*_SCORE_RANGE, len(m_box))
                    if m_box else np.zeros(0))
        w_keep = keep_all[n:]
        xyxy = np.concatenate([
            noisy[:n][plant],
            np.array(m_box).reshape(-1, 4)[m_keep_a],
            noisy[n:][w_keep],
            np.column_stack([fp_centre - fp_wh / 2, fp_centre + fp_wh / 2]),
        ])
        gt_ids = gt.ids[rows][plant]
        ids = np.concatenate([
            gt_ids, np.array(m_ids, dtype=np.int64)[m_keep_a], np.full(int(w_keep.sum()) + n_fp, -1),
        ]).astype(np.int64)
        origin = np.concatenate([
            np.full(len(gt_ids), ORIGIN_PLANT), np.full(int(m_keep_a.sum()), ORIGIN_MERGED),
            np.full(int(w_keep.sum()), ORIGIN_WEED), np.full(n_fp, ORIGIN_RANDOM_FP),
        ]).astype(np.int64)
        origin_id = np.concatenate([
            gt_ids, np.array(m_other, dtype=np.int64)[m_keep_a], w_idx[w_keep], np.full(n_fp, -1),
        ]).astype(np.int64)
        score = np.concatenate([
            scores[:n][plant], m_scores[m_keep_a], w_scores[w_keep], scores[n:],
        ])
        xyxy = clip_boxes(xyxy, width, height)
        visible = (xyxy[:, 2] > xyxy[:, 0]) & (xyxy[:, 3] > xyxy[:, 1])
        out[frame] = Detections(
            xyxy[visible],
            scores=score[visible],
            class_ids=np.zeros(int(visible.sum()), dtype=np.int64),
            data={"gt_id": ids[visible], "origin": origin[visible], "origin_id": origin_id[visible]},
        )
    return out


class _Updatable(Protocol):
    def update(self, detections: Detections) -> Tracks: ...


def run_tracker(tracker: _Updatable, detections: Mapping[int, Detections]) -> MotRecords:
    """Feed the frames of *detections* to ``tracker.update`` in frame order; the tracks as MOT rows.

    Any object with ``update(detections) -> Tracks`` works (every :class:`rowsight.track.Tracker`).
    """
    return tracks_to_mot({f: tracker.update(detections[f]) for f in sorted(detections)})
