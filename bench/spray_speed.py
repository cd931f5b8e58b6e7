"""Speed of the whole spray pipeline against merely decoding its frames, in the same run.

Simulates a back-and-forth sequence (810×1080 JPEG frames, the default look), then times

1. **decode only**: iterating ``rowsight.io.sources.open_source`` over the sequence (read + JPEG decode,
   nothing else), best of two passes;
2. **the spray pipeline**: ``rowsight.apps.spray.run_spray`` on the same frames — the ``crops`` detector on
   the images, the ``fieldmap`` tracker with image ego-motion, the spray planner, the treatment session with
   a SQLite ledger in a temporary folder (``synchronous=FULL``: every commit is fsync'd) and the simulated
   valve driver — with each stage's time measured by wrapping its entry point.

Prints absolute ms/frame, the speed ratio (decode-only time / pipeline time: 1.0 would be "as fast as
decoding"), and where the pipeline's time goes. The target of issue 8 is a ratio ≥ 0.5.

Usage: ``python bench/spray_speed.py [--frames 300] [--commit-frames 30] [--markdown FILE] [--json FILE]``
"""

from __future__ import annotations

import argparse
import functools
import os
import resource
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from _common import emit
from rowsight.act.drivers import SafeValveBank
from rowsight.act.ledger.sql import SqlLedger
from rowsight.act.session import CommitGrouping
from rowsight.act.spray import SprayPlanner
from rowsight.apps.common import FEED_PREFETCH, build_detector
from rowsight.apps.spray import run_spray
from rowsight.core.frame import Frame
from rowsight.io import images as io_images
from rowsight.io.calibration import load_camera
from rowsight.io.sources import open_source
from rowsight.sim.topdown import TopDownSimulator, write_sequence
from rowsight.track.fieldmap.tracker import FieldMapTracker

STAGES = ("decode", "detect", "track", "plan", "ledger", "driver")


class _Clock:
    """Accumulated seconds per stage."""

    def __init__(self) -> None:
        self.s = dict.fromkeys(STAGES, 0.0)
        self.calls = dict.fromkeys(STAGES, 0)

    def wrap(self, stage: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def timed(*a: Any, **k: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.s[stage] += time.perf_counter() - t0
                self.calls[stage] += 1

        return timed


class _TimedDetector:
    def __init__(self, inner: Any, clock: _Clock) -> None:
        self.inner, self.clock = inner, clock

    def detect(self, frame: Frame) -> Any:
        t0 = time.perf_counter()
        try:
            return self.inner.detect(frame)
        finally:
            self.clock.s["detect"] += time.perf_counter() - t0
            self.clock.calls["detect"] += 1


def decode_only(seq: Path) -> tuple[float, int]:
    """Seconds and frames of one pass of reading and decoding every frame."""
    t0 = time.perf_counter()
    n = 0
    with open_source(seq) as src:
        for _ in src:
            n += 1
    return time.perf_counter() - t0, n


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def pipeline(seq: Path, work: Path, commit_frames: int, prefetch: int) -> tuple[float, float, _Clock, Any]:
    """Wall seconds and CPU seconds (all threads) of a whole spray run, the per-stage clock and its result."""
    clock = _Clock()
    patches = [(io_images.cv2, "imdecode", "decode"), (FieldMapTracker, "update", "track"),
               (SprayPlanner, "step", "plan"), (SqlLedger, "commit", "ledger"), (SqlLedger, "finish_run", "ledger"),
               (SafeValveBank, "apply", "driver"), (SafeValveBank, "close_all", "driver")]
    saved = [(obj, name, getattr(obj, name)) for obj, name, _ in patches]
    for obj, name, stage in patches:
        setattr(obj, name, clock.wrap(stage, getattr(obj, name)))
    try:
        det = _TimedDetector(build_detector(None, load_camera(seq / "calib.yaml")), clock)
        t0, c0 = time.perf_counter(), _cpu_s()
        res = run_spray(seq, f"sqlite:///{work / f'ledger{prefetch}.db'}", work / f"out{prefetch}", detector=det,
                        grouping=CommitGrouping(max_frames=commit_frames), prefetch=prefetch)
        total, cpu = time.perf_counter() - t0, _cpu_s() - c0
    finally:
        for obj, name, fn in saved:
            setattr(obj, name, fn)
    return total, cpu, clock, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=300, help="frames to simulate")
    ap.add_argument("--seed", type=int, default=0, help="simulator seed")
    ap.add_argument("--commit-frames", type=int, default=30, help="frames per ledger commit at most (1: every frame)")
    ap.add_argument("--markdown", type=Path, help="write the table as Markdown")
    ap.add_argument("--json", type=Path, help="write the numbers as JSON")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        run = TopDownSimulator().run("back-and-forth", seed=a.seed, frames=a.frames)
        seq = write_sequence(run, work / "seq")
        decode_s, n = min(decode_only(seq) for _ in range(2))
        seq_s, _, clock, res = pipeline(seq, work, a.commit_frames, 0)
        par_s, par_cpu_s, _, _ = pipeline(seq, work, a.commit_frames, FEED_PREFETCH)
        decode_s = min(decode_s, decode_only(seq)[0])
        with open_source(seq) as src:
            w, h = src.image_size or (0, 0)
    per = {k: 1000.0 * v / n for k, v in clock.s.items()}
    seq_ms, par_ms, decode_ms, cpu_ms = (1000.0 * s / n for s in (seq_s, par_s, decode_s, par_cpu_s))
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    floor_ms = cpu_ms / cores
    other_ms = seq_ms - sum(per.values())
    ratio, ratio_seq = decode_ms / par_ms, decode_ms / seq_ms
    lines = [
        f"Spray pipeline vs decode-only, {n} frames {w}×{h} (back-and-forth, seed {a.seed}), same run, "
        f"commits grouped up to {a.commit_frames} frames ({res.commits} commits):",
        "",
        "| | ms/frame | share of the sequential pipeline |",
        "|---|---:|---:|",
        f"| decode only (open_source iteration, best of three) | {decode_ms:.1f} | |",
        f"| **spray pipeline as shipped** (decoding and detection in two worker threads, {FEED_PREFETCH} frames "
        f"ahead) | **{par_ms:.1f}** | |",
        f"| — its CPU time, all threads | {cpu_ms:.1f} | |",
        f"| spray pipeline, one thread (for the breakdown) | {seq_ms:.1f} | 100 % |",
        *(f"| — {k} | {per[k]:.1f} | {100 * per[k] / seq_ms:.0f} % |" for k in STAGES),
        f"| — other (feed, session, sinks, start-up, outputs) | {other_ms:.1f} | {100 * other_ms / seq_ms:.0f} % |",
        "",
        f"Speed ratio (decode-only time / pipeline time): **{ratio:.2f}×** as shipped, {ratio_seq:.2f}× on one "
        "thread (target ≥ 0.5×).",
        "",
        f"CPU bound on this machine: {cpu_ms:.1f} ms of CPU per frame over {cores} cores is at least "
        f"{floor_ms:.1f} ms/frame however well the stages overlap, a ratio of at most {decode_ms / floor_ms:.2f}×.",
    ]
    data = {"frames": n, "width_px": w, "height_px": h, "commit_frames": a.commit_frames, "commits": res.commits,
            "decode_only_ms_per_frame": decode_ms, "pipeline_ms_per_frame": par_ms,
            "pipeline_one_thread_ms_per_frame": seq_ms, "ratio": ratio, "ratio_one_thread": ratio_seq,
            "cpu_ms_per_frame": cpu_ms, "cores": cores, "cpu_bound_ms_per_frame": floor_ms,
            "prefetch": FEED_PREFETCH, "stage_ms_per_frame": {**per, "other": other_ms}, "stage_calls": clock.calls}
    emit("\n".join(lines), a.markdown, a.json, data)


if __name__ == "__main__":
    main()
