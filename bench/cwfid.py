"""Vegetation segmentation and plant detection accuracy on CWFID.

Usage::

    python bench/cwfid.py DATA_DIR [--json OUT] [--set key=value ...] [--iou-threshold 0.5] [--ablations]
    python bench/cwfid.py ../shared/data/cwfid --set split_touching=true --set split_neck_ratio=0.3

``DATA_DIR`` is a CWFID folder (``images/``, ``masks/``, ``annotations/``; read in place, never copied).
Each ``--set KEY=VALUE`` overrides one ``VegetationDetectorConfig`` field (values parsed as YAML, checked
against the field's bounds), e.g. ``--set split_touching=true`` to split touching plants.
For every image it runs the ``vegetation`` detector (defaults, or ``--set`` options) and, in the same run,
the naive baseline (un-normalised ExG ``2G − R − B`` + Otsu, no smoothing or cleanup), and prints:

* the mean vegetation-mask IoU over all images, over the even- and odd-numbered halves (split A / B, in
  name order) and the worst image;
* plant-level precision / recall / F1 (:func:`rowsight.eval.segmentation.match_plants`: one-to-one
  Hungarian matching, box IoU ≥ ``--iou-threshold`` against the box of each annotated plant's
  vegetation pixels), pooled over the images. The baseline's plants are its mask's connected
  components after the detector's default cleanup and merging.

``--ablations`` adds a few single-change variants of the default (for the record, not for tuning).
``--split-check`` grid-searches the segmentation parameters (threshold method, blur, speck area) on split
A only and reports the pick on split B next to the default, to show how much a tuned choice would
gain on unseen images (segmentation only).
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import parse_sets
from rowsight.core.config import from_mapping
from rowsight.core.errors import RowsightError
from rowsight.core.frame import Frame
from rowsight.detect.vegetation import VegetationDetector, VegetationDetectorConfig
from rowsight.eval.segmentation import PlantMetrics, mask_iou, match_plants, read_cwfid
from rowsight.vision.indices import index_u8
from rowsight.vision.threshold import apply_level, otsu_threshold


def naive_exg_otsu(image_bgr: np.ndarray) -> np.ndarray:
    """The baseline: ``2G − R − B`` on uint8 (:func:`index_u8`), Otsu, nothing else."""
    g = index_u8("exg_rgb", image_bgr)
    return apply_level(g, otsu_threshold(g))


@dataclass
class Run:
    name: str
    ious: list[float] = field(default_factory=list)
    plants: PlantMetrics | None = None
    seconds: float = 0.0

    def add_plants(self, m: PlantMetrics) -> None:
        self.plants = m if self.plants is None else self.plants + m

    def summary(self) -> dict[str, object]:
        iou = np.asarray(self.ious)
        p = self.plants
        return {
            "name": self.name,
            "images": len(iou),
            "mean_iou": float(iou.mean()),
            "mean_iou_split_a": float(iou[0::2].mean()),
            "mean_iou_split_b": float(iou[1::2].mean()),
            "min_iou": float(iou.min()),
            "plants": p.as_dict() if p is not None else None,
            "seconds_per_image": self.seconds / max(len(iou), 1),
        }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data_dir", type=Path)
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--markdown", type=Path, help="write the results table here (Markdown)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="detector option")
    ap.add_argument("--iou-threshold", type=float, default=0.5, help="plant match box IoU (default 0.5)")
    ap.add_argument("--ablations", action="store_true", help="also run single-change variants")
    ap.add_argument("--split-check", action="store_true", help="tune on split A, report on split B")
    ap.add_argument("--threads", type=int, default=0, help="cv2.setNumThreads (0: OpenCV default)")
    args = ap.parse_args(argv)
    if args.threads:
        cv2.setNumThreads(args.threads)
    try:
        options = parse_sets(args.set)
        config = from_mapping(VegetationDetectorConfig, options, where="--set")
        samples = list(read_cwfid(args.data_dir))
    except RowsightError as exc:
        print(exc, file=sys.stderr)
        return 2

    variants: dict[str, dict[str, object]] = {"vegetation": options}
    if args.ablations:
        for name, change in {
            "otsu instead of min_error": {"threshold_method": "otsu"},
            "no blur": {"blur_sigma_px": 0.0},
            "no speck removal": {"speck_area_px": 0.0},
            "scale 1.0": {"scale": 1.0},
            "chromatic exg": {"index": "exg"},
            "cive": {"index": "cive"},
            "hsv (paper 002 box)": {"threshold_method": "hsv"},
        }.items():
            variants[name] = {**options, **change}
    detectors = {name: VegetationDetector(**{**vars(config), **opts}) for name, opts in variants.items()}
    runs = {name: Run(name) for name in detectors}
    base = Run("baseline ExG+Otsu")
    base_det = VegetationDetector(**vars(config))

    for s in samples:
        img = s.image()
        boxes = s.plant_boxes()
        frame = Frame(img, 0, 0.0, name=str(s.image_path))
        for name, det in detectors.items():
            t0 = time.perf_counter()
            mask = det.segment(img)
            d = det.detect(frame)
            runs[name].seconds += time.perf_counter() - t0
            runs[name].ious.append(mask_iou(mask, s.vegetation))
            runs[name].add_plants(match_plants(d.xyxy, boxes, args.iou_threshold)[0])
        t0 = time.perf_counter()
        naive = naive_exg_otsu(img)
        base.seconds += time.perf_counter() - t0
        base.ious.append(mask_iou(naive, s.vegetation))
        base.add_plants(match_plants(_plants_of_mask(base_det, naive), boxes, args.iou_threshold)[0])

    rows = [runs[n].summary() for n in runs] + [base.summary()]
    print(f"CWFID {args.data_dir}: {len(samples)} images; plant match: box IoU >= {args.iou_threshold}")
    print(f"{'method':28s} {'IoU all':>8s} {'split A':>8s} {'split B':>8s} {'min':>6s}"
          f" {'P':>6s} {'R':>6s} {'F1':>6s} {'s/img':>6s}")
    for r in rows:
        p = r["plants"]
        assert isinstance(p, dict)
        print(
            f"{r['name']:28s} {r['mean_iou']:8.4f} {r['mean_iou_split_a']:8.4f} {r['mean_iou_split_b']:8.4f}"
            f" {r['min_iou']:6.3f} {p['precision']:6.3f} {p['recall']:6.3f} {p['f1']:6.3f}"
            f" {r['seconds_per_image']:6.3f}"
        )
    print(f"detector config: {vars(config)}")
    out: dict[str, object] = {"config": vars(config), "results": rows}
    if args.split_check:
        out["split_check"] = split_check(samples, vars(config))
    if args.json:
        args.json.write_text(json.dumps(out, indent=2, default=str))
    if args.markdown:
        args.markdown.write_text(markdown(rows, out.get("split_check"), len(samples), args.iou_threshold))
    return 0


def markdown(rows: list[dict[str, object]], split: object, n_images: int, iou_threshold: float) -> str:
    """The results as a Markdown table (and the split check, when it ran)."""
    lines = [f"{n_images} images; plants matched at box IoU ≥ {iou_threshold:g}.", "",
             "| method | mean vegetation IoU | split A | split B | min | plant P | plant R | plant F1 | s/image |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p = r["plants"]
        assert isinstance(p, dict)
        lines.append(f"| {r['name']} | {r['mean_iou']:.4f} | {r['mean_iou_split_a']:.4f} | "
                     f"{r['mean_iou_split_b']:.4f} | {r['min_iou']:.3f} | {p['precision']:.3f} | "
                     f"{p['recall']:.3f} | {p['f1']:.3f} | {r['seconds_per_image']:.3f} |")
    if isinstance(split, dict):
        best, default = split["best"], split["default"]
        lines += ["", f"Split check over {len(list(itertools.product(*SPLIT_GRID.values())))} settings "
                      f"(threshold method × blur × speck area): the best on split A, {split['best_on_a']}, "
                      f"scores {best['a']:.4f} on A and {best['b']:.4f} on B; the default scores "
                      f"{default['a']:.4f} / {default['b']:.4f}."]
    return "\n".join(lines) + "\n"


def _plants_of_mask(det: VegetationDetector, mask: np.ndarray) -> np.ndarray:
    """Plant boxes from a given vegetation mask, with the detector's cleanup and merging."""
    return det.detect_mask(mask).xyxy


SPLIT_GRID: dict[str, list[object]] = {
    "threshold_method": ["min_error", "otsu"],
    "blur_sigma_px": [0.0, 0.5, 1.0, 1.5, 2.0],
    "speck_area_px": [0.0, 16.0, 32.0, 64.0, 128.0],
}


def split_check(samples: list, base: dict[str, object]) -> dict[str, object]:
    """Pick the grid point with the best mean IoU on split A; report it and the default on A, B, all."""
    images = [s.image() for s in samples]
    keys = list(SPLIT_GRID)
    points = [dict(zip(keys, vals, strict=True)) for vals in itertools.product(*SPLIT_GRID.values())]
    table = []
    for point in points:
        det = VegetationDetector(**{**base, **point})
        pairs = zip(images, samples, strict=True)
        ious = np.array([mask_iou(det.segment(im), s.vegetation) for im, s in pairs])
        table.append((point, ious))
    best_point, best = max(table, key=lambda t: float(t[1][0::2].mean()))
    default = next(i for p, i in table if all(base[k] == v for k, v in p.items()))

    def halves(i: np.ndarray) -> dict[str, float]:
        return {"a": float(i[0::2].mean()), "b": float(i[1::2].mean()), "all": float(i.mean())}

    res = {"grid": SPLIT_GRID, "best_on_a": best_point, "best": halves(best), "default": halves(default)}
    print(f"split check over {len(points)} settings: best on A = {best_point}")
    for name in ("best", "default"):
        r = res[name]
        assert isinstance(r, dict)
        print(f"  {name:8s} IoU split A {r['a']:.4f}  split B {r['b']:.4f}  all {r['all']:.4f}")
    return res


if __name__ == "__main__":
    sys.exit(main())
