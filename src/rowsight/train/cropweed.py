"""``rowsight train crop-classifier``: the crop-versus-everything classifier (scikit-learn → ONNX).

Data: the annotated plants of CWFID and the Skopje carrot field outside the held-out fold (round robin by
name, as for the detector, so the two can be cross-validated together). Each plant's features
(:func:`rowsight.vision.plant_features.plant_features`) are computed from the image's vegetation mask as
the detectors see it (:meth:`~rowsight.detect.vegetation.VegetationDetector.segment`, not the ground-truth
mask) inside its box and inside ``jitter_copies`` jittered copies of the box (a detector's boxes are a
little bigger, smaller or shifted). Crops and weeds are weighted to the same total within each data set.
**Simulated weeding scenes** (``sim_weeding``, for the weeding gantry's lettuce): each seed's scene is drawn by
the weeding simulator (:func:`rowsight.sim.weeding.draw_scene`, in memory) and segmented by the RGB-D
detector's own colour segmentation (:meth:`rowsight.detect.rgbd.RGBDPlantDetector.segment`: the parts the
classifier is asked about at run time, before any depth merging); each part is labelled by the ground-truth
instance covering most of its plant pixels (a part on no plant — a stone, residue — is a weed: everything
that is not the crop is). Keep the training seeds disjoint from the seeds a bench reports on.

The model: scikit-learn's ``GradientBoostingClassifier`` (shallow trees; the histogram variant's ONNX
converter fails on this onnx release), exported with ``skl2onnx`` and stamped with the features, the crop and
the provenance (the ``train`` extra holds both libraries; running the model needs ONNX Runtime only).
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Sequence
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
        sim_weeding: Simulated weeding scene seeds to train on (``()``: none).
        crop: The crop the classifier names (``"carrot"`` for CWFID / Skopje; ``"lettuce"`` for the weeding
            simulator).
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
    sim_weeding: tuple[int, ...] = ()
    crop: str = "carrot"

    def __post_init__(self) -> None:
        if not isinstance(self.crop, str) or not self.crop.strip():
            raise InputError(None, "a crop name", repr(self.crop))
        if (self.cwfid is not None or self.skopje is not None) and self.crop.strip().casefold() != "carrot":
            raise InputError(None, "crop 'carrot' with CWFID / Skopje (their crop)", repr(self.crop))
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


def format_seeds(seeds: Sequence[int], one_as_range: bool = False) -> str | list[int]:
    """The inverse of :func:`parse_seeds` for provenance: ``"a-b"`` for a contiguous run of seeds (one seed:
    ``"a"``, or ``"a-a"`` with *one_as_range*), else the list."""
    s = [int(v) for v in seeds]
    if len(s) == 1 and not one_as_range:
        return str(s[0])
    return f"{s[0]}-{s[-1]}" if s and s == list(range(s[0], s[0] + len(s))) else s


def parse_seeds(text: str, option: str = "--sim-weeding") -> tuple[int, ...]:
    """Seeds from ``"1000-1039"``, ``"3,5,9"`` or a mix (``"0-4,9"``); ranges are inclusive.

    Raises:
        InputError: Not a list of non-negative integers and ranges.
    """
    out: list[int] = []
    try:
        for part in str(text).split(","):
            part = part.strip()
            if "-" in part:
                a, b = (int(x) for x in part.split("-", 1))
                if b < a or b - a > 100_000:
                    raise ValueError(part)
                out.extend(range(a, b + 1))
            elif part:
                out.append(int(part))
    except ValueError:
        raise InputError(option, "seeds such as 1000-1039 or 3,5,9", repr(text)) from None
    if not out or min(out) < 0:
        raise InputError(option, "at least one non-negative seed", repr(text))
    return tuple(dict.fromkeys(out))


def part_labels(parts: NDArray[np.integer], instances: NDArray[np.integer], crop_ids: NDArray[np.integer]
                ) -> NDArray[np.int64]:
    """``(K,)`` 1 = crop for each part ``1 … K`` of *parts*: its majority ground-truth instance is in *crop_ids*.

    Only the part's pixels on a plant vote (the closing also covers soil between leaves); a part on no plant
    is a weed (0).
    """
    lab = np.asarray(parts, dtype=np.int64).ravel()
    inst = np.asarray(instances, dtype=np.int64).ravel()
    k = int(lab.max(initial=0))
    sel = (lab > 0) & (inst > 0)
    y = np.zeros(k, np.int64)
    if not sel.any():
        return y
    pairs, counts = np.unique(np.column_stack([lab[sel] - 1, inst[sel]]), axis=0, return_counts=True)
    order = np.lexsort((-counts, pairs[:, 0]))
    pairs = pairs[order]
    first = np.unique(pairs[:, 0], return_index=True)[1]
    best = pairs[first]
    y[best[:, 0]] = np.isin(best[:, 1], np.asarray(crop_ids, dtype=np.int64)).astype(np.int64)
    return y


def sim_weeding_features(seeds: tuple[int, ...], crop: str, copies: int, rng: np.random.Generator
                         ) -> tuple[list[NDArray[np.float32]], list[NDArray[np.int64]], dict[str, Any]]:
    """Features and labels of the parts of the simulated weeding scenes *seeds* (see the module docstring)."""
    from rowsight.detect.rgbd import RGBDPlantDetector
    from rowsight.sim.weeding import WeedingSceneConfig, draw_scene
    from rowsight.vision.plant_geometry import plant_geometry

    det = RGBDPlantDetector(crop=crop, classifier="none", depth_merge=False, row_prior=False)
    cfg = WeedingSceneConfig(crop=crop)  # type: ignore[arg-type]
    xs, ys = [], []
    for seed in seeds:
        scene = draw_scene(seed, cfg)
        seg = det.segment(scene.top)
        geo = plant_geometry(seg.labels)
        if not len(geo):
            continue
        crop_ids = np.array([p.id for p in scene.plants if p.is_crop], np.int64)
        y = part_labels(seg.labels, scene.instances, crop_ids)
        bgr, veg = scene.top.bgr, seg.labels > 0
        boxes = [geo.xyxy] + [jitter_boxes(geo.xyxy, rng, bgr.shape[:2]) for _ in range(copies)]
        xs.append(np.concatenate([plant_features(bgr, veg, b).values for b in boxes]))
        ys.append(np.tile(y, len(boxes)))
    return xs, ys, {"sim_weeding": {"seeds": f"{min(seeds)}-{max(seeds)}" if seeds == tuple(
        range(min(seeds), max(seeds) + 1)) else list(seeds), "scenes": len(seeds), "crop": crop}}


def gather_features(t: CropClassifierTraining) -> tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.str_],
                                                        dict[str, Any]]:
    """Training features ``(M, F)``, labels ``(M,)``, each row's data set and the record of the images used."""
    from rowsight.detect.vegetation import VegetationDetector

    veg = VegetationDetector()
    rng = np.random.default_rng(t.seed)
    record: dict[str, Any] = {}
    xs, ys, gs = [], [], []
    if t.cwfid is not None or t.skopje is not None:
        for s in real_samples(t.cwfid, t.skopje, t.folds, t.hold_out_fold, record):
            x, y = sample_features(s, veg.segment(s.image_bgr), t.jitter_copies, rng)
            xs.append(x)
            ys.append(y)
            gs.append(np.full(len(y), s.source))
    if t.sim_weeding:
        sx, sy, rec = sim_weeding_features(t.sim_weeding, t.crop.strip().casefold(), t.jitter_copies, rng)
        xs += sx
        ys += sy
        gs += [np.full(len(y), "sim_weeding") for y in sy]
        record.update(rec)
    if not xs:
        raise InputError(None, "training plants (--cwfid, --skopje or --sim-weeding)", "none")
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
    cfg = {k: v for k, v in asdict(t).items() if k not in ("out", "cwfid", "skopje", "sim_weeding", "crop")}
    provenance = {"command": command, "rowsight": __version__, "python": platform.python_version(),
                  "data": record, "plants": int(len(y) // (1 + t.jitter_copies)), "crop_fraction":
                  round(float(y.mean()), 4), "config": cfg, "train_seconds": round(time.time() - t0, 1)}
    return export_classifier(clf, t.out, t.crop.strip().casefold(), provenance)


__all__ = [
    "CropClassifierTraining",
    "balanced_weights",
    "export_classifier",
    "fit_classifier",
    "gather_features",
    "jitter_boxes",
    "parse_seeds",
    "part_labels",
    "sample_features",
    "sim_weeding_features",
    "train_crop_classifier",
]
