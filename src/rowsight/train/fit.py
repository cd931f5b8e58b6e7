"""Training the plant detector: target assignment, loss, the optimisation loop and the ONNX export.

**Assignment** (FCOS-style, per level): a plant is a target of the level whose size band holds its larger
box side (:data:`SIZE_BANDS`, overlapping), at the cells whose centres lie inside its box and within
``center_radius`` cells of its centre (the centre cell always); a cell claimed by two plants goes to the
smaller one. **Loss**: focal binary cross-entropy on the class scores of every cell (normalised by the
number of positive cells) plus ``box_weight`` × GIoU loss of the positive cells' boxes.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.train.augment import AugmentConfig, augment
from rowsight.train.data import Sample
from rowsight.train.model import STRIDES, build_model, decode_level, export_wrapper, require_torch

log = logging.getLogger(__name__)

#: Larger box side (input px) each level is responsible for: ``[lo, hi)``.
SIZE_BANDS: tuple[tuple[float, float], ...] = ((0.0, 96.0), (48.0, 192.0), (128.0, math.inf))


@dataclass(frozen=True)
class TrainConfig:
    """One training run.

    Attributes:
        iterations: Optimiser steps. More is better until the (small) real sets are over-fitted.
        batch: Crops per step.
        lr: Peak AdamW learning rate (cosine decay after ``warmup`` steps).
        weight_decay: AdamW weight decay.
        warmup: Linear warm-up steps.
        width: Network width (:func:`rowsight.train.model.build_model`).
        center_radius: Positive cells lie within this many cells of a plant's centre.
        box_weight: Weight of the GIoU loss against the focal loss.
        source_weights: Sampling weight of each source (``sim``, ``cwfid``, ``skopje``) in a batch.
        seed: Seed of initialisation, sampling and augmentation.
        threads: PyTorch CPU threads.
        augment: The augmentation.
    """

    iterations: int = 2500
    batch: int = 16
    lr: float = 3e-3
    weight_decay: float = 5e-4
    warmup: int = 150
    width: int = 32
    center_radius: float = 2.5
    box_weight: float = 2.0
    source_weights: dict[str, float] = field(default_factory=lambda: {"sim": 0.4, "cwfid": 0.3, "skopje": 0.3})
    seed: int = 0
    threads: int = 2
    augment: AugmentConfig = field(default_factory=AugmentConfig)


def level_shapes(side_px: int) -> list[tuple[int, int]]:
    """Grid ``(h, w)`` of every level for a square input of *side_px*."""
    return [(side_px // s, side_px // s) for s in STRIDES]


def assign(boxes: NDArray[np.float64], classes: NDArray[np.int64], side_px: int, num_classes: int,
           center_radius: float) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_]]:
    """Targets of one crop: class targets ``(N, nc)``, box targets ``(N, 4)`` xyxy and positives ``(N,)``."""
    shapes = level_shapes(side_px)
    n = sum(h * w for h, w in shapes)
    cls_t = np.zeros((n, num_classes), np.float32)
    box_t = np.zeros((n, 4), np.float32)
    best = np.full(n, np.inf)
    off = 0
    for (h, w), s, (lo, hi) in zip(shapes, STRIDES, SIZE_BANDS, strict=True):
        cx = (np.arange(w) + 0.5) * s
        cy = (np.arange(h) + 0.5) * s
        for b, c in zip(boxes, classes, strict=True):
            x0, y0, x1, y1 = b
            side = max(x1 - x0, y1 - y0)
            if not lo <= side < hi:
                continue
            gx, gy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
            r = center_radius * s
            inx = (cx > x0) & (cx < x1) & (np.abs(cx - gx) < r)
            iny = (cy > y0) & (cy < y1) & (np.abs(cy - gy) < r)
            m = iny[:, None] & inx[None, :]
            ci, cj = min(int(gy // s), h - 1), min(int(gx // s), w - 1)
            m[ci, cj] = True
            idx = off + np.flatnonzero(m.ravel())
            area = (x1 - x0) * (y1 - y0)
            take = idx[area < best[idx]]
            best[take] = area
            cls_t[take] = 0.0
            cls_t[take, c] = 1.0
            box_t[take] = b
        off += h * w
    return cls_t, box_t, np.isfinite(best)


def _giou_loss(torch: Any, p: Any, t: Any) -> Any:
    ix0, iy0 = torch.maximum(p[:, 0], t[:, 0]), torch.maximum(p[:, 1], t[:, 1])
    ix1, iy1 = torch.minimum(p[:, 2], t[:, 2]), torch.minimum(p[:, 3], t[:, 3])
    inter = (ix1 - ix0).clamp(min=0) * (iy1 - iy0).clamp(min=0)
    ap = (p[:, 2] - p[:, 0]).clamp(min=0) * (p[:, 3] - p[:, 1]).clamp(min=0)
    at = (t[:, 2] - t[:, 0]) * (t[:, 3] - t[:, 1])
    union = ap + at - inter + 1e-6
    ex0, ey0 = torch.minimum(p[:, 0], t[:, 0]), torch.minimum(p[:, 1], t[:, 1])
    ex1, ey1 = torch.maximum(p[:, 2], t[:, 2]), torch.maximum(p[:, 3], t[:, 3])
    hull = (ex1 - ex0) * (ey1 - ey0) + 1e-6
    return 1.0 - inter / union + (hull - union) / hull


def loss_of(torch: Any, outputs: list[Any], cls_t: Any, box_t: Any, pos: Any, box_weight: float) -> tuple[Any, ...]:
    """Total, focal and GIoU losses of a batch."""
    boxes, logits = zip(*(decode_level(o, s) for o, s in zip(outputs, STRIDES, strict=True)), strict=True)
    pb, pl = torch.cat(boxes, 1), torch.cat(logits, 1)
    n_pos = pos.sum().clamp(min=1).float()
    prob = torch.sigmoid(pl)
    ce = torch.nn.functional.binary_cross_entropy_with_logits(pl, cls_t, reduction="none")
    p_t = prob * cls_t + (1 - prob) * (1 - cls_t)
    alpha = 0.25 * cls_t + 0.75 * (1 - cls_t)
    focal = (alpha * (1 - p_t) ** 2 * ce).sum() / n_pos
    giou = _giou_loss(torch, pb[pos], box_t[pos]).sum() / n_pos if bool(pos.any()) else pb.sum() * 0.0
    return focal + box_weight * giou, focal, giou


def _batches(samples: Sequence[Sample], cfg: TrainConfig, num_classes: int, rng: np.random.Generator
             ) -> Callable[[], tuple[NDArray[np.float32], ...]]:
    by_source: dict[str, list[Sample]] = {}
    for s in samples:
        by_source.setdefault(s.source, []).append(s)
    names = sorted(by_source)
    w = np.array([cfg.source_weights.get(n, 0.0) for n in names], np.float64)
    if w.sum() <= 0:
        raise InputError("training data", "samples of a source with a positive weight", ", ".join(names))
    w /= w.sum()
    side = cfg.augment.crop_px

    def draw() -> tuple[NDArray[np.float32], ...]:
        imgs, cts, bts, ps = [], [], [], []
        for _ in range(cfg.batch):
            src = by_source[names[int(rng.choice(len(names), p=w))]]
            img, boxes, cls = augment(src[int(rng.integers(len(src)))], cfg.augment, rng)
            c, b, p = assign(boxes, cls, side, num_classes, cfg.center_radius)
            imgs.append(img[..., ::-1].transpose(2, 0, 1).astype(np.float32) / 255.0)
            cts.append(c)
            bts.append(b)
            ps.append(p)
        return np.stack(imgs), np.stack(cts), np.stack(bts), np.stack(ps)

    return draw


def train(samples: Sequence[Sample], class_names: Sequence[str], cfg: TrainConfig = TrainConfig(),
          progress: Callable[[int, int, float], None] | None = None) -> Any:
    """Train a detector on *samples*; returns the trained ``torch.nn.Module`` (eval mode).

    Raises:
        InputError: No samples, or no source with a positive sampling weight.
        RowsightError: PyTorch is not installed.
    """
    torch = require_torch()
    if not samples:
        raise InputError("training data", "at least one sample", "none")
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(max(int(cfg.threads), 1))
    rng = np.random.default_rng(cfg.seed)
    model = build_model(len(class_names), cfg.width)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)

    def lr_at(i: int) -> float:
        if i < cfg.warmup:
            return cfg.lr * (i + 1) / cfg.warmup
        t = (i - cfg.warmup) / max(cfg.iterations - cfg.warmup, 1)
        return cfg.lr * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * t)))

    draw = _batches(samples, cfg, len(class_names), rng)
    model.train()
    avg = 0.0
    for i in range(cfg.iterations):
        for g in opt.param_groups:
            g["lr"] = lr_at(i)
        x, ct, bt, p = (torch.from_numpy(a) for a in draw())
        total, _, _ = loss_of(torch, model(x), ct, bt, p, cfg.box_weight)
        opt.zero_grad(set_to_none=True)
        total.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
        opt.step()
        v = float(total.detach())
        avg = v if i == 0 else 0.98 * avg + 0.02 * v
        if progress is not None:
            progress(i + 1, cfg.iterations, avg)
    return model.eval()


def export_onnx(model: Any, class_names: Sequence[str], out: str | Path, input_px: int = 640,
                provenance: dict[str, Any] | None = None) -> Path:
    """Write *model* as ONNX in the YOLOv8 detection layout with ultralytics-style metadata.

    Metadata: ``names`` (a dict literal ``{0: 'carrot', …}``, as ultralytics writes it), ``imgsz``
    (``[H, W]``), ``stride``, ``task`` (``detect``), and ``rowsight`` (JSON: how the model was made).
    """
    torch = require_torch()
    import onnx

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    dummy = torch.zeros(1, 3, input_px, input_px)
    tmp = out.with_suffix(".tmp.onnx")
    torch.onnx.export(export_wrapper(model), (dummy,), str(tmp), input_names=["images"], output_names=["output0"],
                      opset_version=17, dynamo=False)
    m = onnx.load(str(tmp))
    meta = {"names": repr(dict(enumerate(class_names))), "imgsz": json.dumps([input_px, input_px]),
            "stride": str(max(STRIDES)), "task": "detect", "rowsight": json.dumps(provenance or {}, sort_keys=True)}
    del m.metadata_props[:]
    for k, v in meta.items():
        m.metadata_props.add(key=k, value=v)
    onnx.save(m, str(out))
    tmp.unlink(missing_ok=True)
    return out


def update_provenance(path: str | Path, **entries: Any) -> None:
    """Merge *entries* into the ``rowsight`` JSON metadata of the ONNX model at *path* (rewritten in place)."""
    import onnx

    m = onnx.load(str(path))
    prov: dict[str, Any] = {}
    for p in m.metadata_props:
        if p.key == "rowsight":
            prov = json.loads(p.value or "{}")
    prov.update(entries)
    keep = [(p.key, p.value) for p in m.metadata_props if p.key != "rowsight"]
    del m.metadata_props[:]
    for k, v in [*keep, ("rowsight", json.dumps(prov, sort_keys=True))]:
        m.metadata_props.add(key=k, value=v)
    tmp = Path(path).with_suffix(".tmp.onnx")
    onnx.save(m, str(tmp))
    tmp.replace(path)


def describe(cfg: TrainConfig) -> dict[str, Any]:
    """*cfg* as JSON-ready data (for the model's provenance)."""
    d = asdict(cfg)
    d["augment"] = asdict(cfg.augment)
    return d


__all__ = ["SIZE_BANDS", "TrainConfig", "assign", "describe", "export_onnx", "level_shapes", "loss_of", "train",
           "update_provenance"]

