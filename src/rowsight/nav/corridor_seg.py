"""A learnt per-pixel segmentation of the forward image, and the stalk bases it shows (corridor detector's ``cnn``).

The segmenter is a tiny fully-convolutional network (about 60 k parameters, trained on rendered corridors of
many looks by :mod:`rowsight.train.corridor_seg`) that runs through ONNX Runtime on one CPU thread: the frame,
reduced to :data:`INPUT_SIZE` wide with ``INTER_AREA`` (height to a multiple of 16), gives class logits at half
that resolution (:data:`OUTPUT_SIZE` for a 4:3 frame) for :data:`CLASSES` — the simulator's label set.

Stalk bases (:func:`seg_stalk_bases`): a stalk stands on the soil, so its base is where a *stalk* pixel has a
*soil* (or weed) pixel right below it and no stalk diagonally below (that is the side of a leaning stalk). A
hanging leaf's tip or a leaf-coloured stalk segment is not a stalk label, and residue, sun flecks and soil colour
are soil, which is what the colour rules got wrong. Bases of one stalk (horizontally adjacent) are merged into one
point at their probability-weighted centre; the boundary row is refined with the stalk probability below it (the
network is trained on the labels' area shares). A base must have stalk (or leaf, which hides stalks) above it for
a share of the pixels a standing stalk would span there.

``torch`` is never needed here; ``onnxruntime`` is imported when a model is loaded.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.core.runtime import cpu_session, packaged_file
from rowsight.nav.corridor_segment import StalkBases, upward_runs

#: Output classes, in logit order (the simulator's label ids).
CLASSES = ("sky", "soil", "stalk", "leaf", "weed", "obstacle")
#: ``(width, height)`` the network sees a 4:3 frame at (px).
INPUT_SIZE = (320, 240)
#: ``(width, height)`` of its output for that input (px): half the input each way.
OUTPUT_SIZE = (160, 120)
SOIL, STALK, LEAF, WEED = 1, 2, 3, 4


def shipped_segmenter_path() -> Path | None:
    """``rowsight/models/corridor_seg.onnx`` in the installed package, or ``None`` when it is not installed."""
    return packaged_file("rowsight", "models", "corridor_seg.onnx")


@dataclass(frozen=True, eq=False)
class Segmentation:
    """One frame's segmentation at the network's output resolution.

    Attributes:
        labels: ``(h, w)`` uint8 class id (:data:`CLASSES`) per pixel.
        stalk_prob: ``(h, w)`` float32 probability of *stalk*.
        scale: Output width ÷ input-image width.
    """

    labels: NDArray[np.uint8]
    stalk_prob: NDArray[np.float32]
    scale: float

    def fraction(self, cls: int, rows: slice = slice(None)) -> float:
        """Share of the pixels in *rows* that are class *cls*."""
        return float(np.mean(self.labels[rows] == cls))


def softmax(logits: NDArray[np.floating]) -> NDArray[np.floating]:
    """Class probabilities of ``(C, h, w)`` logits (softmax over axis 0, the classes)."""
    e = np.exp(logits - logits.max(axis=0, keepdims=True))
    return e / e.sum(axis=0, keepdims=True)


class CorridorSegmenter:
    """The learnt corridor segmenter (ONNX through ONNX Runtime, one thread).

    Args:
        path: The ONNX model (``None``: the shipped one).
        threads: ONNX Runtime intra-op threads.
        input_width_px: Width frames are reduced to for the network (``None``: the width it was trained at,
            its metadata's ``input_size``). The network is fully convolutional: wider resolves finer
            structures, at a time that grows with the square of the width.

    Raises:
        InputError: No model at *path* (or none shipped), or not a corridor segmenter.
    """

    def __init__(self, path: str | Path | None = None, threads: int = 1, input_width_px: int | None = None
                 ) -> None:
        p = shipped_segmenter_path() if path is None else Path(path)
        if p is None or not p.is_file():
            raise InputError(str(p or "rowsight/models/corridor_seg.onnx"), "an ONNX corridor segmenter",
                             "no such file")
        self.path = p
        self._session = cpu_session(p, threads)
        meta = self._session.get_modelmeta().custom_metadata_map.get("rowsight", "")
        try:
            self.info: dict[str, Any] = json.loads(meta) if meta else {}
        except ValueError:
            self.info = {}
        if tuple(self.info.get("classes", ())) != CLASSES:
            raise InputError(p, f"a corridor segmenter with classes {list(CLASSES)}",
                             repr(self.info.get("classes")))
        self._input = self._session.get_inputs()[0].name
        trained = int(self.info.get("input_size", INPUT_SIZE)[0])
        self.input_width_px = trained if input_width_px is None else int(input_width_px)

    def input_size(self, width_px: int, height_px: int) -> tuple[int, int]:
        """``(w, h)`` a frame of that size is reduced to (width :attr:`input_width_px`, same aspect, ``h`` even)."""
        w = self.input_width_px
        return w, max(16, 2 * round(height_px * w / width_px / 2))

    def logits(self, image_bgr: NDArray[np.uint8]) -> NDArray[np.float32]:
        """``(C, h, w)`` class logits (:data:`CLASSES`) of one BGR frame ``(H, W, 3)`` uint8 (any size; reduced
        with ``INTER_AREA``; the network's input padded at the bottom to a multiple of 16 rows and its output
        cropped back): ``w`` is half of :attr:`input_width_px`."""
        h0, w0 = image_bgr.shape[:2]
        w, h = self.input_size(w0, h0)
        interp = cv2.INTER_AREA if w < w0 else cv2.INTER_LINEAR
        small = image_bgr if (w, h) == (w0, h0) else cv2.resize(image_bgr, (w, h), interpolation=interp)
        pad = (-h) % 16
        if pad:
            small = cv2.copyMakeBorder(small, 0, pad, 0, 0, cv2.BORDER_REPLICATE)
        x = np.ascontiguousarray(small.transpose(2, 0, 1)[None], dtype=np.float32)
        return np.asarray(self._session.run(None, {self._input: x})[0][0, :, :h // 2], np.float32)

    def segment(self, image_bgr: NDArray[np.uint8]) -> Segmentation:
        """Segment one BGR frame ``(H, W, 3)`` uint8 (see :meth:`logits`)."""
        logits = self.logits(image_bgr)
        labels = np.argmax(logits, axis=0).astype(np.uint8)
        prob = softmax(logits)[STALK].astype(np.float32)
        return Segmentation(labels, prob, logits.shape[2] / image_bgr.shape[1])


def seg_stalk_bases(seg: Segmentation, min_run_px: NDArray[np.floating] | float, run_share: float = 0.5,
                    max_width_px: NDArray[np.floating] | float = np.inf, side_check: bool = True,
                    stalk_threshold: float | None = None) -> StalkBases:
    """Stalk bases of a segmentation: stalk pixels with soil (or weed) right below them, one point per stalk.

    Args:
        seg: The segmentation (output resolution ``(h, w)``).
        min_run_px: ``(h, w)`` (or one number) pixels a standing stalk spans above a ground point there
            (``inf`` off the usable ground); a base needs stalk-or-leaf above it for *run_share* of that.
        run_share: See *min_run_px*; raising it rejects short stalk fragments (and stalks hidden by leaves).
        max_width_px: Widest stalk base (px) at each pixel; wider runs of base pixels are not a stalk.
        stalk_threshold: A pixel is stalk when its stalk probability is at least this (``None``: when stalk is
            its most likely class); lowering it finds thin far stalks (and more false ones).
        side_check: Reject base pixels with stalk diagonally below them (the sides of stalks that lean in
            the image, which have soil right below them too); only the stalks' bottom ends remain.

    Returns:
        The bases (``uv_px`` at output resolution, ``v`` on the stalk/soil boundary) and their upward runs.
    """
    lab = seg.labels
    h, w = lab.shape
    stalk = lab == STALK if stalk_threshold is None else seg.stalk_prob >= stalk_threshold
    ground = ((lab == SOIL) | (lab == WEED)) & ~stalk
    plant = stalk | (lab == LEAF)
    up = upward_runs(plant)
    start = np.zeros((h, w), bool)
    start[:-1] = stalk[:-1] & ground[1:]
    if side_check:  # the side of a leaning stalk has soil below it too, but stalk diagonally below
        below = np.zeros((h, w), bool)
        below[:-1, 1:] |= stalk[1:, :-1]
        below[:-1, :-1] |= stalk[1:, 1:]
        start &= ~below
    start &= up >= np.asarray(min_run_px) * run_share
    return _merge(start, seg.stalk_prob, up, max_width_px)


def _merge(start: NDArray[np.bool_], prob: NDArray[np.float32], up: NDArray[np.int32],
           max_width_px: NDArray[np.floating] | float) -> StalkBases:
    """One point per horizontal run of base pixels (no wider than *max_width_px*): the stalk probability's
    centre across the run (±1 px) and the boundary row refined by the probability below it."""
    h, w = start.shape
    pad = np.zeros((h, w + 2), np.int8)
    pad[:, 1:-1] = start
    d = np.diff(pad, axis=1)
    rs, cs = np.nonzero(d == 1)
    ce = np.nonzero(d == -1)[1]
    limit = np.broadcast_to(np.asarray(max_width_px, dtype=np.float64), (h, w))
    keep = (ce - cs) <= limit[rs, (cs + ce - 1) // 2]
    rs, cs, ce = rs[keep], cs[keep], ce[keep]
    if len(rs) == 0:
        return StalkBases(np.zeros((0, 2)), np.zeros(0, np.int64))
    lo, hi = np.maximum(cs - 1, 0), np.minimum(ce + 1, w)
    csum = np.concatenate([np.zeros((h, 1), np.float64), np.cumsum(prob, axis=1, dtype=np.float64)], axis=1)
    cols = np.arange(w, dtype=np.float64)
    wsum = np.concatenate([np.zeros((h, 1)), np.cumsum(prob * cols[None, :], axis=1, dtype=np.float64)], axis=1)
    mass = csum[rs, hi] - csum[rs, lo]
    u = np.where(mass > 1e-6, (wsum[rs, hi] - wsum[rs, lo]) / np.maximum(mass, 1e-6), 0.5 * (cs + ce - 1))
    mid = np.clip(np.round(u).astype(np.int64), 0, w - 1)
    below = prob[np.minimum(rs + 1, h - 1), mid].astype(np.float64)
    v = rs + 0.5 + np.clip(below, 0.0, 0.9)  # pixel centres at integers: the rows' boundary is at rs + 0.5
    return StalkBases(np.column_stack([u, v]), up[rs, mid].astype(np.int64))


__all__ = ["CLASSES", "INPUT_SIZE", "OUTPUT_SIZE", "CorridorSegmenter", "Segmentation", "seg_stalk_bases",
           "shipped_segmenter_path"]
