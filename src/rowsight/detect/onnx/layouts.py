"""Raw YOLO outputs → candidate boxes, scores, classes and mask coefficients (pure NumPy).

Layouts (``nc`` classes, ``nm`` mask coefficients, ``N`` anchors or grid cells, boxes ``cx, cy, w, h`` in input
pixels):

=================  ==========================================  =====================================
layout             prediction output                           score
=================  ==========================================  =====================================
``v8`` (v8, 11)    ``(1, 4 + nc + nm, N)``: box, class scores  the largest class score
``v5``             ``(1, N, 5 + nc + nm)``: box, objectness,   objectness × the largest class score
                   class scores
=================  ==========================================  =====================================

Segmentation models (``-seg``) add ``nm`` coefficients per row and a prototype output ``(1, nm, mh, mw)``.

The layout is found from the output shapes (:func:`detect_layout`): the prediction output is the one of rank 3,
the prototypes the one of rank 4 (``nm`` is their channel count). When the class count is known (the model's
``names``), the layout is the one whose channel count fits it; otherwise v8 outputs are channels-first (the
channel axis is much shorter than the ``N`` axis: 84 × 8400) and v5 outputs channels-last (25200 × 85). Any
other shape is refused.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.boxes import box_iou
from rowsight.core.errors import InputError
from rowsight.detect.onnx.letterbox import box_masks

LayoutKind = Literal["v8", "v5"]
Shape = tuple[int, ...]

#: Most candidates that enter NMS (the highest-scoring ones), as the exporters' predictors cap them.
MAX_NMS_CANDIDATES = 30_000


@dataclass(frozen=True)
class OutputLayout:
    """Where a model's predictions and prototypes are, and how to read them.

    Attributes:
        kind: ``"v8"`` (YOLOv8/YOLO11, channels-first, no objectness) or ``"v5"`` (channels-last, objectness).
        nc: Number of classes.
        nm: Number of mask coefficients per prediction (0: a detection model).
        pred_index: Index of the prediction output among the model's outputs.
        proto_index: Index of the prototype output, or ``None``.
    """

    kind: LayoutKind
    nc: int
    nm: int
    pred_index: int
    proto_index: int | None

    @property
    def channels(self) -> int:
        """Values per prediction: ``4 + nc + nm`` (v8) or ``5 + nc + nm`` (v5)."""
        return (4 if self.kind == "v8" else 5) + self.nc + self.nm

    def describe(self) -> str:
        """E.g. ``"YOLOv8 segmentation (1, 4+2+32, N) with prototypes (1, 32, mh, mw)"``."""
        what = "segmentation" if self.nm else "detection"
        if self.kind == "v8":
            shape = f"(1, 4+{self.nc}{f'+{self.nm}' if self.nm else ''}, N)"
        else:
            shape = f"(1, N, 5+{self.nc}{f'+{self.nm}' if self.nm else ''})"
        protos = f" with prototypes (1, {self.nm}, mh, mw)" if self.nm else ""
        return f"YOLO{self.kind} {what} {shape}{protos}"


@dataclass(frozen=True)
class Candidates:
    """Predictions of one image that passed the confidence threshold (input pixels).

    Attributes:
        xyxy: ``(K, 4)`` float64 boxes ``[x1, y1, x2, y2]``, input pixels.
        scores: ``(K,)`` float64 confidences in ``[0, 1]``.
        class_ids: ``(K,)`` int64 model class ids in ``[0, nc)``.
        coefs: ``(K, nm)`` float32 mask coefficients (``nm`` = 0 for detection models).
    """

    xyxy: NDArray[np.float64]
    scores: NDArray[np.float64]
    class_ids: NDArray[np.int64]
    coefs: NDArray[np.float32]

    def __len__(self) -> int:
        return len(self.scores)

    def take(self, index: NDArray[np.int64]) -> Candidates:
        """The candidates at *index*, in that order."""
        return Candidates(self.xyxy[index], self.scores[index], self.class_ids[index], self.coefs[index])


def _shape_text(name: str, shape: Sequence[int | str | None]) -> str:
    return f"output {name!r} of shape ({', '.join(str(d) for d in shape)})"


def detect_layout(shapes: Sequence[Sequence[int]], names: Sequence[str], nc: int | None,
                  source: str | Path | None = None, names_from: str = "") -> OutputLayout:
    """The layout of a model from its output shapes.

    Args:
        shapes: Each output's concrete shape, in the model's output order.
        names: Each output's name (for messages).
        nc: The number of classes when known (the model's or the user's class names), else ``None``.
        source: The model file, for messages.
        names_from: Where the class names came from (``"the metadata"``, a names file), for messages.

    Returns:
        The layout.

    Raises:
        InputError: No single rank-3 prediction output with batch 1, more than one rank-4 prototype output, an
            output of another rank, too few channels for one class, or a channel count that fits neither
            layout with *nc* classes and the prototypes' ``nm`` (one line naming *source* and the shapes).
    """
    ranks = [len(s) for s in shapes]
    shown = ", ".join(_shape_text(n, s) for n, s in zip(names, shapes, strict=True))
    def expected(extra: str = "") -> str:
        return (f"a YOLO output (1, 4+nc[+nm], N) (YOLOv8/YOLO11) or (1, N, 5+nc[+nm]) (YOLOv5){extra}, with "
                "prototypes (1, nm, mh, mw) for segmentation models")

    if ranks.count(3) != 1 or ranks.count(4) > 1 or any(r not in (3, 4) for r in ranks):
        raise InputError(source, expected(), shown or "no outputs")
    pi = ranks.index(3)
    qi = ranks.index(4) if 4 in ranks else None
    pred = tuple(int(d) for d in shapes[pi])
    nm = 0
    if qi is not None:
        proto = tuple(int(d) for d in shapes[qi])
        if proto[0] != 1 or min(proto[1:]) < 1:
            raise InputError(source, "a prototype output of shape (1, nm, mh, mw)", _shape_text(names[qi], proto))
        nm = proto[1]
    if pred[0] != 1:
        raise InputError(source, "a prediction output for a batch of 1 image", _shape_text(names[pi], pred))
    a, b = pred[1], pred[2]
    if nc is not None:
        fits: list[LayoutKind] = [k for k, ok in (("v8", a == 4 + nc + nm), ("v5", b == 5 + nc + nm)) if ok]
        if not fits:
            with_nm = f"+{nm} mask coefficients" if nm else ""
            of = f" of {names_from}" if names_from else ""
            raise InputError(source, f"{nc} class scores{with_nm} per prediction (the {nc} class names{of}): an "
                             f"output (1, {4 + nc + nm}, N) (YOLOv8/YOLO11) or (1, N, {5 + nc + nm}) (YOLOv5)", shown)
        kind: LayoutKind = fits[0] if len(fits) == 1 else ("v8" if a < b else "v5")
        return OutputLayout(kind, nc, nm, pi, qi)
    if a == b:
        raise InputError(source, expected(" (the channel axis much shorter than the N axis)"), shown)
    kind = "v8" if a < b else "v5"
    classes = (a - 4 if kind == "v8" else b - 5) - nm
    if classes < 1:
        raise InputError(source, expected(" with at least one class (nc >= 1)"), shown)
    return OutputLayout(kind, classes, nm, pi, qi)


def check_outputs(outputs: Sequence[NDArray[np.generic]], layout: OutputLayout,
                  source: str | Path | None = None) -> None:
    """Refuse outputs of one inference that do not have the layout's shapes (a model with dynamic outputs).

    Raises:
        InputError: Wrong count, rank or channel count (one line).
    """
    pred = outputs[layout.pred_index] if layout.pred_index < len(outputs) else None
    axis = 1 if layout.kind == "v8" else 2
    ok = pred is not None and pred.ndim == 3 and pred.shape[0] == 1 and pred.shape[axis] == layout.channels
    if ok and layout.proto_index is not None:
        proto = outputs[layout.proto_index] if layout.proto_index < len(outputs) else None
        ok = proto is not None and proto.ndim == 4 and proto.shape[:2] == (1, layout.nm)
    if not ok:
        got = ", ".join(f"shape {tuple(o.shape)}" for o in outputs)
        raise InputError(source, f"outputs of the model's layout, {layout.describe()}", got)


def decode(outputs: Sequence[NDArray[np.generic]], layout: OutputLayout, conf_threshold: float) -> Candidates:
    """The predictions of one inference that score above *conf_threshold*.

    Rows with a non-finite value, a box of no width or height, or a score not above the threshold are dropped;
    scores are clipped to ``[0, 1]``. At most :data:`MAX_NMS_CANDIDATES` (the best) are kept.

    Args:
        outputs: The model's outputs (checked with :func:`check_outputs` first).
        layout: Their layout.
        conf_threshold: Least score kept (exclusive), in ``[0, 1]``.

    Returns:
        The candidates, best score first (ties in output order).
    """
    raw = np.asarray(outputs[layout.pred_index])[0]
    pred = raw.T if layout.kind == "v8" else raw  # (N, C)
    start = 4 if layout.kind == "v8" else 5
    cls = pred[:, start:start + layout.nc].astype(np.float64)
    if layout.kind == "v5":
        cls = cls * pred[:, 4:5].astype(np.float64)  # objectness × class score
    class_ids = np.argmax(cls, axis=1) if len(cls) else np.zeros(0, dtype=np.int64)
    scores = np.take_along_axis(cls, class_ids[:, None], axis=1)[:, 0] if len(cls) else np.zeros(0)
    box = pred[:, :4].astype(np.float64)
    keep = np.isfinite(box).all(axis=1) & np.isfinite(scores) & (box[:, 2] > 0) & (box[:, 3] > 0)
    keep &= scores > conf_threshold
    idx = np.flatnonzero(keep)
    idx = idx[np.argsort(-scores[idx], kind="stable")][:MAX_NMS_CANDIDATES]
    cx, cy, w, h = (box[idx, j] for j in range(4))
    xyxy = np.column_stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]).reshape(-1, 4)
    coefs = pred[idx, start + layout.nc:start + layout.nc + layout.nm].astype(np.float32).reshape(len(idx), layout.nm)
    return Candidates(xyxy, np.clip(scores[idx], 0.0, 1.0), class_ids[idx].astype(np.int64), coefs)


def nms(xyxy: NDArray[np.float64], scores: NDArray[np.float64], class_ids: NDArray[np.int64],
        iou_threshold: float, max_detections: int) -> NDArray[np.int64]:
    """Class-wise greedy non-maximum suppression.

    The best-scoring box is kept, every box of its class overlapping it by IoU > *iou_threshold* is removed,
    and so on (boxes of other classes never suppress each other). Ties keep the earlier box.

    Args:
        xyxy: ``(K, 4)`` boxes, pixels.
        scores: ``(K,)`` scores.
        class_ids: ``(K,)`` class ids.
        iou_threshold: Largest IoU two kept boxes of one class may have, in ``[0, 1]``.
        max_detections: Most boxes kept.

    Returns:
        Indices of the kept boxes, best score first.
    """
    order = np.argsort(-np.asarray(scores, dtype=np.float64), kind="stable")
    keep: list[int] = []
    while len(order) and len(keep) < max_detections:
        i = int(order[0])
        keep.append(i)
        rest = order[1:]
        if not len(rest):
            break
        iou = box_iou(xyxy[i:i + 1], xyxy[rest])[0]
        order = rest[(iou <= iou_threshold) | (class_ids[rest] != class_ids[i])]
    return np.asarray(keep, dtype=np.int64)


def instance_masks(coefs: NDArray[np.float32], protos: NDArray[np.generic], xyxy_in: NDArray[np.float64],
                   input_hw: tuple[int, int]) -> NDArray[np.bool_]:
    """Instance masks in input pixels from mask coefficients and prototypes.

    ``sigmoid(coef @ protos.reshape(nm, -1))`` per instance, upsampled to the input size (``cv2.INTER_LINEAR``,
    as ``F.interpolate(..., "bilinear", align_corners=False)``), cropped to its box (the exporters' rule: column
    ``c`` with ``x1 <= c < x2``) and thresholded at 0.5.

    Args:
        coefs: ``(K, nm)`` mask coefficients.
        protos: ``(1, nm, mh, mw)`` prototypes.
        xyxy_in: ``(K, 4)`` boxes in input pixels.
        input_hw: ``(H_in, W_in)`` of the network input.

    Returns:
        ``(K, H_in, W_in)`` bool masks.
    """
    hi, wi = int(input_hw[0]), int(input_hw[1])
    p = np.asarray(protos, dtype=np.float32)[0]
    nm, mh, mw = p.shape
    logits = np.asarray(coefs, dtype=np.float32).reshape(-1, nm) @ p.reshape(nm, mh * mw)
    prob = 1.0 / (1.0 + np.exp(-np.clip(logits, -60.0, 60.0)))
    out = np.zeros((len(prob), hi, wi), dtype=bool)
    for k, m in enumerate(prob.reshape(-1, mh, mw)):
        up = m if (mh, mw) == (hi, wi) else cv2.resize(m, (wi, hi), interpolation=cv2.INTER_LINEAR)
        out[k] = (up > 0.5) & box_masks(xyxy_in[k:k + 1], (hi, wi))[0]
    return out


__all__ = ["MAX_NMS_CANDIDATES", "Candidates", "OutputLayout", "check_outputs", "decode", "detect_layout",
           "instance_masks", "nms"]
