"""Simulated tracking benchmark: every simulator scenario × seeds, rowsight's own detector on the images.

For each run the ``crops`` detector (vegetation + size prior) runs on the rendered frames; the three
trackers get identical detections (``fieldmap`` also the images, for image ego-motion). Metrics: TrackEval
HOTA/IDF1 and the spray-once counts; duplicates are reported as a share of the ground-truth plants.

    python bench/sim_tracking.py --seeds 0 1 2 --markdown bench/results/sim_tracking.md
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit
from rowsight.detect.base import create_detector
from rowsight.eval.detection import evaluate_detections
from rowsight.eval.mot import evaluate_mot
from rowsight.io.mot import tracks_to_mot
from rowsight.sim.topdown import SCENARIOS, TopDownSimulator, gt_records
from rowsight.track.base import create_tracker

TRACKERS = ("fieldmap", "lettucetrack", "sort")


def run_one(scenario: str, seed: int, trackers: tuple[str, ...], with_odometry: bool = False) -> dict:
    run = TopDownSimulator().run(scenario, seed=seed)
    det = create_detector("crops", camera=run.camera)
    frames, dets = [], {}
    for sf in run:
        frames.append(sf.frame)
        dets[sf.frame.index + 1] = det.detect(sf.frame)
    gt = gt_records(run)
    out: dict = {"frames": len(run), "detection": evaluate_detections(gt, dets).as_dict(), "trackers": {}}
    for name in trackers:
        tr = create_tracker(name, camera=run.camera)
        per = {}
        lat = []
        for fr in frames:
            f = fr.index + 1
            t0 = time.perf_counter()
            per[f] = tr.update(dets[f], image=fr.image if name == "fieldmap" else None,
                               odometry=fr.odometry if with_odometry else None, t_s=fr.t_s)
            lat.append(time.perf_counter() - t0)
        m = evaluate_mot(gt, tracks_to_mot(per), num_frames=len(run))
        out["trackers"][name] = {**{k: v for k, v in m.as_dict().items() if k != "spray"}, "spray": m.spray.as_dict(),
                                 "median_ms": 1e3 * float(np.median(lat))}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", nargs="+", default=SCENARIOS.names())
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--trackers", nargs="+", default=list(TRACKERS))
    p.add_argument("--odometry", action="store_true", help="also give the simulated wheel odometry")
    p.add_argument("--markdown", type=Path)
    p.add_argument("--json", type=Path)
    a = p.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    import cv2

    cv2.setNumThreads(1)
    results = {}
    for sc in a.scenarios:
        for seed in a.seeds:
            results[f"{sc}/{seed}"] = r = run_one(sc, seed, tuple(a.trackers), a.odometry)
            print(f"{sc} seed {seed}: " + ", ".join(
                f"{n} HOTA {v['hota']:.1f} dup {v['spray']['duplicates']}" for n, v in r["trackers"].items()),
                file=sys.stderr)
    lines = ["| scenario | tracker | HOTA | DetA | AssA | IDF1 | IDSW | plants | duplicate ids | duplicates % "
             "| sprayed twice+ | missed | det P | det R |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for sc in a.scenarios:
        runs = [results[f"{sc}/{s}"] for s in a.seeds]
        for name in a.trackers:
            ms = [r["trackers"][name] for r in runs]
            plants = sum(m["spray"]["plants"] for m in ms)
            dups = sum(m["spray"]["duplicates"] for m in ms)

            def mean(k: str, ms: list = ms) -> float:
                return float(np.mean([m[k] for m in ms]))
            lines.append(
                f"| {sc} | {name} | {mean('hota'):.1f} | {mean('deta'):.1f} | {mean('assa'):.1f} | {mean('idf1'):.1f} "
                f"| {mean('idsw'):.1f} | {plants} | {dups} | {100 * dups / max(plants, 1):.1f} | "
                f"{sum(m['spray']['sprayed_multiple'] for m in ms)} | {sum(m['spray']['missed'] for m in ms)} | "
                f"{np.mean([r['detection']['precision'] for r in runs]):.3f} | "
                f"{np.mean([r['detection']['recall'] for r in runs]):.3f} |")
    text = f"Simulated runs, seeds {' '.join(map(str, a.seeds))} (sums over seeds; scores are means).\n\n" + \
        "\n".join(lines)
    emit(text, a.markdown, a.json, results)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
