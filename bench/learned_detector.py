"""The learned (ONNX) plant detector on real images it never saw, against the vegetation detector.

Usage::

    python bench/learned_detector.py --cwfid DIR --skopje DIR --models FOLD0.onnx FOLD1.onnx \\
        [--classifiers CW0.onnx CW1.onnx] [--json OUT] [--markdown OUT] [--speed-frames 30]

Cross-validation: the model of fold *k* was trained (``rowsight train detector --hold-out-fold k``) on the
real images whose index in name order is not ≡ *k* (mod the number of models), plus the simulator; it is
scored here on the images whose index is ≡ *k* only. Every image is scored by exactly one model that never
saw it. The crop classifiers of ``--classifiers`` (``rowsight train crop-classifier --hold-out-fold k``) are
folded the same way. Each detector variant — the model's own classes (``onnx``), the crop classifier's
decision (``onnx+classifier``) and that with the row prior (``onnx+classifier+row``) — is reported per fold
and pooled, with the worst fold:

* **CWFID** (false colour): plant-level precision / recall / F1 at box IoU ≥ 0.5 (one-to-one Hungarian
  matching against the box of each annotated plant's vegetation pixels) and the crop / weed accuracy of the
  matched plants (``--crop carrot``: carrot = crop, every other class = weed);
* **Skopje** (true RGB): per-pixel crop IoU and weed IoU of the ``classes/`` map the detect app writes
  (:func:`rowsight.apps.detect.class_map`), against the labels;
* the same for the ``vegetation`` detector and naive ExG + Otsu connected components (plants only: they
  name no class; on Skopje "all vegetation is crop" and "all vegetation is weed" are their class maps);
* **speed** on one core at the model's input size: frames/s of the model and of the vegetation detector on
  the same images, same run.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit
from rowsight.core.detections import Detections
from rowsight.core.frame import Frame
from rowsight.eval.segmentation import PlantMetrics, match_plants, read_cwfid, vegetation_boxes
from rowsight.train.data import fold_of, skopje_names

CROP = "carrot"


@dataclass
class Tally:
    """Counts pooled over images."""

    plants: PlantMetrics | None = None
    cls_ok: int = 0
    cls_n: int = 0
    inter: dict[int, int] = field(default_factory=lambda: {1: 0, 2: 0})
    union: dict[int, int] = field(default_factory=lambda: {1: 0, 2: 0})
    images: int = 0

    def add_plants(self, det: Detections, gt_xyxy: np.ndarray, gt_crop: np.ndarray, crop_pred: np.ndarray | None
                   ) -> None:
        m, rows, cols = match_plants(det.xyxy, gt_xyxy, 0.5)
        self.plants = m if self.plants is None else self.plants + m
        if crop_pred is not None:
            self.cls_ok += int((crop_pred[rows] == gt_crop[cols]).sum())
            self.cls_n += len(rows)
        self.images += 1

    def add_pixels(self, pred: np.ndarray, truth: np.ndarray) -> None:
        for c in (1, 2):
            p, t = pred == c, truth == c
            self.inter[c] += int((p & t).sum())
            self.union[c] += int((p | t).sum())
        self.images += 1

    def pool(self, other: Tally) -> None:
        """Add *other*'s counts to these."""
        if other.plants is not None:
            self.plants = other.plants if self.plants is None else self.plants + other.plants
        self.cls_ok, self.cls_n, self.images = self.cls_ok + other.cls_ok, self.cls_n + other.cls_n, \
            self.images + other.images
        for c in (1, 2):
            self.inter[c] += other.inter[c]
            self.union[c] += other.union[c]

    def summary(self) -> dict[str, float]:
        out: dict[str, float] = {"images": self.images}
        if self.plants is not None:
            out |= {"precision": self.plants.precision, "recall": self.plants.recall, "f1": self.plants.f1}
        if self.cls_n:
            out["crop_weed_accuracy"] = self.cls_ok / self.cls_n
        if self.union[2]:
            out |= {"crop_iou": self.inter[2] / self.union[2], "weed_iou": self.inter[1] / max(self.union[1], 1)}
        return out


def _onnx(model: Path, masks: bool = False, classifier: Path | None = None, row: bool = False) -> Any:
    from rowsight.detect.base import create_detector

    return create_detector("onnx", model=model, crop=CROP, threads=1, return_masks=masks,
                           crop_classifier=str(classifier) if classifier else "none", row_prior=row)


def _variants(models: list[Path], classifiers: list[Path] | None, masks: bool = False) -> dict[str, list[Any]]:
    """Detector variant name → one detector per fold."""
    out = {"onnx": [_onnx(m, masks) for m in models]}
    if classifiers:
        out["onnx+classifier"] = [_onnx(m, masks, c) for m, c in zip(models, classifiers, strict=True)]
        out["onnx+classifier+row"] = [_onnx(m, masks, c, True) for m, c in zip(models, classifiers, strict=True)]
    return out


def _pool(tallies: dict[str, Tally], variants: dict[str, list[Any]], folds: int) -> dict[str, dict[str, float]]:
    out = {}
    for v in variants:
        pooled = Tally()
        for i in range(folds):
            pooled.pool(tallies[f"{v} fold {i}"])
        out[f"{v} pooled"] = pooled.summary()
    return out


def _vegetation() -> Any:
    from rowsight.detect.base import create_detector

    return create_detector("vegetation")


def _naive(image: np.ndarray) -> Detections:
    """The naive baseline's plants: connected components (≥ 64 px) of :func:`cwfid.naive_exg_otsu`'s mask."""
    from cwfid import naive_exg_otsu
    from rowsight.vision.morphology import connected_components

    comps = connected_components(naive_exg_otsu(image))
    keep = comps.areas_px >= 64
    return Detections(comps.xyxy[keep])


def _read(path: Path) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise SystemExit(f"{path}: expected an image, got an unreadable file")
    return img


def _crop_flags(det: Detections, detector: Any) -> np.ndarray:
    return np.asarray(det.class_ids) == detector.class_names.index("crop")


def cwfid(root: Path, models: list[Path], classifiers: list[Path] | None, k: int, res: dict[str, Any]) -> None:
    variants = _variants(models, classifiers)
    tallies = {f"{v} fold {i}": Tally() for v in variants for i in range(len(models))} | {
        "vegetation": Tally(), "naive ExG+Otsu": Tally()}
    veg = _vegetation()
    for idx, s in enumerate(read_cwfid(root)):
        if not s.polygons:
            continue
        fold = fold_of(idx, k)
        if fold >= len(models):
            continue  # a fold without its model
        img = _read(s.image_path)
        frame = Frame(img, 0, 0.0, name=s.name)
        gt = vegetation_boxes(s.polygons, s.vegetation)
        gt_crop = np.array([kd == "crop" for kd in s.kinds])
        for v, dets in variants.items():
            out = dets[fold].detect(frame)
            tallies[f"{v} fold {fold}"].add_plants(out, gt, gt_crop, _crop_flags(out, dets[fold]))
        tallies["vegetation"].add_plants(veg.detect(frame), gt, gt_crop, None)
        tallies["naive ExG+Otsu"].add_plants(_naive(img), gt, gt_crop, None)
    res["cwfid"] = {name: t.summary() for name, t in tallies.items()} | _pool(tallies, variants, len(models))


def skopje(root: Path, models: list[Path], classifiers: list[Path] | None, k: int, res: dict[str, Any]) -> None:
    import cv2

    from rowsight.apps.detect import class_map

    variants = _variants(models, classifiers, masks=True)
    veg = _vegetation()
    tallies = {f"{v} fold {i}": Tally() for v in variants for i in range(len(models))} | {
        "all vegetation crop": Tally(), "all vegetation weed": Tally()}
    for idx, name in enumerate(skopje_names(root)):
        fold = fold_of(idx, k)
        if fold >= len(models):
            continue
        img = _read(root / "images" / f"{name}.jpg")
        lab = cv2.imread(str(root / "labels" / f"{name}.png"), cv2.IMREAD_GRAYSCALE)
        frame = Frame(img, 0, 0.0, name=name)
        for v, dets in variants.items():
            tallies[f"{v} fold {fold}"].add_pixels(class_map(dets[fold].detect(frame), img.shape[:2]), lab)
        vm = veg.segment(img)
        tallies["all vegetation crop"].add_pixels(np.where(vm, 2, 0).astype(np.uint8), lab)
        tallies["all vegetation weed"].add_pixels(np.where(vm, 1, 0).astype(np.uint8), lab)
    res["skopje"] = {name: t.summary() for name, t in tallies.items()} | _pool(tallies, variants, len(models))


def speed(root: Path, model: Path, classifier: Path | None, frames: int, res: dict[str, Any]) -> None:
    import cv2

    imgs = [_read(p) for p in sorted((root / "images").glob("*_image.png"))[:frames]]
    d, veg = _onnx(model), _vegetation()
    cv2.setNumThreads(1)
    out: dict[str, float] = {}
    timed = [("onnx", d.detect), ("vegetation", veg.detect)]
    if classifier is not None:
        timed.append(("onnx+classifier", _onnx(model, classifier=classifier).detect))
    for name, fn in timed:
        fn(Frame(imgs[0], 0, 0.0))
        t0 = time.perf_counter()
        for i, img in enumerate(imgs):
            fn(Frame(img, i, 0.0))
        out[f"{name}_ms_per_frame"] = 1000.0 * (time.perf_counter() - t0) / len(imgs)
    out["onnx_fps"] = 1000.0 / out["onnx_ms_per_frame"]
    out["ratio_onnx_to_vegetation_time"] = out["onnx_ms_per_frame"] / out["vegetation_ms_per_frame"]
    out["input_px"] = float(d.model.input_hw[0])
    out["image_px"] = f"{imgs[0].shape[1]}x{imgs[0].shape[0]}"  # type: ignore[assignment]
    res["speed"] = out


def _fmt(d: dict[str, float]) -> str:
    keys = ("precision", "recall", "f1", "crop_weed_accuracy", "crop_iou", "weed_iou")
    return " | ".join(f"{d[k]:.3f}" if k in d else "–" for k in keys)


def markdown(res: dict[str, Any]) -> str:
    lines = ["| set | method | images | precision | recall | F1 | crop/weed acc. | crop IoU | weed IoU |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for set_name in ("cwfid", "skopje"):
        for method, d in res.get(set_name, {}).items():
            lines.append(f"| {set_name} | {method} | {int(d['images'])} | {_fmt(d)} |")
    sp = res.get("speed")
    if sp:
        lines += ["", f"Speed on one core ({sp['image_px']} images, model input {int(sp['input_px'])} px): the model "
                  f"{sp['onnx_ms_per_frame']:.1f} ms/frame ({sp['onnx_fps']:.1f} frames/s), the vegetation detector "
                  f"{sp['vegetation_ms_per_frame']:.1f} ms/frame, same run: the model takes "
                  f"{sp['ratio_onnx_to_vegetation_time']:.2f}× the vegetation detector's time."]
        if "onnx+classifier_ms_per_frame" in sp:
            lines[-1] += (f" With the crop classifier (its vegetation mask, features and trees) the model takes "
                          f"{sp['onnx+classifier_ms_per_frame']:.1f} ms/frame.")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cwfid", type=Path)
    ap.add_argument("--skopje", type=Path)
    ap.add_argument("--models", type=Path, nargs="+", required=True, help="model of fold 0, 1, …")
    ap.add_argument("--classifiers", type=Path, nargs="+", help="crop classifier of fold 0, 1, … (as many as "
                    "--models)")
    ap.add_argument("--folds", type=int, default=2, help="folds the models were trained with (a fold beyond "
                    "the models given is not scored)")
    ap.add_argument("--speed-frames", type=int, default=30)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path)
    a = ap.parse_args()
    if len(a.models) > a.folds:
        raise SystemExit(f"--models: expected at most {a.folds} models (one per fold), got {len(a.models)}")
    if a.classifiers and len(a.classifiers) != len(a.models):
        raise SystemExit(f"--classifiers: expected one per model ({len(a.models)}), got {len(a.classifiers)}")
    res: dict[str, Any] = {"models": [str(m) for m in a.models], "folds": a.folds,
                           "classifiers": [str(c) for c in a.classifiers or []]}
    if a.cwfid:
        cwfid(a.cwfid, a.models, a.classifiers, a.folds, res)
        if a.speed_frames:
            speed(a.cwfid, a.models[0], a.classifiers[0] if a.classifiers else None, a.speed_frames, res)
    if a.skopje:
        skopje(a.skopje, a.models, a.classifiers, a.folds, res)
    emit(markdown(res), a.markdown, a.json, res)


if __name__ == "__main__":
    main()

