"""``rowsight demo``: the whole spray-once pipeline on a simulated back-and-forth run, no download.

Simulates a robot driving along two lettuce rows, stopping and reversing past its start; detects the
crops in every rendered frame; tracks them with the three registered trackers on identical detections;
writes ``overlay.mp4`` (the field-map tracker's ids), ``report.html`` (self-contained) and
``metrics.json``, and returns a short summary.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rowsight.apps.common import DEFAULT_DETECTOR, Progress, no_progress, write_json
from rowsight.core.detections import Detections
from rowsight.core.tracks import Tracks
from rowsight.detect.base import create_detector
from rowsight.eval.detection import evaluate_detections
from rowsight.eval.mot import MotMetrics, evaluate_mot, visible_ground_truth
from rowsight.io.mot import detections_to_mot, read_mot, tracks_to_mot, write_mot
from rowsight.io.sources import open_source
from rowsight.sim.topdown import TopDownSimulator, write_sequence
from rowsight.track.base import create_tracker

TRACKERS_SHOWN = ("fieldmap", "lettucetrack", "sort")


@dataclass
class DemoResult:
    """What the demo produced and measured."""

    out_dir: Path
    frames: int
    seconds: float
    detection: dict[str, Any]
    tracking: dict[str, MotMetrics] = field(default_factory=dict)
    spray: dict[str, Any] = field(default_factory=dict)
    baseline: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> str:
        lines = [f"rowsight demo: {self.frames} simulated frames (back-and-forth) in {self.seconds:.0f} s",
                 f"  detection: precision {self.detection['precision']:.3f}, recall {self.detection['recall']:.3f}"]
        for name, m in self.tracking.items():
            s = m.spray
            lines.append(f"  {name:<13} HOTA {m.hota:5.1f}  IDF1 {m.idf1:5.1f}  plants sprayed twice or more: "
                         f"{s.sprayed_multiple} of {s.plants}, missed {s.missed}, merged ids {s.merged_ids}")
        if self.spray:
            sp, b = self.spray, self.baseline
            lines.append(f"  spraying: {sp['covered_95']} of {sp['eligible']} plants ≥ 95 % covered, "
                         f"{sp['double_sprayed']} sprayed twice (every-detection baseline: {b['double_sprayed']}), "
                         f"chemical {100 * (sp['chemical_vs_blanket'] or 0):.0f} % of blanket spraying "
                         f"(scored on the valves' {sp.get('valve_times', 'intended')} switching times)")
        lines.append(f"  → {self.out_dir / 'report.html'}, {self.out_dir / 'overlay.mp4'}, "
                     f"{self.out_dir / 'metrics.json'}")
        return "\n".join(lines)


def run_demo(out_dir: str | Path = "rowsight-demo", frames: int | None = None, seed: int = 0,
             progress: Progress = no_progress) -> DemoResult:
    """Run the demo and write its outputs into *out_dir* (see the module docstring)."""
    from rowsight.apps.spray import SprayFrame, evaluate_baseline_run, evaluate_spray_run, run_spray
    from rowsight.viz.draw import draw_boom, draw_hud, draw_tracks
    from rowsight.viz.video import VideoSink

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = TopDownSimulator().run("back-and-forth", seed=seed, frames=frames)
    n = len(run)
    total = 3 * n
    seq_dir = write_sequence(run, out / "sequence", progress=lambda k: progress(k, total))

    # 1. the three trackers on identical detections (for the comparison table)
    camera = run.camera
    detector = create_detector(DEFAULT_DETECTOR, camera=camera)
    trackers = {name: create_tracker(name, camera=camera) for name in TRACKERS_SHOWN}
    per_det: dict[int, Detections] = {}
    per_trk: dict[str, dict[int, Tracks]] = {name: {} for name in TRACKERS_SHOWN}
    with open_source(seq_dir) as src:
        frame_rate = src.frame_rate_hz
        for frame in src:
            f = frame.index + 1
            d = detector.detect(frame)
            per_det[f] = d
            for name, trk in trackers.items():
                per_trk[name][f] = trk.update(d, image=frame.image if name == "fieldmap" else None, t_s=frame.t_s)
            progress(n + f, total)

    # 2. the spray application (fieldmap + planner + ledger + simulated valves), drawing the overlay
    ledger_db = out / "ledger.db"
    for stale in (ledger_db, ledger_db.with_name("ledger.db-wal"), ledger_db.with_name("ledger.db-shm")):
        stale.unlink(missing_ok=True)
    snapshots: list[tuple[np.ndarray, str]] = []
    snap_at = {1, n // 3, n // 2, (2 * n) // 3, n}
    nozzle_ids: list[int] = []

    with VideoSink(out / "overlay.mp4", fps=frame_rate) as sink:
        def draw(sf: SprayFrame) -> None:
            if sf.image is None:
                return
            if not nozzle_ids:
                nozzle_ids.extend(sorted({0, 1, 2, 3} | set(sf.open_nozzles)))
            img = draw_tracks(sf.image, sf.tracks, treated=set(sf.treated))
            img = draw_hud(img, [f"frame {sf.frame}/{n}  t {sf.t_s:5.2f} s  speed {sf.step.speed_mps:+.2f} m/s",
                                 f"plants claimed {len(sf.treated)}"])
            img = draw_boom(img, nozzle_ids, sf.open_nozzles, sf.faulted)
            sink.write(img)
            if sf.frame in snap_at:
                snapshots.append((img, f"frame {sf.frame}"))
            progress(2 * n + sf.frame, total)

        spray_res = run_spray(seq_dir, f"sqlite:///{ledger_db}", out / "spray", run_name="demo", on_frame=draw)
    spray_eval = evaluate_spray_run(seq_dir, out / "spray" / "valve_events.csv")
    baseline = evaluate_baseline_run(seq_dir)

    gt = read_mot(seq_dir / "gt" / "gt.txt")
    det_metrics = evaluate_detections(gt, per_det)
    write_mot(out / "det.txt", detections_to_mot(per_det), kind="det")
    (out / "tracks").mkdir(exist_ok=True)
    tracking: dict[str, MotMetrics] = {}
    for name in TRACKERS_SHOWN:
        rec = tracks_to_mot(per_trk[name])
        write_mot(out / "tracks" / f"{name}.txt", rec, kind="tracks")
        tracking[name] = evaluate_mot(visible_ground_truth(gt), rec, num_frames=n)  # MOTChallenge style

    seconds = time.perf_counter() - t0
    result = DemoResult(out, n, seconds, det_metrics.as_dict(), tracking, spray_eval.as_dict(per_plant=False),
                        baseline.as_dict(per_plant=False))
    _write_report(out, result, per_trk, run.trajectory.x_m.tolist(), snapshots, spray_res.summary())
    write_json(out / "metrics.json", {
        "scenario": "back-and-forth", "seed": seed, "frames": n, "seconds": seconds,
        "detection": det_metrics.as_dict(),
        "tracking": {k: v.as_dict() for k, v in tracking.items()},
        "spray": spray_eval.as_dict(), "baseline_every_detection": baseline.as_dict(),
    })
    return result


def _write_report(out: Path, res: DemoResult, per_trk: dict[str, dict[int, Tracks]], true_x: list[float],
                  snapshots: list[tuple[np.ndarray, str]], spray_summary: str) -> None:
    from rowsight.viz.plots import bar_chart, line_chart
    from rowsight.viz.report import HtmlReport

    rep = HtmlReport("rowsight demo — spray once on a simulated back-and-forth run")
    rep.paragraph(f"{res.frames} frames at 810×1080, 30 Hz; the robot drives along two lettuce rows, stops, "
                  "and reverses past its starting point, so every plant leaves the view and comes back. "
                  "A tracker that gives a returning plant a new id sprays it twice.")
    rep.heading("Spraying (fieldmap tracker, spray planner, SQLite ledger, simulated valves)")
    sp, b = res.spray, res.baseline
    rep.table(["sprayer", "crops", "eligible", "≥ 95 % covered", "mean coverage", "plants sprayed twice",
               "sprayed in 2+ passes", "sprays on bare soil", "chemical (ml)", "% of blanket spraying"],
              [["rowsight (track once, spray once)", sp["crops"], sp["eligible"], sp["covered_95"],
                100 * sp["mean_coverage"], sp["double_sprayed"], sp["sprayed_in_several_passes"],
                sp["sprays_missing"], sp["chemical_ml"], 100 * (sp["chemical_vs_blanket"] or 0)],
               ["every detection, every frame (no tracking)", b["crops"], b["eligible"], b["covered_95"],
                100 * b["mean_coverage"], b["double_sprayed"], b["sprayed_in_several_passes"], b["sprays_missing"],
                b["chemical_ml"], 100 * (b["chemical_vs_blanket"] or 0)],
               ["blanket (all nozzles, whole run)", sp["crops"], "", "", "", "", "", "", sp["blanket_ml"], 100.0]])
    times = ("the times the simulated valves really switched (their latency and jitter included)"
             if sp.get("valve_times") == "actual" else "the planner's intended valve times")
    rep.paragraph("Eligible: crops the boom passed over after the camera had seen them (the boom is 0.9 m behind "
                  "the camera; plants at the far end of the drive never pass under it). A plant is sprayed twice "
                  "when two applications cover the same part of it: each pass of the boom over it is one. "
                  f"rowsight is scored on {times}. " + spray_summary, small=True)
    saved = sp["blanket_ml"] - sp["chemical_ml"]
    rep.svg(bar_chart({"rowsight": sp["chemical_ml"], "every detection": b["chemical_ml"], "blanket": sp["blanket_ml"]},
                      f"Chemical used (ml) — {saved:.0f} ml saved against blanket spraying", "ml"))
    rep.heading("Detection (crops detector vs. simulator ground truth, IoU ≥ 0.5)")
    d = res.detection
    rep.table(["precision", "recall", "F1", "mean IoU", "TP", "FP", "FN"],
              [[d["precision"], d["recall"], d["f1"], d["mean_iou"], d["tp"], d["fp"], d["fn"]]])
    rep.heading("Tracking (TrackEval) and spray-once counts, all three trackers on identical detections; ground "
                "truth in MOTChallenge style (plants less than 30 % in view left out)")
    rows = []
    for name, m in res.tracking.items():
        s = m.spray
        rows.append([name, m.hota, m.deta, m.assa, m.mota, m.idf1, m.idsw, s.plants, s.sprayed_once,
                     s.sprayed_multiple, s.duplicates, s.missed, s.merged_ids])
    rep.table(["tracker", "HOTA", "DetA", "AssA", "MOTA", "IDF1", "IDSW", "plants", "sprayed once",
               "sprayed twice+", "extra ids", "missed", "merged ids"], rows)
    rep.paragraph("A merged id covers several plants: it treats only the first, the ledger holds the others "
                  "as treated, so they count as missed.", small=True)
    rep.svg(bar_chart({k: float(v.spray.sprayed_multiple) for k, v in res.tracking.items()},
                      "Plants that would be sprayed more than once (lower is better)", "plants"))
    series = {}
    for name, per in per_trk.items():
        seen: set[int] = set()
        xs, ys = [], []
        for f in sorted(per):
            seen.update(per[f].ids.tolist())
            xs.append(f)
            ys.append(len(seen))
        series[name] = (xs, ys)
    rep.svg(line_chart(series, "Distinct plant ids issued so far (the field has a fixed number of plants)",
                       "frame", "ids"))
    frames = list(range(1, len(true_x) + 1))
    rep.svg(line_chart({"robot": (frames, [x - true_x[0] for x in true_x])},
                       "Robot position along the row (simulator truth, m)", "frame", "x (m)"))
    rep.heading("Frames from overlay.mp4")
    rep.images(snapshots, width_px=220)
    rep.paragraph(f"Generated in {res.seconds:.1f} s. Reproduce: rowsight demo --out {out}", small=True)
    rep.write(out / "report.html")
