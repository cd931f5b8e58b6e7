"""LettuceMOT replay benchmark: rowsight's trackers and external peers on identical noisy detections.

The real LettuceMOT B&F1 trajectory (boxes only) is replayed through a seeded noise model
(:mod:`rowsight.sim.replay`: centre jitter, size jitter, dropped boxes, false positives, optionally
dropped frames) at 1×, 2× and 4× the base noise (3 px, 5 %, 5 %, 0.3 FP/frame). Every tracker sees the
same detections; metrics come from TrackEval (:mod:`rowsight.eval.mot`) with the spray-once counts.
Latency is the time spent in ``update`` per frame, on one pinned core.

Run (the peers need their own venv, see ``bench/peers.py``; without it they are reported missing)::

    python bench/lettucemot.py ../shared/data/lettucemot/BF1/gt.txt --seeds 0 1 2 --scales 1 2 4 \\
        --markdown bench/results/lettucemot.md --json bench/results/lettucemot.json
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit
from peers import PEERS, _pin_one_core, run_peer, run_rowsight
from rowsight.eval.mot import evaluate_mot
from rowsight.io.mot import read_mot
from rowsight.sim.replay import ReplayNoise, replay_detections

OURS = ("fieldmap", "lettucetrack", "sort")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("gt", type=Path, help="MOTChallenge gt.txt (LettuceMOT BF1/gt.txt)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--scales", type=float, nargs="+", default=[1.0, 2.0, 4.0], help="noise multipliers")
    p.add_argument("--trackers", nargs="+", default=[*OURS, *PEERS])
    p.add_argument("--frame-drop-rate", type=float, default=0.0)
    p.add_argument("--markdown", type=Path)
    p.add_argument("--json", type=Path)
    a = p.parse_args(argv)
    _pin_one_core()
    if not a.gt.is_file():
        print(f"error: {a.gt}: expected a MOTChallenge gt.txt, got no such file", file=sys.stderr)
        return 2
    gt = read_mot(a.gt)
    n_frames = gt.max_frame()
    results: dict[str, dict[str, list[dict[str, float]]]] = {}
    status: dict[str, str] = {}
    for scale in a.scales:
        noise = ReplayNoise(3.0 * scale, 0.05 * scale, min(0.05 * scale, 0.9), 0.3 * scale, a.frame_drop_rate)
        key = f"{scale:g}x"
        results[key] = {}
        for seed in a.seeds:
            dets = replay_detections(gt, noise, seed, num_frames=n_frames)
            for name in a.trackers:
                run = run_peer(name, dets) if name in PEERS else run_rowsight(name, dets)
                status[name] = run.status
                if run.status != "ok":
                    continue
                m = evaluate_mot(gt, run.records, num_frames=n_frames)
                results[key].setdefault(name, []).append({
                    "seed": seed, "hota": m.hota, "deta": m.deta, "assa": m.assa, "idf1": m.idf1, "mota": m.mota,
                    "idsw": m.idsw, "ids": m.num_tracker_ids, "duplicates": m.spray.duplicates,
                    "sprayed_multiple": m.spray.sprayed_multiple, "missed": m.spray.missed,
                    "merged_ids": m.spray.merged_ids, "plants": m.spray.plants,
                    "median_ms": 1e3 * float(np.median(run.latency_s)),
                    "p99_ms": 1e3 * float(np.percentile(run.latency_s, 99)),
                    "fps": float(len(run.latency_s) / max(run.latency_s.sum(), 1e-12)),
                })
    lines = [f"LettuceMOT B&F1 replay ({n_frames} frames, {len(np.unique(gt.ids))} plants), seeds "
             f"{' '.join(map(str, a.seeds))}; mean over seeds.", ""]
    for key, per in results.items():
        lines += [f"**Noise {key}** (jitter {3 * float(key[:-1]):g} px, size {5 * float(key[:-1]):g} %, drops "
                  f"{5 * float(key[:-1]):g} %, {0.3 * float(key[:-1]):g} FP/frame)", "",
                  "| tracker | HOTA | DetA | AssA | IDF1 | IDSW | duplicate sprays | plants sprayed twice+ | "
                  "missed | median ms | p99 ms | frames/s |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for name, rows in per.items():
            def mean(k: str, rows: list[dict[str, float]] = rows) -> float:
                return float(np.mean([r[k] for r in rows]))
            lines.append(f"| {name} | {mean('hota'):.1f} | {mean('deta'):.1f} | {mean('assa'):.1f} | "
                         f"{mean('idf1'):.1f} | {mean('idsw'):.1f} | {mean('duplicates'):.1f} | "
                         f"{mean('sprayed_multiple'):.1f} | {mean('missed'):.1f} | {mean('median_ms'):.2f} | "
                         f"{mean('p99_ms'):.2f} | {mean('fps'):.0f} |")
        lines.append("")
    missing = {k: v for k, v in status.items() if v != "ok"}
    if missing:
        lines.append("Not run: " + "; ".join(f"{k}: {v}" for k, v in missing.items()))
    text = "\n".join(lines)
    emit(text, a.markdown, a.json, {"results": results, "status": status})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
