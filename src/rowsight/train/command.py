"""``rowsight train detector``: gather the training data, train, export the ONNX model with its provenance.

The data: ``sim_images`` simulator images (random looks from ``sim_seed``), and, when their folders are
given, the CWFID and Skopje images that are not in the held-out fold (``hold_out_fold`` of ``folds``,
round robin over each set's images in name order; ``None``: all of them). The held-out images' names are
recorded in the model, so a benchmark can check that it scores a model only on images it never saw. A user's
labelled dataset (``dataset``: a YOLO folder or a COCO ``.json``, :mod:`rowsight.train.dataset`) is trained on
whole; alone it gives the model its own class names.
"""

from __future__ import annotations

import logging
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import reduce
from operator import add
from pathlib import Path
from typing import Any

from rowsight.core.errors import InputError
from rowsight.train.augment import AugmentConfig, prescale
from rowsight.train.data import (
    CLASS_NAMES,
    Sample,
    real_samples,
    sim_samples,
)
from rowsight.train.fit import TrainConfig, describe, export_onnx, train, update_provenance

log = logging.getLogger(__name__)

#: Sampling weight of the user's ``--dataset`` in a batch (against ``sim`` 0.4, ``cwfid`` 0.3, ``skopje`` 0.3 of
#: :class:`TrainConfig`; only the sources present count).
DATASET_WEIGHT = 0.5
#: Images are shrunk to this longer side before augmenting (the largest zoom of a 640 px input).
PRESCALE_PX = 1088


@dataclass(frozen=True)
class DetectorTraining:
    """What to train on and how (mirrors ``rowsight train detector``'s options).

    Attributes:
        out: The ``.onnx`` file to write.
        sim_images: Simulator images (one per random look); 0 for none.
        sim_seed: First look seed.
        cwfid: CWFID folder, or ``None``.
        skopje: Skopje carrot folder, or ``None``.
        folds: Cross-validation folds of the real sets.
        hold_out_fold: The fold left out of training (``None``: train on every real image).
        input_px: The exported model's square input side.
        config: The optimisation and augmentation.
        dataset: A labelled dataset (YOLO folder or COCO ``.json``), or ``None``.
        dataset_images: The COCO dataset's images folder (default: the ``.json``'s folder).
    """

    out: Path
    sim_images: int = 120
    sim_seed: int = 1000
    cwfid: Path | None = None
    skopje: Path | None = None
    folds: int = 2
    hold_out_fold: int | None = 0
    input_px: int = 640
    config: TrainConfig = field(default_factory=TrainConfig)
    dataset: Path | None = None
    dataset_images: Path | None = None

    @property
    def dataset_only(self) -> bool:
        """Trained on the user's dataset alone (the model then gets the dataset's class names)."""
        return self.dataset is not None and self.sim_images == 0 and self.cwfid is None and self.skopje is None

    def __post_init__(self) -> None:
        if self.folds < 2 and self.hold_out_fold is not None:
            raise InputError(None, "at least 2 folds to hold one out", str(self.folds))
        if self.hold_out_fold is not None and not 0 <= self.hold_out_fold < self.folds:
            raise InputError(None, f"a held-out fold in 0..{self.folds - 1}", str(self.hold_out_fold))
        if self.input_px % 32 or not 128 <= self.input_px <= 2048:
            raise InputError(None, "an input size that is a multiple of 32 in 128..2048", str(self.input_px))
        if self.sim_images < 0:
            raise InputError(None, "a non-negative number of simulator images", str(self.sim_images))


def gather(t: DetectorTraining) -> tuple[list[Sample], dict[str, Any], tuple[str, ...]]:
    """The training samples, a record of which images they are (and which were held out), and the class names."""
    samples: list[Sample] = [prescale(s, PRESCALE_PX) for s in sim_samples(t.sim_images, t.sim_seed)]
    record: dict[str, Any] = {"sim": {"images": t.sim_images, "first_look_seed": t.sim_seed}}
    samples += [prescale(s, PRESCALE_PX) for s in real_samples(t.cwfid, t.skopje, t.folds, t.hold_out_fold, record)]
    names = CLASS_NAMES
    if t.dataset is not None:
        from rowsight.train.dataset import labelled_samples, onto_class_names

        own, user = labelled_samples(t.dataset, t.dataset_images)
        if t.dataset_only:
            names = own
        else:
            user = onto_class_names(own, user, CLASS_NAMES, t.dataset)
        record["dataset"] = {"path": str(t.dataset), "images": len(user), "class_names": list(own)}
        samples += [prescale(s, PRESCALE_PX) for s in user]
    return samples, record, names


def train_detector(t: DetectorTraining, command: str = "",
                   progress: Callable[[int, int, float], None] | None = None) -> Path:
    """Train and export a detector as *t* says; returns the written model's path.

    Raises:
        InputError: Bad options or data folders.
        RowsightError: PyTorch (the ``train`` extra) is not installed.
    """
    from rowsight import __version__

    t0 = time.time()
    samples, record, names = gather(t)
    if not samples:
        raise InputError(None, "training images (--sim-images, --cwfid, --skopje or --dataset)", "none")
    log.info("training on %d images", len(samples))
    cfg = t.config
    if t.dataset is not None and "dataset" not in cfg.source_weights:
        cfg = replace(cfg, source_weights={**cfg.source_weights, "dataset": DATASET_WEIGHT})
    model = train(samples, names, cfg, progress)
    provenance = {
        "command": command,
        "rowsight": __version__,
        "python": platform.python_version(),
        "data": record,
        "folds": t.folds,
        "hold_out_fold": t.hold_out_fold,
        "train_config": describe(cfg),
        "train_seconds": round(time.time() - t0, 1),
        "class_names": list(names),
    }
    out = export_onnx(model, names, t.out, t.input_px, provenance)
    real = [s for s in samples if s.source == "cwfid"] or [s for s in samples if s.source != "sim"] or samples
    rec, f1 = choose_thresholds(out, real)
    update_provenance(out, recommended=rec, recommended_f1_on_training_images=round(f1, 4),
                      recommended_chosen_on=sorted({s.source for s in real}))
    return out


#: Candidate detector thresholds (:func:`choose_thresholds`): score and (class-agnostic) NMS IoU.
CONF_GRID = (0.3, 0.35, 0.4, 0.45, 0.5)
NMS_GRID = (0.3, 0.4, 0.5)


def choose_thresholds(model: Path, samples: list[Sample]) -> tuple[dict[str, float | bool], float]:
    """The score and class-agnostic NMS thresholds that give *model* the best plant F1 (box IoU ≥ 0.5) on
    *samples* — its own training images, never the held-out ones — and that F1."""
    from rowsight.core.frame import Frame
    from rowsight.detect.onnx import OnnxDetector
    from rowsight.eval.segmentation import match_plants

    best: tuple[float, float, float] = (-1.0, CONF_GRID[0], NMS_GRID[0])
    for iou in NMS_GRID:
        det = OnnxDetector(model, conf_threshold=min(CONF_GRID), iou_threshold=iou, agnostic_nms=True)
        found = [(det.detect(Frame(s.image_bgr, 0, 0.0)), s.xyxy) for s in samples]
        for conf in CONF_GRID:
            f1 = reduce(add, (match_plants(d.xyxy[d.scores > conf], gt, 0.5)[0] for d, gt in found)).f1
            if f1 > best[0]:
                best = (f1, conf, iou)
    return {"conf_threshold": best[1], "iou_threshold": best[2], "agnostic_nms": True}, best[0]


def training_config(iterations: int, batch: int, crop_px: int, seed: int, threads: int, width: int,
                    input_px: int = 640) -> TrainConfig:
    """A :class:`TrainConfig` from the command's options."""
    if crop_px % 32 or not 64 <= crop_px <= 1024:
        raise InputError(None, "a crop size that is a multiple of 32 in 64..1024", str(crop_px))
    if iterations < 1 or batch < 1 or threads < 1 or width < 8:
        raise InputError(None, "iterations, batch and threads ≥ 1 and width ≥ 8",
                         f"{iterations}, {batch}, {threads}, {width}")
    return TrainConfig(iterations=iterations, batch=batch, seed=seed, threads=threads, width=width,
                       augment=AugmentConfig(crop_px=crop_px, input_px=input_px))


__all__ = ["CONF_GRID", "NMS_GRID", "PRESCALE_PX", "DetectorTraining", "choose_thresholds", "gather",
           "train_detector", "training_config"]
