"""Tracker speed on one core: per-frame latency (median, p99) and frames/s.

Three measurements, each in the same process so ratios are fair:

1. **Detections alone** — every tracker (rowsight's and, when installed, the external peers from
   ``bench/peers.py``) on the same replayed detections: the LettuceMOT B&F1 replay when a ``gt.txt`` is
   given, else a replay of a simulated run's ground truth.
2. **With image ego-motion** — ``fieldmap`` given the rendered 810×1080 images of a simulated run (images
   rendered beforehand; only ``update`` is timed).
3. **Through the CLI** — ``rowsight track SEQ --detections det.txt`` on a long detections-only sequence
   (a long simulated straight run, ground-truth boxes with replay noise), wall time of the whole command.

    python bench/tracker_speed.py --gt ../shared/data/lettucemot/BF1/gt.txt --markdown bench/results/speed.md
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit
from peers import PEERS, _pin_one_core, run_peer, run_rowsight
from rowsight.io.mot import SeqInfo, detections_to_mot, read_mot, write_mot, write_seqinfo
from rowsight.sim.replay import ReplayNoise, replay_detections
from rowsight.sim.topdown import TopDownSimulator, gt_records
from rowsight.track.base import create_tracker


def _stats(lat_s: np.ndarray) -> dict[str, float]:
    return {"median_ms": 1e3 * float(np.median(lat_s)), "p99_ms": 1e3 * float(np.percentile(lat_s, 99)),
            "fps": float(len(lat_s) / lat_s.sum())}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gt", type=Path, help="LettuceMOT gt.txt to replay (else a simulated run)")
    p.add_argument("--repeat", type=int, default=3, help="passes over the detections")
    p.add_argument("--image-frames", type=int, default=300)
    p.add_argument("--cli-frames", type=int, default=20000)
    p.add_argument("--markdown", type=Path)
    p.add_argument("--json", type=Path)
    a = p.parse_args(argv)
    _pin_one_core()
    out: dict = {}

    # 1. detections alone
    if a.gt is not None:
        gt = read_mot(a.gt)
        source = f"LettuceMOT replay ({a.gt})"
    else:
        gt = gt_records(TopDownSimulator().run("back-and-forth", seed=0))
        source = "simulated back-and-forth replay"
    dets = replay_detections(gt, ReplayNoise(), 0, num_frames=gt.max_frame())
    det_only = {}
    for name in ["fieldmap", "lettucetrack", "sort", *PEERS]:
        lats = []
        for _ in range(a.repeat):
            run = run_peer(name, dets) if name in PEERS else run_rowsight(name, dets)
            if run.status != "ok":
                break
            lats.append(run.latency_s)
        if lats:
            det_only[name] = _stats(np.concatenate(lats))
        else:
            det_only[name] = {"status": run.status}
    out["detections_only"] = {"source": source, "frames": gt.max_frame(), "trackers": det_only}

    # 2. with image ego-motion (810×1080)
    sim_run = TopDownSimulator().run("back-and-forth", seed=0, frames=a.image_frames)
    frames = [sf.frame for sf in sim_run]
    truth = gt_records(sim_run)
    sdets = replay_detections(truth, ReplayNoise(), 0, num_frames=len(frames))
    tr = create_tracker("fieldmap", camera=sim_run.camera)
    lat = []
    for fr in frames:
        t0 = time.perf_counter()
        tr.update(sdets[fr.index + 1], image=fr.image, t_s=fr.t_s)
        lat.append(time.perf_counter() - t0)
    out["with_images"] = {"frames": len(frames), "size": list(frames[0].size), **_stats(np.asarray(lat[1:]))}

    # 3. through the CLI on a long detections-only sequence
    long_run = TopDownSimulator().run("straight", seed=0, frames=a.cli_frames)
    long_gt = gt_records(long_run)
    ldets = replay_detections(long_gt, ReplayNoise(), 1, num_frames=len(long_run))
    with tempfile.TemporaryDirectory() as tmp:
        seq = Path(tmp) / "long"
        (seq / "det").mkdir(parents=True)
        write_mot(seq / "det" / "det.txt", detections_to_mot(ldets), kind="det")
        write_seqinfo(seq, SeqInfo("long", len(long_run), 810, 1080))
        cmd = [sys.executable, "-m", "rowsight", "track", str(seq), "--out", str(Path(tmp) / "t.txt")]
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "rowsight", "--help"], check=True, capture_output=True)
        startup = time.perf_counter() - t0
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        wall = time.perf_counter() - t0
    out["cli"] = {"frames": len(long_run), "wall_s": wall, "fps": len(long_run) / wall,
                  "startup_s": startup, "command": "rowsight track SEQ --out FILE (det/det.txt, no images)"}

    lines = [f"Detections only — {source}, {gt.max_frame()} frames × {a.repeat}:", "",
             "| tracker | median ms | p99 ms | frames/s | fieldmap speed ÷ this |", "|---|---|---|---|---|"]
    fm = det_only["fieldmap"]["fps"]
    for name, s in det_only.items():
        if "fps" in s:
            ratio = fm / s["fps"]
            lines.append(f"| {name} | {s['median_ms']:.3f} | {s['p99_ms']:.3f} | {s['fps']:.0f} | {ratio:.2f} |")
        else:
            lines.append(f"| {name} | — | — | {s['status']} | — |")
    w = out["with_images"]
    c = out["cli"]
    lines += ["", f"fieldmap with image ego-motion at {w['size'][0]}×{w['size'][1]}: median {w['median_ms']:.2f} ms, "
              f"p99 {w['p99_ms']:.2f} ms, {w['fps']:.0f} frames/s ({w['frames']} frames).",
              f"CLI `rowsight track` on {c['frames']} frames of detections: {c['wall_s']:.1f} s wall, "
              f"{c['fps']:.0f} frames/s including start-up ({c['startup_s']:.2f} s for `--help`)."]
    text = "\n".join(lines)
    emit(text, a.markdown, a.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
