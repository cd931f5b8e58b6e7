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

from rowsight.apps.common import Progress, no_progress, write_json
from rowsight.apps.detect import detections_to_records
from rowsight.apps.track import tracks_to_records
from rowsight.core.detections import Detections
from rowsight.core.tracks import Tracks
from rowsight.detect.base import create_detector
from rowsight.eval.detection import evaluate_detections
from rowsight.eval.mot import MotMetrics, evaluate_mot
from rowsight.io.mot import read_mot, write_mot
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

    def summary(self) -> str:
        lines = [f"rowsight demo: {self.frames} simulated frames (back-and-forth) in {self.seconds:.0f} s",
                 f"  detection: precision {self.detection['precision']:.3f}, recall {self.detection['recall']:.3f}"]
        for name, m in self.tracking.items():
            s = m.spray
            lines.append(f"  {name:<13} HOTA {m.hota:5.1f}  IDF1 {m.idf1:5.1f}  plants sprayed twice or more: "
                         f"{s.sprayed_multiple} of {s.plants}")
        lines.append(f"  → {self.out_dir / 'report.html'}, {self.out_dir / 'overlay.mp4'}, "
                     f"{self.out_dir / 'metrics.json'}")
        return "\n".join(lines)


def run_demo(out_dir: str | Path = "rowsight-demo", frames: int | None = None, seed: int = 0,
             progress: Progress = no_progress) -> DemoResult:
    """Run the demo and write its outputs into *out_dir* (see the module docstring)."""
    from rowsight.viz.draw import draw_hud, draw_tracks
    from rowsight.viz.video import VideoSink

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sim = TopDownSimulator()
    run = sim.run("back-and-forth", seed=seed, frames=frames)
    n = len(run)
    total = 2 * n
    seq_dir = write_sequence(run, out / "sequence", progress=lambda k: progress(k, total))

    camera = run.camera
    detector = create_detector("crops", camera=camera)
    trackers = {name: create_tracker(name, camera=camera) for name in TRACKERS_SHOWN}
    per_det: dict[int, Detections] = {}
    per_trk: dict[str, dict[int, Tracks]] = {name: {} for name in TRACKERS_SHOWN}
    est_x: list[float] = []
    snapshots: list[tuple[np.ndarray, str]] = []
    snap_at = {0, n // 3, n // 2, (2 * n) // 3, n - 1}
    with open_source(seq_dir) as src, VideoSink(out / "overlay.mp4", fps=src.frame_rate_hz) as sink:
        for frame in src:
            f = frame.index + 1
            d = detector.detect(frame)
            per_det[f] = d
            for name, trk in trackers.items():
                image = frame.image if name == "fieldmap" else None
                per_trk[name][f] = trk.update(d, image=image, t_s=frame.t_s)
            fm = trackers["fieldmap"]
            pose = fm.last_pose.T_field_robot  # type: ignore[attr-defined]
            est_x.append(pose.x_m)
            seen = len(np.unique(np.concatenate([t.ids for t in per_trk["fieldmap"].values()])))
            img = draw_tracks(frame.image, per_trk["fieldmap"][f])
            img = draw_hud(img, [f"frame {f}/{n}  t {frame.t_s:5.2f} s", f"x {pose.x_m:+.2f} m  plants {seen}"])
            sink.write(img)
            if frame.index in snap_at:
                snapshots.append((img, f"frame {f}"))
            progress(n + f, total)

    gt = read_mot(seq_dir / "gt" / "gt.txt")
    det_metrics = evaluate_detections(gt, per_det)
    write_mot(out / "det.txt", detections_to_records(per_det), kind="det")
    (out / "tracks").mkdir(exist_ok=True)
    tracking: dict[str, MotMetrics] = {}
    for name in TRACKERS_SHOWN:
        rec = tracks_to_records(per_trk[name])
        write_mot(out / "tracks" / f"{name}.txt", rec, kind="tracks")
        tracking[name] = evaluate_mot(gt, rec, num_frames=n)

    seconds = time.perf_counter() - t0
    result = DemoResult(out, n, seconds, det_metrics.as_dict(), tracking)
    true_x = run.trajectory.x_m.tolist()
    _write_report(out, result, per_trk, est_x, true_x, snapshots)
    write_json(out / "metrics.json", {
        "scenario": "back-and-forth", "seed": seed, "frames": n, "seconds": seconds,
        "detection": det_metrics.as_dict(),
        "tracking": {k: v.as_dict() for k, v in tracking.items()},
    })
    return result


def _write_report(out: Path, res: DemoResult, per_trk: dict[str, dict[int, Tracks]], est_x: list[float],
                  true_x: list[float], snapshots: list[tuple[np.ndarray, str]]) -> None:
    from rowsight.viz.plots import bar_chart, line_chart
    from rowsight.viz.report import HtmlReport

    rep = HtmlReport("rowsight demo — spray-once tracking on a simulated back-and-forth run")
    rep.paragraph(f"{res.frames} frames at 810×1080, 30 Hz; the robot drives along two lettuce rows, stops, "
                  "and reverses past its starting point, so every plant leaves the view and comes back. "
                  "A tracker that gives a returning plant a new id sprays it twice.")
    rep.heading("Detection (crops detector vs. simulator ground truth, IoU ≥ 0.5)")
    d = res.detection
    rep.table(["precision", "recall", "F1", "mean IoU", "TP", "FP", "FN"],
              [[d["precision"], d["recall"], d["f1"], d["mean_iou"], d["tp"], d["fp"], d["fn"]]])
    rep.heading("Tracking (TrackEval) and spray-once counts")
    rows = []
    for name, m in res.tracking.items():
        s = m.spray
        rows.append([name, m.hota, m.deta, m.assa, m.mota, m.idf1, m.idsw, s.plants, s.sprayed_once,
                     s.sprayed_multiple, s.duplicates, s.missed])
    rep.table(["tracker", "HOTA", "DetA", "AssA", "MOTA", "IDF1", "IDSW", "plants", "sprayed once",
               "sprayed twice+", "extra ids", "missed"], rows)
    rep.svg(bar_chart({k: float(v.spray.sprayed_multiple) for k, v in res.tracking.items()},
                      "Plants sprayed more than once (lower is better)", "plants"))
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
    frames = list(range(1, len(est_x) + 1))
    xs = {"field-map estimate": (frames, est_x)}
    if true_x:
        x0 = true_x[0]
        xs["truth"] = (frames, [x - x0 for x in true_x][: len(frames)])
    rep.svg(line_chart(xs, "Robot position along the row (m)", "frame", "x (m)"))
    rep.heading("Frames from overlay.mp4")
    rep.images(snapshots, width_px=220)
    rep.paragraph(f"Generated in {res.seconds:.1f} s. Reproduce: rowsight demo --out {out}", small=True)
    rep.write(out / "report.html")
