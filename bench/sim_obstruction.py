"""Leaf obstruction (paper 003 § 3.3) on rendered under-canopy corridors: per-pixel leaf / ground / sky accuracy,
the clear / leaf / blocked decision, and the frame rate on one core.

The detectors: the shipped ``segnet`` (a per-pixel segmentation network, trained on seeds 200-259 and the
obstacle seeds 300-379), the shipped superpixel ``forest`` this install runs (the navigator's default; Fast-SLIC
where installed, else scikit-image), and any models given with ``--models`` (forests) or ``--seg-models`` (networks).

For each report seed (default 0-29: looks the shipped models never saw; their settings were tuned on 100-119)
the frames of :class:`rowsight.train.leaf.FrameRecipe` are rendered by the corridor simulator
(cached as PNG under ``--cache``): random poses along the corridor, poses 0.8-1.8 m before the blocking obstacle
(half the seeds have one: a crate or a stalk lodged across the corridor) and a short drive past leaves hanging
into the corridor (half the seeds are grown with many, so a leaf sometimes covers the lens). Each frame is
decoded from its PNG and classified on one core (``OMP_NUM_THREADS=1``, one ONNX Runtime thread, the process
pinned to one CPU); decode and classification are timed separately.

* **accuracy**: per-pixel, the class map (upsampled to 640x480) in the paper's three classes against the
  rendered labels mapped the same way (sky; soil → ground; stalk, leaf, weed → leaf). Obstacle pixels are left
  out (the paper has no such class); a pixel called obstacle that is sky, ground or leaf counts as wrong.
  ``acc_weed_ground`` is the same with weeds counted as ground. Per seed: all its frames' pixels together.
* **decision**: the truth is the same rule (``rowsight.nav.obstruction.decide``) applied to the rendered
  labels with the same corridor region (from the world's camera) at the reference thresholds :data:`TRUTH`
  (obstacle ≥ 20 % of the region or spanning ≥ 60 % of its width: blocked; else leaf ≥ 50 %: leaf); the
  table gives, per true decision, how often the detector said the same.
* **speed**: ``fps`` = 1000 / the median CPU ms of classifying one frame (``time.process_time`` of the
  single-threaded process: one core's work, not the waiting on a shared machine; decoding excluded), beside
  the median CPU ms of decoding the same frame's PNG; wall-clock figures are kept too (``fps_wall``).

    OMP_NUM_THREADS=1 python bench/sim_obstruction.py --seeds 0-29 --json bench/results/sim_obstruction.json \
        --markdown bench/results/sim_obstruction.md
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from rowsight.nav.obstruction import (
    LeafObstructionConfig,
    LeafObstructionDetector,
    PixelObstructionDetector,
    corridor_roi,
    decide,
)
from rowsight.nav.obstruction_model import CLASSES, PAPER_CLASS, SIM_LABEL_CLASS, shipped_model
from rowsight.nav.obstruction_seg import SegObstructionDetector, shipped_seg_model
from rowsight.train.leaf import FrameRecipe, corridor_frames

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit, seeds_arg

FLOOR_ACC, FLOOR_FPS = 0.91, 20.0
#: The thresholds of the truth: the decision rule applied to the rendered labels (the detector's own defaults
#: were tuned on seeds 100-119 to agree with it).
TRUTH = LeafObstructionConfig(blocked_fraction=0.2, blocked_span=0.6, leaf_fraction=0.5)
DECISIONS = ("clear", "leaf", "blocked")
WEED = 4


def _one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    cv2.setNumThreads(1)


def score_frame(det: PixelObstructionDetector, png: bytes, labels: np.ndarray, camera: Any) -> dict[str, Any]:
    t0, c0 = time.perf_counter(), time.process_time()
    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    t1, c1 = time.perf_counter(), time.process_time()
    result = det.detect(image, camera)
    t2, c2 = time.perf_counter(), time.process_time()
    paper = np.asarray(PAPER_CLASS, np.int8)
    pred = paper[result.full_class_map()]
    truth_cls = SIM_LABEL_CLASS[np.clip(labels, 0, 5)]
    truth = paper[truth_cls]
    valid = truth >= 0
    correct = (pred == truth) & valid
    truth_wg = np.where(labels == WEED, PAPER_CLASS[CLASSES.index("ground")], truth)
    correct_wg = (pred == truth_wg) & valid
    roi = corridor_roi(labels.shape, TRUTH, camera)
    true_decision = decide(truth_cls, np.ones(labels.shape, np.float32), roi, result.image_size, TRUTH).decision
    obstacle = truth_cls == CLASSES.index("obstacle")
    said_obstacle = result.full_class_map() == CLASSES.index("obstacle")
    return {"pixels": int(valid.sum()), "correct": int(correct.sum()), "correct_wg": int(correct_wg.sum()),
            "obstacle_px": int(obstacle.sum()), "obstacle_hit": int((obstacle & said_obstacle).sum()),
            "said_obstacle_px": int(said_obstacle.sum()), "decision": result.decision, "truth": true_decision,
            "decode_ms": 1000 * (t1 - t0), "detect_ms": 1000 * (t2 - t1),
            "decode_cpu_ms": 1000 * (c1 - c0), "detect_cpu_ms": 1000 * (c2 - c1)}


def one_model(name: str, det: PixelObstructionDetector, frames: list[tuple[int, str, bytes, np.ndarray, Any]]
              ) -> dict[str, Any]:
    rows: dict[int, dict[str, Any]] = {}
    frame_rows = []
    for seed, kind, png, labels, camera in frames:
        r = score_frame(det, png, labels, camera)
        frame_rows.append({"seed": seed, "kind": kind, **r})
        acc = rows.setdefault(seed, {"seed": seed, "pixels": 0, "correct": 0, "correct_wg": 0, "frames": 0})
        for k in ("pixels", "correct", "correct_wg"):
            acc[k] += r[k]
        acc["frames"] += 1
    per_seed = [{**r, "accuracy": r["correct"] / r["pixels"], "acc_weed_ground": r["correct_wg"] / r["pixels"]}
                for r in rows.values()]
    accs = [r["accuracy"] for r in per_seed]
    dec = {t: {d: sum(1 for f in frame_rows if f["truth"] == t and f["decision"] == d) for d in DECISIONS}
           for t in DECISIONS}
    detect = statistics.median(f["detect_ms"] for f in frame_rows)
    decode = statistics.median(f["decode_ms"] for f in frame_rows)
    detect_cpu = statistics.median(f["detect_cpu_ms"] for f in frame_rows)
    decode_cpu = statistics.median(f["decode_cpu_ms"] for f in frame_rows)
    obst = sum(f["obstacle_px"] for f in frame_rows)
    return {
        "model": name, "path": str(det.model_path), "trained_with": det.provenance.get("trained_with"),
        "bytes": det.model_path.stat().st_size,
        "train_seeds": " + ".join(str(v) for v in (det.provenance.get("data", {}).get("seeds",
                                                                                 det.provenance.get("seeds")),
                                                    det.provenance.get("obstacle_seeds")) if v),
        "per_seed": per_seed, "frames": frame_rows,
        "summary": {
            "accuracy_worst": min(accs), "accuracy_median": statistics.median(accs),
            "accuracy_mean": statistics.fmean(accs), "accuracy_best": max(accs),
            "accuracy_sd": statistics.pstdev(accs),
            "accuracy_pooled": sum(r["correct"] for r in per_seed) / sum(r["pixels"] for r in per_seed),
            "acc_weed_ground_pooled": sum(r["correct_wg"] for r in per_seed) / sum(r["pixels"] for r in per_seed),
            "obstacle_pixel_recall": sum(f["obstacle_hit"] for f in frame_rows) / obst if obst else None,
            "decisions": dec,
            "decision_accuracy": {t: (dec[t][t] / sum(dec[t].values()) if sum(dec[t].values()) else None)
                                  for t in DECISIONS},
            "detect_ms_median": detect, "decode_ms_median": decode, "fps_wall": 1000.0 / detect,
            "detect_cpu_ms_median": detect_cpu, "decode_cpu_ms_median": decode_cpu, "fps": 1000.0 / detect_cpu,
            "fps_with_decode": 1000.0 / (detect_cpu + decode_cpu),
        },
    }


def markdown(results: list[dict[str, Any]], command: str, seeds: list[int]) -> str:
    lines = ["# Leaf obstruction on rendered corridors (report seeds, looks never trained on)", "", f"`{command}`", "",
             f"Report seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} looks); per-pixel accuracy in the paper's classes "
             "(leaf / ground / sky), decisions against the same rule on the rendered labels, one core.", "",
             "| model | train seeds | method | MB | worst seed | median | mean | "
             "sd | range | pooled | weeds as ground | fps CPU (wall) | ms CPU: classify / decode | floors |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        s = r["summary"]
        ok = s["accuracy_worst"] >= FLOOR_ACC and s["fps"] >= FLOOR_FPS
        lines.append(
            f"| {r['model']} | {r['train_seeds']} | {r['method']} | {r['bytes'] / 1e6:.2f} | "
            f"{s['accuracy_worst']:.3f} | "
            f"{s['accuracy_median']:.3f} | {s['accuracy_mean']:.3f} | {s['accuracy_sd']:.3f} | "
            f"{s['accuracy_best'] - s['accuracy_worst']:.3f} | {s['accuracy_pooled']:.3f} | "
            f"{s['acc_weed_ground_pooled']:.3f} | {s['fps']:.1f} ({s['fps_wall']:.1f}) | "
            f"{s['detect_cpu_ms_median']:.1f} / {s['decode_cpu_ms_median']:.1f} | "
            f"{'met' if ok else '**not met**'} |")
    lines += ["", "Decisions (rows: truth from the labels; columns: what the detector said):", ""]
    for r in results:
        d = r["summary"]["decisions"]
        lines += [f"**{r['model']}** (obstacle pixel recall "
                  f"{(r['summary']['obstacle_pixel_recall'] or 0):.2f}):", "",
                  "| truth | frames | clear | leaf | blocked | correct |", "|---|---|---|---|---|---|"]
        for t in DECISIONS:
            n = sum(d[t].values())
            acc = r["summary"]["decision_accuracy"][t]
            lines.append(f"| {t} | {n} | {d[t]['clear']} | {d[t]['leaf']} | {d[t]['blocked']} | "
                         f"{'' if acc is None else f'{acc:.2f}'} |")
        lines.append("")
    first = results[0]
    lines += ["Per seed (first model):", "", "| seed | frames | accuracy | weeds as ground |", "|---|---|---|---|"]
    for p in first["per_seed"]:
        lines.append(f"| {p['seed']} | {p['frames']} | {p['accuracy']:.3f} | {p['acc_weed_ground']:.3f} |")
    lines += ["", f"Floors: worst-seed accuracy >= {FLOOR_ACC:.0%} and >= {FLOOR_FPS:g} frames/s at 640x480 on one "
              "core (classification; PNG decoding is reported beside it). Speed is the median CPU time of the "
              "single-threaded process per frame (the machine is shared: wall-clock fps, in brackets, include "
              f"waiting for the CPU; load average at the start {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)."]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=seeds_arg, default=seeds_arg("0-29"))
    ap.add_argument("--models", nargs="*", default=[], metavar="NAME=PATH",
                    help="Superpixel forests to compare beside the shipped detectors.")
    ap.add_argument("--seg-models", nargs="*", default=[], metavar="NAME=PATH",
                    help="Segmentation networks to compare beside the shipped detectors.")
    ap.add_argument("--cache", type=Path, default=Path("/tmp/leafcache"), help="Rendered-frame cache folder.")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path)
    args = ap.parse_args()
    models: list[tuple[str, str, Path | None]] = []
    if shipped_seg_model():
        models.append((f"segnet ({shipped_seg_model().name})", "segnet", None))  # type: ignore[union-attr]
    if shipped_model():
        models.append((f"shipped forest ({shipped_model().name})", "forest", None))  # type: ignore[union-attr]
    models += [(m.split("=", 1)[0], "forest", Path(m.split("=", 1)[1])) for m in args.models]
    models += [(m.split("=", 1)[0], "segnet", Path(m.split("=", 1)[1])) for m in args.seg_models]
    frames = []
    for f in corridor_frames(args.seeds, FrameRecipe(), args.cache):
        _, png = cv2.imencode(".png", f.image_bgr)
        frames.append((f.seed, f.kind, png.tobytes(), f.labels, f.camera))
    _one_core()
    results = []
    for name, kind, path in models:
        det: PixelObstructionDetector
        if kind == "segnet":
            det = SegObstructionDetector(path)
            info = det.segmenter.info
            method = (f"segnet {info.get('parameters', '?')} params, {det.segmenter.input_width_px} px in, "
                      f"upsample {det.config.upsample}")
        else:
            det = LeafObstructionDetector(path)  # runs with the segmentation the model was trained on
            conf, sp = det.provenance.get("config", {}), det.segmentation
            method = (f"forest {conf.get('trees')} x {conf.get('depth')}, {sp.n_segments} {sp.superpixel_backend} "
                      f"superpixels at {sp.work_width_px or 'full'} px")
        res = one_model(name, det, frames)
        res["kind"], res["method"] = kind, method
        results.append(res)
        s = res["summary"]
        print(f"{name}: worst {s['accuracy_worst']:.3f} pooled {s['accuracy_pooled']:.3f} fps {s['fps']:.1f} "
              f"decisions {s['decision_accuracy']} obstacle recall {s['obstacle_pixel_recall']}", flush=True)
    command = "OMP_NUM_THREADS=1 python bench/sim_obstruction.py " + " ".join(sys.argv[1:])
    emit(markdown(results, command, args.seeds), args.markdown, args.json,
         {"command": command, "seeds": args.seeds, "results": results})


if __name__ == "__main__":
    main()
