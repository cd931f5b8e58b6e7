"""``rowsight train crop-classifier``: the crop-versus-everything classifier (scikit-learn → ONNX).

Data: the annotated plants of CWFID and the Skopje carrot field outside the held-out fold (round robin by
name, as for the detector, so the two can be cross-validated together). Each plant's features
(:func:`rowsight.vision.plant_features.plant_features`) are computed from the image's vegetation mask as
the detectors see it (:meth:`~rowsight.detect.vegetation.VegetationDetector.segment`, not the ground-truth
mask) inside its box and inside ``jitter_copies`` jittered copies of the box (a detector's boxes are a
little bigger, smaller or shifted). Crops and weeds are weighted to the same total within each data set.
The model: scikit-learn's ``GradientBoostingClassifier`` (shallow trees; the histogram variant's ONNX
converter fails on this onnx release), exported with ``skl2onnx`` and stamped with the features, the crop and
the provenance (the ``train`` extra holds both libraries; running the model needs ONNX Runtime only).
"""

from __future__ import annotations

import json
import platform
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.boxes import clip_boxes
from rowsight.core.errors import InputError, RowsightError
from rowsight.detect.cropweed import KIND
from rowsight.train.data import CARROT, Sample, real_samples
from rowsight.vision.plant_features import FEATURE_NAMES, FEATURES_VERSION, plant_features


@dataclass(frozen=True)
class CropClassifierTraining:
    """What to train on and how (mirrors ``rowsight train crop-classifier``'s options).

    Attributes:
        out: The ``.onnx`` file to write.
        cwfid: CWFID folder, or ``None``.
        skopje: Skopje carrot folder, or ``None``.
        folds: Cross-validation folds of the real sets.
        hold_out_fold: The fold left out (``None``: every image).
        jitter_copies: Extra jittered boxes per plant. More makes the classifier less sensitive to a
            detector's box (and training slower).
        max_iter: Boosting iterations. More fits the training plants closer.
        max_depth: Depth of each tree. Deeper trees learn feature interactions (and overfit sooner).
        learning_rate: Shrinkage of each tree.
        balance: Weight the plants so that, within each data set, crops and weeds weigh the same in total
            (Skopje has 14 weeds per carrot; unweighted, the classifier learns to call doubtful plants weeds,
            and the big carrots it then misses cost most of the crop's pixels).
        seed: Seed of the jitter and the trees.
    """

    out: Path
    cwfid: Path | None = None
    skopje: Path | None = None
    folds: int = 2
    hold_out_fold: int | None = 0
    jitter_copies: int = 2
    max_iter: int = 200
    max_depth: int = 4
    learning_rate: float = 0.1
    balance: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        if self.hold_out_fold is not None and not 0 <= self.hold_out_fold < self.folds:
            raise InputError(None, f"a held-out fold in 0..{self.folds - 1}", str(self.hold_out_fold))
        if self.jitter_copies < 0 or self.max_iter < 1 or self.max_depth < 1 or not 0 < self.learning_rate <= 1:
            raise InputError(None, "jitter copies ≥ 0, iterations and depth ≥ 1, a learning rate in (0, 1]",
                             f"{self.jitter_copies}, {self.max_iter}, {self.max_depth}, {self.learning_rate}")


def _require() -> tuple[Any, Any]:
    try:
        import skl2onnx
        import sklearn.ensemble
    except ImportError:
        raise RowsightError("training the crop classifier needs scikit-learn and skl2onnx: "
                            "pip install 'rowsight[train]'") from None
    return sklearn.ensemble, skl2onnx


def jitter_boxes(xyxy: NDArray[np.float64], rng: np.random.Generator, shape_hw: tuple[int, int]
                 ) -> NDArray[np.float64]:
    """Boxes ``(N, 4)`` scaled by 0.85–1.2 and shifted by up to 10 % of their size, clipped to the image."""
    c = (xyxy[:, :2] + xyxy[:, 2:]) / 2
    half = (xyxy[:, 2:] - xyxy[:, :2]) / 2 * rng.uniform(0.85, 1.2, (len(xyxy), 1))
    c = c + rng.uniform(-0.1, 0.1, (len(xyxy), 2)) * 2 * half
    return clip_boxes(np.concatenate([c - half, c + half], axis=1), shape_hw[1], shape_hw[0])


def sample_features(s: Sample, vegetation: NDArray[np.bool_], copies: int, rng: np.random.Generator
                    ) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """Features ``(M, F)`` and crop labels ``(M,)`` (1 = crop) of *s*'s plants and their jittered copies."""
    y = (s.class_ids == CARROT).astype(np.int64)
    boxes = [s.xyxy] + [jitter_boxes(s.xyxy, rng, s.image_bgr.shape[:2]) for _ in range(copies)]
    feats = [plant_features(s.image_bgr, vegetation, b).values for b in boxes]
    return np.concatenate(feats), np.tile(y, len(boxes))


def balanced_weights(y: NDArray[np.int64], groups: NDArray[np.str_]) -> NDArray[np.float64]:
    """``(M,)`` weights giving crops (``y == 1``) and weeds the same total weight within each group, and each
    group the same total weight; mean 1."""
    w = np.zeros(len(y))
    cells = [(g, c) for g in np.unique(groups) for c in (0, 1) if ((groups == g) & (y == c)).any()]
    for g, c in cells:
        sel = (groups == g) & (y == c)
        w[sel] = 1.0 / sel.sum()
    return w * len(y) / w.sum()


def gather_features(t: CropClassifierTraining) -> tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.str_],
                                                        dict[str, Any]]:
    """Training features ``(M, F)``, labels ``(M,)``, each row's data set and the record of the images used."""
    from rowsight.detect.vegetation import VegetationDetector

    veg = VegetationDetector()
    rng = np.random.default_rng(t.seed)
    record: dict[str, Any] = {}
    xs, ys, gs = [], [], []
    for s in real_samples(t.cwfid, t.skopje, t.folds, t.hold_out_fold, record):
        x, y = sample_features(s, veg.segment(s.image_bgr), t.jitter_copies, rng)
        xs.append(x)
        ys.append(y)
        gs.append(np.full(len(y), s.source))
    if not xs:
        raise InputError(None, "training plants (--cwfid or --skopje)", "none")
    return np.concatenate(xs), np.concatenate(ys), np.concatenate(gs), record


def fit_classifier(x: NDArray[np.float32], y: NDArray[np.int64], t: CropClassifierTraining,
                   groups: NDArray[np.str_] | None = None) -> Any:
    """The fitted scikit-learn classifier (*groups*: each row's data set, for ``balance``)."""
    ensemble, _ = _require()
    if len(np.unique(y)) < 2:
        raise InputError(None, "training plants of both kinds (crop and weed)", f"only class {int(y[0])}")
    clf = ensemble.GradientBoostingClassifier(n_estimators=t.max_iter, max_depth=t.max_depth,
                                              learning_rate=t.learning_rate, random_state=t.seed)
    w = balanced_weights(y, np.zeros(len(y), str) if groups is None else groups) if t.balance else None
    return clf.fit(x, y, sample_weight=w)


def export_classifier(clf: Any, out: Path, crop: str, provenance: dict[str, Any]) -> Path:
    """Write *clf* as ONNX (probabilities as a tensor) with the metadata :class:`CropWeedClassifier` checks."""
    _, skl2onnx = _require()
    onx = skl2onnx.to_onnx(clf, np.zeros((1, len(FEATURE_NAMES)), np.float32), options={"zipmap": False})
    meta = {"kind": KIND, "crop": crop, "features": list(FEATURE_NAMES), "features_version": FEATURES_VERSION,
            "provenance": provenance}
    entry = onx.metadata_props.add()
    entry.key, entry.value = "rowsight", json.dumps(meta)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(onx.SerializeToString())
    return out


def train_crop_classifier(t: CropClassifierTraining, command: str = "") -> Path:
    """Gather, fit and export as *t* says; returns the written model's path.

    Raises:
        InputError: Bad options or data folders, or no plants of one kind.
        RowsightError: scikit-learn or skl2onnx (the ``train`` extra) is not installed.
    """
    from rowsight import __version__

    _require()
    t0 = time.time()
    x, y, groups, record = gather_features(t)
    clf = fit_classifier(x, y, t, groups)
    cfg = {k: v for k, v in asdict(t).items() if k not in ("out", "cwfid", "skopje")}
    provenance = {"command": command, "rowsight": __version__, "python": platform.python_version(),
                  "data": record, "plants": int(len(y) // (1 + t.jitter_copies)), "crop_fraction":
                  round(float(y.mean()), 4), "config": cfg, "train_seconds": round(time.time() - t0, 1)}
    return export_classifier(clf, t.out, "carrot", provenance)


__all__ = [
    "CropClassifierTraining",
    "balanced_weights",
    "export_classifier",
    "fit_classifier",
    "gather_features",
    "jitter_boxes",
    "sample_features",
    "train_crop_classifier",
]
