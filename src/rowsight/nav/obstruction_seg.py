"""Leaf obstruction from a per-pixel segmentation network: the ``segnet`` obstruction detector.

The same tiny fully-convolutional network as the corridor row detector's segmenter
(:class:`~rowsight.nav.corridor_seg.CorridorSegmenter`: the simulator's six labels sky, soil, stalk, leaf, weed
and obstacle), trained by ``rowsight train obstruction-seg`` on rendered corridors that include the frames the
superpixel forest is trained on (poses before crates and stalks lodged across the corridor, drives past leaves
hanging over the lens). Its softmax is summed into the obstruction classes
(:data:`~rowsight.nav.obstruction_model.CLASSES`: sky; soil → ground; stalk, leaf, weed → leaf; obstacle) by
:data:`~rowsight.nav.obstruction_model.SIM_LABEL_CLASS`, the same map the forest is trained with, and the
clear / leaf / blocked call is :func:`rowsight.nav.obstruction.decide` over the same corridor region.

Against the superpixel forest it needs no superpixels (the costly step, and the one that capped the forest's
per-pixel accuracy: a superpixel has one class) and no optional package; a thin stalk lodged across the
corridor, one or two pixels wide at the forest's working scale, keeps its pixels. ``bench/sim_obstruction.py``
compares the two. It is not the navigator's default yet: in closed loop on corridor seeds 100-109 it took broad
leaves hanging across the corridor for lodged stalks ("blocked" for up to 4 checks in a row), while the forest
drives the closed-loop bench's 1 km without a false stop.

The class map is the network's output (half its input, :data:`~rowsight.nav.corridor_seg.OUTPUT_SIZE` for a
4:3 frame) with its probabilities upsampled ``upsample`` times (bilinear) before the argmax, so class borders
fall between output pixels. ``onnxruntime`` is imported when the model is loaded.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.config import bounded
from rowsight.core.runtime import packaged_file
from rowsight.nav.corridor_rows import check_bgr_image
from rowsight.nav.corridor_seg import CorridorSegmenter, softmax
from rowsight.nav.obstruction import OBSTRUCTION_DETECTORS, ObstructionRegionConfig, Pair, PixelObstructionDetector
from rowsight.nav.obstruction_model import CLASSES, SIM_LABEL_CLASS

_OBSTACLE = CLASSES.index("obstacle")
#: The shipped model inside the ``rowsight`` package.
SHIPPED_SEG_MODEL = ("models", "obstruction_seg.onnx")


def shipped_seg_model() -> Path | None:
    """``rowsight/models/obstruction_seg.onnx`` in the installed package (``None`` when it is not installed)."""
    return packaged_file("rowsight", *SHIPPED_SEG_MODEL)


@dataclass(frozen=True)
class SegObstructionConfig(ObstructionRegionConfig):
    """Configuration of :class:`SegObstructionDetector` (fields mirror its constructor; see there)."""

    blocked_span: float = bounded(0.6, gt=0.0, le=1.0)
    leaf_fraction: float = bounded(0.55, gt=0.0, le=1.0)
    upsample: int = bounded(2, ge=1, le=8)
    obstacle_min_probability: float = bounded(0.5, ge=0.0, le=1.0)
    input_width_px: int = bounded(480, ge=0, le=4096, unit="px")


class SegObstructionDetector(PixelObstructionDetector):
    """Per-pixel sky / ground / leaf / obstacle from the segmentation network, and the clear / leaf / blocked call.

    Args:
        model: The network ``.onnx`` (``None``: the shipped ``obstruction_seg.onnx``). Any model with the
            simulator's six classes runs, the corridor row detector's segmenter too.
        roi_near_m, roi_far_m, roi_half_width_m, roi_height_m, roi_u_frac, roi_v_frac, blocked_fraction: The
            corridor region ahead and the obstacle share that blocks it, as for
            :class:`~rowsight.nav.obstruction.LeafObstructionDetector` (one rule for both detectors).
        blocked_span: Width of one connected obstacle band, as a share of the region's width, that makes it
            blocked whatever its area (a thin stalk lodged across the corridor). Lower finds more lodged stalks
            that are seen in part, and stops more often on straw bands taken for one.
        leaf_fraction: Leaf share of the region that makes the call "leaf" instead of "clear".
        threads: ONNX Runtime threads.
        upsample: Factor the class probabilities are upsampled by (bilinear) before the argmax: finer class
            borders; 1 keeps the network's output resolution (cheapest).
        obstacle_min_probability: A pixel is *obstacle* only where that probability reaches this (else its
            next most likely class). Higher stops less often on straw and shadows and misses more thin lodged
            stalks; 0 is the plain argmax.
        input_width_px: Width the frame is reduced to before the network (height in proportion); 0 runs it at
            the width in its metadata (``input_size``). The network is fully convolutional; the shipped one was
            trained at widths 400-560 px (``rowsight train corridor-seg --input-widths 400-560``, seeds 200-299;
            its metadata width is 480). Its predecessor, trained at 320-480 px, gained with the width on the
            tuning seeds 100-119 (per-pixel accuracy, worst / mean: 0.879 / 0.929 at 320 px, 0.896 / 0.938 at
            400, 0.908 / 0.944 at 480), since a wider input resolves the thin far soil between the stalks and
            the thin leaves on the ground; the shipped one, on the same seeds rendered with OpenCV 5.1, scores
            0.946 / 0.972 at 480 px and 0.948 / 0.974 at 560 px (its predecessor 0.931 / 0.965 at 480). Time
            grows with the square of the width. (A model trained at one width alone generalises unevenly to
            another: an earlier one, run at 400 px instead of its 320, lost 6 points on one look.)

    The defaults of ``blocked_span``, ``leaf_fraction`` and ``obstacle_min_probability`` were chosen on corridor
    seeds 100-119 at the 480 px input for the predecessor model (the decisions against the rule applied to the
    rendered labels, the best worst-class agreement with "clear" right on at least 98 % of frames, since a false
    stop ends a drive: clear 0.98, leaf 0.89, blocked 0.84) and kept for the shipped one (same seeds, rendered
    with OpenCV 5.1: clear 0.98, leaf 0.60, blocked 0.92).

    Raises:
        ConfigError: A parameter out of its bounds.
        InputError: The model cannot be loaded or does not have the simulator's six classes.
    """

    def __init__(self, model: str | Path | None = None, roi_near_m: float = 0.6, roi_far_m: float = 1.8,
                 roi_half_width_m: float = 0.2, roi_height_m: float = 0.3, roi_u_frac: Pair = (0.3, 0.7),
                 roi_v_frac: Pair = (0.45, 1.0), blocked_fraction: float = 0.2, blocked_span: float = 0.6,
                 leaf_fraction: float = 0.55, threads: int = 1, upsample: int = 2,
                 obstacle_min_probability: float = 0.5, input_width_px: int = 480) -> None:
        self.config = SegObstructionConfig(
            None if model is None else str(model), roi_near_m, roi_far_m, roi_half_width_m, roi_height_m,
            tuple(roi_u_frac), tuple(roi_v_frac), blocked_fraction, blocked_span,  # type: ignore[arg-type]
            leaf_fraction, threads, upsample, obstacle_min_probability, input_width_px)
        path = shipped_seg_model() if model is None else Path(model)
        self.segmenter = CorridorSegmenter(path or Path("rowsight/models/obstruction_seg.onnx"), threads,
                                           int(input_width_px) or None)
        # (4, 6) 0/1: which simulator classes each obstruction class sums
        self._groups = (SIM_LABEL_CLASS[None, :] == np.arange(len(CLASSES))[:, None]).astype(np.float32)

    def __repr__(self) -> str:
        return (f"SegObstructionDetector({self.segmenter.path.name}, {self.segmenter.input_width_px} px in, "
                f"upsample {self.config.upsample})")

    @property
    def model_path(self) -> Path:
        """The network's ``.onnx`` file."""
        return self.segmenter.path

    @property
    def provenance(self) -> dict[str, Any]:
        """The network's metadata (seeds, frames, epochs, …)."""
        return dict(self.segmenter.info)

    def probabilities(self, image_bgr: NDArray[np.uint8]) -> NDArray[np.float32]:
        """``(4, h, w)`` probability of each obstruction class (:data:`CLASSES`) at ``upsample`` × the
        network's output resolution, for one BGR frame ``(H, W, 3)`` uint8."""
        p = np.tensordot(self._groups, softmax(self.segmenter.logits(image_bgr)), axes=1).astype(np.float32)
        k = int(self.config.upsample)
        if k == 1:
            return p
        _, h, w = p.shape
        up = cv2.resize(np.ascontiguousarray(p.transpose(1, 2, 0)), (w * k, h * k), interpolation=cv2.INTER_LINEAR)
        return np.ascontiguousarray(up.transpose(2, 0, 1))

    def classify(self, image_bgr: NDArray[np.uint8]) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
        """``(h, w)`` uint8 class map (ids of :data:`CLASSES`) and ``(h, w)`` float32 top probability.

        Raises:
            InputError: Not a BGR uint8 image.
        """
        check_bgr_image(image_bgr)
        p = self.probabilities(image_bgr)
        t = float(self.config.obstacle_min_probability)
        if t > 0.0:
            p[_OBSTACLE] = np.where(p[_OBSTACLE] >= t, p[_OBSTACLE], 0.0)
        cls = np.argmax(p, axis=0).astype(np.uint8)
        return cls, np.take_along_axis(p, cls[None].astype(np.intp), axis=0)[0]


OBSTRUCTION_DETECTORS.register("segnet", config=SegObstructionConfig)(SegObstructionDetector)

__all__ = ["SHIPPED_SEG_MODEL", "SegObstructionConfig", "SegObstructionDetector", "shipped_seg_model"]
