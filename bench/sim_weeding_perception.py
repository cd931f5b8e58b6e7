"""Weeding perception on simulated RGB-D scenes: paper 002's segmentation, + depth/shape merging, + row prior.

Usage::

    python bench/sim_weeding_perception.py --seeds 0-29 --scenes /tmp/wscenes \\
        --json bench/results/sim_weeding_perception.json --markdown bench/results/sim_weeding_perception.md
    python bench/sim_weeding_perception.py --tune 1000-1039 --scenes /tmp/wscenes   # the HSV defaults' fit

``--card src/rowsight/models/cropweed_lettuce.json`` also writes the shipped lettuce classifier's card.

Scenes are read from ``SCENES/<seed>`` (written by ``rowsight simulate weeding`` / ``simulate_weeding`` when
missing). **Report seeds 0–29 were never used to tune or train anything**: the HSV thresholds, the exposure
model and the depth/shape parameters were fitted on seeds 1000–1039, the shipped classifier
``cropweed_lettuce.onnx`` was trained on the same 1000–1039.

Per scene and stage (``paper``: HSV + opening/closing/area filter + distance-and-area merge + classifier;
``+depth/shape``: + :mod:`rowsight.vision.depth_merge`; ``+row prior``: + the multi-row prior), with the
ground-truth plants *visible* in the top image (at least ``MIN_GT_PX`` pixels of green tissue in
``gt/instances.png``) and each detection matched to the ground-truth instance covering most of its plant
pixels (none: a false detection):

* **detection rate**: visible plants matched by at least one detection;
* **crop / weed identification rate**: visible crops (weeds) whose largest matching detection is called crop
  (weed);
* **weed over-estimation %** = 100 × (weed detections − visible weeds) / visible weeds (paper 002: 89 %), beside
  its parts: *extra fragments* (weed-called detections on a weed already matched by a larger one) and *false
  weeds* (weed-called detections on no plant or on a crop);
* **geometry**: per scene, the median distance from a matched plant's centre (``xyz_m``) to its ground-truth
  stem and the median error of its top height (``top_z_m − soil_z_m``) against the ground truth's height;
* **speed**: milliseconds per image on one core (OpenCV and ONNX Runtime single-threaded), beside the time to
  decode the scene's two PNGs (the floor: nothing can run faster than reading its input), and their ratio.

Worst case and spread are over the scenes (the over-estimation's worst is its maximum).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit
from rowsight.detect.rgbd import RGBDPlantDetector, RGBDResult
from rowsight.io.weeding_scene import WeedingScene, read_scene
from rowsight.train.cropweed import parse_seeds

#: Ground-truth plants with fewer visible pixels are not counted (a leaf tip at the image border).
MIN_GT_PX = 20
STAGES = {"paper": {"depth_merge": False, "row_prior": False},
          "+depth/shape": {"depth_merge": True, "row_prior": False},
          "+row prior": {"depth_merge": True, "row_prior": True}}


def load(seed: int, scenes: Path) -> WeedingScene:
    folder = scenes / str(seed)
    if not (folder / "scene.json").is_file():
        from rowsight.sim.weeding import simulate_weeding

        return simulate_weeding(seed, out=folder)
    return read_scene(folder)


def decode_ms(scene: WeedingScene, repeats: int = 3) -> float:
    """Best-of time to decode the scene's colour and depth PNGs, ms."""
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        cv2.imread(str(scene.path / "top" / "rgb.png"), cv2.IMREAD_COLOR)
        cv2.imread(str(scene.path / "top" / "depth.png"), cv2.IMREAD_UNCHANGED)
        best = min(best, time.perf_counter() - t)
    return 1000 * best


def evaluate(scene: WeedingScene, res: RGBDResult) -> dict[str, float]:
    """The module docstring's counts and rates for one scene and one stage."""
    assert scene.instances is not None and scene.ground_truth is not None
    inst = scene.instances.astype(np.int64).ravel()
    lab = res.labels.astype(np.int64).ravel()
    gt = {p.id: p for p in scene.ground_truth}
    ids, counts = np.unique(inst[inst > 0], return_counts=True)
    visible = {int(i) for i, c in zip(ids, counts, strict=True) if c >= MIN_GT_PX and int(i) in gt}
    crops = {i for i in visible if gt[i].is_crop}
    weeds = visible - crops
    plants = res.plants
    sel = (lab > 0) & (inst > 0)
    pairs, n = np.unique(np.column_stack([lab[sel], inst[sel]]), axis=0, return_counts=True)
    match: dict[int, tuple[int, int]] = {}
    for (label, g), c in zip(pairs.tolist(), n.tolist(), strict=True):
        if label not in match or c > match[label][1]:
            match[label] = (g, c)
    best_for_gt: dict[int, tuple[int, int]] = {}
    weed_dets = extra = false_weeds = 0
    crop_dets = 0
    rows = list(zip(plants.data["label"].tolist(), plants.class_ids.tolist(), strict=True))
    row_of: dict[int, int] = {}
    for r, (label, cls) in enumerate(rows):
        g, c = match.get(label, (0, 0))
        if g in visible and (g not in best_for_gt or c > best_for_gt[g][1]):
            best_for_gt[g] = (cls, c)
            row_of[g] = r
    xy_err = [float(np.hypot(*(plants.xyz_m[r, :2] - np.array(gt[g].stem_xy_m)))) for g, r in row_of.items()]
    top = plants.top_z_m - plants.soil_z_m
    h_err = [abs(float(top[r]) - gt[g].height_m) for g, r in row_of.items() if np.isfinite(top[r])]
    for label, cls in rows:
        g, c = match.get(label, (0, 0))
        if cls == 1:
            weed_dets += 1
            if g in weeds and best_for_gt[g][1] != c:
                extra += 1
            elif g not in weeds:
                false_weeds += 1
        else:
            crop_dets += 1
    found = set(best_for_gt)
    nw, nc = max(len(weeds), 1), max(len(crops), 1)
    return {
        "gt_crops": len(crops), "gt_weeds": len(weeds), "weed_detections": weed_dets, "crop_detections": crop_dets,
        "detection_rate": len(found) / max(len(visible), 1),
        "crop_id_rate": sum(best_for_gt[g][0] == 0 for g in crops if g in found) / nc,
        "weed_id_rate": sum(best_for_gt[g][0] == 1 for g in weeds if g in found) / nw,
        "weed_overestimation_pct": 100.0 * (weed_dets - len(weeds)) / nw,
        "crop_overestimation_pct": 100.0 * (crop_dets - len(crops)) / nc,
        "extra_weed_fragments": extra, "false_weeds": false_weeds,
        "median_xy_error_m": float(np.median(xy_err)) if xy_err else float("nan"),
        "median_top_height_error_m": float(np.median(h_err)) if h_err else float("nan"),
        "height_measured_fraction": len(h_err) / max(len(row_of), 1),
    }


def summary(per_seed: list[dict[str, float]]) -> dict[str, Any]:
    keys = ["detection_rate", "crop_id_rate", "weed_id_rate", "weed_overestimation_pct", "extra_weed_fragments",
            "false_weeds", "ms", "median_xy_error_m", "median_top_height_error_m", "height_measured_fraction"]
    out: dict[str, Any] = {}
    for k in keys:
        v = np.array([r[k] for r in per_seed], float)
        worst = float(v.max()) if k in ("weed_overestimation_pct", "extra_weed_fragments", "false_weeds", "ms",
                                        "median_xy_error_m", "median_top_height_error_m") else float(v.min())
        out[k] = {"mean": float(v.mean()), "worst": worst, "min": float(v.min()), "max": float(v.max()),
                  "std": float(v.std())}
    gw = sum(r["gt_weeds"] for r in per_seed)
    out["pooled_weed_overestimation_pct"] = 100.0 * (sum(r["weed_detections"] for r in per_seed) - gw) / max(gw, 1)
    gc = sum(r["gt_crops"] for r in per_seed)
    out["pooled_crop_overestimation_pct"] = 100.0 * (sum(r["crop_detections"] for r in per_seed) - gc) / max(gc, 1)
    out["gt_weeds"], out["gt_crops"] = gw, gc
    return out


def report(seeds: tuple[int, ...], scenes: Path, detector_args: dict[str, Any]) -> dict[str, Any]:
    cv2.setNumThreads(1)
    dets = {name: RGBDPlantDetector(threads=1, **detector_args, **flags) for name, flags in STAGES.items()}
    per: dict[str, list[dict[str, float]]] = {name: [] for name in STAGES}
    floors = []
    for seed in seeds:
        scene = load(seed, scenes)
        floor = decode_ms(scene)
        floors.append(floor)
        for name, det in dets.items():
            det.detect_full(scene.top)  # warm
            t = time.perf_counter()
            res = det.detect_full(scene.top)
            ms = 1000 * (time.perf_counter() - t)
            row = evaluate(scene, res) | {"seed": seed, "ms": ms, "decode_ms": floor,
                                          "illuminance_lux": scene.illuminance_lux}
            per[name].append(row)
        print(f"seed {seed}: " + ", ".join(f"{n} over-est {per[n][-1]['weed_overestimation_pct']:.0f} %"
                                           for n in STAGES), flush=True)
    return {"seeds": f"{min(seeds)}-{max(seeds)}", "min_gt_px": MIN_GT_PX,
            "decode_ms": {"mean": float(np.mean(floors)), "max": float(np.max(floors))},
            "stages": {n: {"summary": summary(per[n]), "per_seed": per[n]} for n in STAGES}}


def markdown(res: dict[str, Any], command: str) -> str:
    floor = res["decode_ms"]["mean"]
    lines = [f"# Weeding perception on simulated RGB-D scenes (report seeds {res['seeds']}, never tuned on)", "",
             f"`{command}`", "",
             "Means over the scenes, worst scene in brackets, spread as min–max. Over-estimation = 100 × (weed "
             "detections − visible weeds) / visible weeds (paper 002: 89 %).", "",
             "| stage | detection rate | crop id rate | weed id rate | weed over-est. % (pooled) | extra fragments "
             "| false weeds | ms / image (one core) | × decode |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, st in res["stages"].items():
        s = st["summary"]

        def f(k: str, pct: bool = True, s: dict[str, Any] = s) -> str:
            m, w, lo, hi = (s[k][x] for x in ("mean", "worst", "min", "max"))
            sc = 100 if pct else 1
            return f"{sc * m:.1f} [{sc * w:.1f}] ({sc * lo:.0f}–{sc * hi:.0f})"

        ov = s["weed_overestimation_pct"]
        lines.append(
            f"| {name} | {f('detection_rate')} | {f('crop_id_rate')} | {f('weed_id_rate')} | "
            f"{ov['mean']:.1f} [{ov['worst']:.1f}] ({ov['min']:.0f}–{ov['max']:.0f}); pooled "
            f"{s['pooled_weed_overestimation_pct']:.1f} | {f('extra_weed_fragments', False)} | "
            f"{f('false_weeds', False)} | {s['ms']['mean']:.0f} [{s['ms']['worst']:.0f}] | "
            f"{s['ms']['mean'] / floor:.1f} |")
    lines += ["", "| stage | centre − stem, median per scene (mm) | top height error (mm) | plants with a height |",
              "|---|---|---|---|"]
    for name, st in res["stages"].items():
        s = st["summary"]
        xy, ht, hf = s["median_xy_error_m"], s["median_top_height_error_m"], s["height_measured_fraction"]
        lines.append(f"| {name} | {1000 * xy['mean']:.1f} [{1000 * xy['worst']:.1f}] | {1000 * ht['mean']:.1f} "
                     f"[{1000 * ht['worst']:.1f}] | {100 * hf['mean']:.1f} % [{100 * hf['worst']:.1f} %] |")
    s0 = res["stages"]["paper"]["summary"]
    lines += ["", f"Scenes: {len(res['stages']['paper']['per_seed'])}, visible crops {s0['gt_crops']}, visible "
              f"weeds {s0['gt_weeds']}. Decoding the two PNGs (the floor): {floor:.1f} ms per scene (mean)."]
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------ tuning
def tune(seeds: tuple[int, ...], scenes: Path) -> dict[str, Any]:
    """Fit the HSV minima's cubics and the exposure model on tuning scenes (the defaults of vision/hsv.py)."""
    from rowsight.vision.hsv import HsvSegmentationConfig, fit_exposure_model, median_value
    from rowsight.vision.threshold import fit_illuminance_cubic

    cfg = HsvSegmentationConfig()
    grid = np.arange(0.0, 0.8001, 0.02)
    lux, best_s, best_v, v50 = [], [], [], []
    for seed in seeds:
        scene = load(seed, scenes)
        assert scene.instances is not None and scene.illuminance_lux is not None
        hsv = cv2.cvtColor(scene.top.bgr, cv2.COLOR_BGR2HSV).reshape(-1, 3).astype(np.float64)
        h, s, v = hsv[:, 0] / 180.0, hsv[:, 1] / 255.0, hsv[:, 2] / 255.0
        ok = (h >= cfg.h_min) & (h <= cfg.h_max)
        pos = scene.instances.ravel() > 0
        si = np.clip(np.searchsorted(grid, s[ok], side="right") - 1, 0, len(grid) - 1)
        vi = np.clip(np.searchsorted(grid, v[ok], side="right") - 1, 0, len(grid) - 1)
        tp = np.zeros((len(grid), len(grid)))
        fp = np.zeros_like(tp)
        np.add.at(tp, (si[pos[ok]], vi[pos[ok]]), 1)
        np.add.at(fp, (si[~pos[ok]], vi[~pos[ok]]), 1)
        tp = tp[::-1, ::-1].cumsum(0).cumsum(1)[::-1, ::-1]  # pixels with S >= grid[i] and V >= grid[j]
        fp = fp[::-1, ::-1].cumsum(0).cumsum(1)[::-1, ::-1]
        iou = tp / (pos.sum() + fp)
        i, j = np.unravel_index(int(np.argmax(iou)), iou.shape)
        lux.append(scene.illuminance_lux)
        best_s.append(grid[i])
        best_v.append(grid[j])
        v50.append(median_value(scene.top.rgb))
        print(f"seed {seed}: {scene.illuminance_lux:.0f} lx best S {grid[i]:.2f} V {grid[j]:.2f} IoU "
              f"{iou[i, j]:.3f} v50 {v50[-1]:.3f}", flush=True)
    out = {"seeds": f"{min(seeds)}-{max(seeds)}", "s_min_coeffs": fit_illuminance_cubic(lux, best_s),
           "v_min_coeffs": fit_illuminance_cubic(lux, best_v), "s_min_fixed": float(np.mean(best_s)),
           "v_min_fixed": float(np.mean(best_v)), "exposure_coeffs": fit_exposure_model(v50, lux),
           "per_seed": [{"lux": a, "s": b, "v": c, "v50": d} for a, b, c, d in zip(lux, best_s, best_v, v50,
                                                                                  strict=True)]}
    print({k: v for k, v in out.items() if k != "per_seed"})
    return out


def write_card(model: Path, results: dict[str, Any], out: Path) -> None:
    """The shipped lettuce classifier's card: its provenance (from its metadata) and the held-out numbers."""
    import json

    import onnx

    meta = json.loads({p.key: p.value for p in onnx.load(str(model)).metadata_props}.get("rowsight", "{}"))
    prov = meta.get("provenance", {})
    card = {
        "model": model.name, "bytes": model.stat().st_size,
        "kind": "crop/weed classifier: plant features (rowsight.vision.plant_features) -> P(crop); gradient-boosted "
                "trees exported with skl2onnx",
        "crop": meta.get("crop"), "features": meta.get("features"), "features_version": meta.get("features_version"),
        "made_by": prov.get("command"), "data": prov.get("data"), "plants": prov.get("plants"),
        "crop_fraction": prov.get("crop_fraction"), "config": prov.get("config"),
        "train_seconds": prov.get("train_seconds"),
        "segmentation": "the RGB-D detector's HSV segmentation (rowsight.detect.rgbd, defaults of rowsight.vision.hsv "
                        "fitted on simulator seeds 1000-1039); labels by majority ground-truth instance",
        "report_seeds_never_trained_or_tuned_on": results.get("seeds"),
        "measured_on_scenes_it_never_saw": {n: {k: v for k, v in st["summary"].items()}
                                            for n, st in results.get("stages", {}).items()},
        "measured_by": results.get("command"),
        "licence": "Apache-2.0, trained by rowsight on rowsight's own simulator",
    }
    out.write_text(json.dumps(card, indent=1, sort_keys=True) + "\n")
    print(f"wrote {out}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0-29", help="Report seeds (never tuned on).")
    ap.add_argument("--tune", default=None, help="Tuning seeds: fit the HSV defaults instead of reporting.")
    ap.add_argument("--scenes", type=Path, default=Path("/tmp/wscenes"), help="Scene cache folder.")
    ap.add_argument("--classifier", default="auto", help="Crop/weed classifier (default: the shipped lettuce one).")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--markdown", type=Path, default=None)
    ap.add_argument("--card", type=Path, default=None, help="Also write the shipped classifier's card here.")
    a = ap.parse_args()
    command = "python bench/sim_weeding_perception.py " + " ".join(sys.argv[1:])
    if a.tune:
        res = tune(parse_seeds(a.tune), a.scenes)
        emit(str({k: v for k, v in res.items() if k != "per_seed"}), a.markdown, a.json, res | {"command": command})
        return
    res = report(parse_seeds(a.seeds), a.scenes, {"classifier": a.classifier})
    emit(markdown(res, command), a.markdown, a.json, res | {"command": command})
    if a.card:
        from rowsight.detect.rgbd import shipped_lettuce_classifier

        model = shipped_lettuce_classifier() if a.classifier == "auto" else Path(a.classifier)
        assert model is not None
        write_card(model, res | {"command": command}, a.card)


if __name__ == "__main__":
    main()
