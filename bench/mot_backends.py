"""Speed and agreement of the MOT metric backends (motrics, TrackEval) on LettuceMOT B&F1.

Ground truth: ``BF1/gt.txt``. Tracker output: the SORT tracker on the B&F1 boxes replayed through the
``field`` noise model (:func:`rowsight.sim.replay.replay_detections`, seed 0: correlated jitter, burst
misses, weeds, merged neighbours), and the ground truth itself (a perfect tracker). Each backend scores
both through :func:`rowsight.eval.mot.evaluate_mot` (the same preprocessing; only the metric classes
differ). Two times per backend, each the median wall time of ``--repeat`` calls after a warm-up call, on
one process: ``metrics``, the three metric classes' ``eval_sequence`` on the prepared per-frame data
(what the backend does), and ``end to end``, the whole ``evaluate_mot`` call (cleaning, the per-frame
data, the metrics and the spray-once counts, which do not depend on the backend). The fields of both
backends are compared and the largest difference printed.

TrackEval is optional (``pip install --no-deps trackeval==1.3.0`` beside rowsight); without it only
motrics is timed::

    python bench/mot_backends.py ../shared/data/lettucemot/BF1/gt.txt --repeat 5
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import logging
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

from rowsight.eval import mot as mot_eval
from rowsight.eval.mot import BACKENDS, MotMetrics, evaluate_mot
from rowsight.io.mot import MotRecords, read_mot
from rowsight.sim.replay import noise_preset, replay_detections, run_tracker
from rowsight.track.base import create_tracker

SCORES = ("hota", "deta", "assa", "assre", "asspr", "loca", "mota", "motp", "idf1", "idp", "idr", "idsw", "frag")


def noisy_sort_tracks(gt: MotRecords, seed: int = 0) -> MotRecords:
    """SORT's tracks on the ground truth's boxes replayed through the ``field`` noise model."""
    dets = replay_detections(gt, noise_preset("field"), seed=seed)
    return run_tracker(create_tracker("sort"), dets)


def _median_s(call: Callable[[], object], repeat: int) -> float:
    call()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def time_backend(backend: str, gt: MotRecords, tracks: MotRecords, repeat: int) -> tuple[float, float, MotMetrics]:
    """Median seconds of the metric step and of one ``evaluate_mot`` call, and the result."""
    module = mot_eval._import_backend(backend)
    g, t, n = mot_eval._prepare(gt, tracks, None, mot_eval._Sources.named("BF1"))
    data = mot_eval._metric_data(g, t, n, "BF1", similarity=mot_eval._needs_similarity(module))
    metrics = mot_eval._metric_objects(module)
    metric_s = _median_s(lambda: [m.eval_sequence(data) for m in metrics.values()], repeat)
    total_s = _median_s(lambda: evaluate_mot(gt, tracks, name="BF1", backend=backend), repeat)
    return metric_s, total_s, evaluate_mot(gt, tracks, name="BF1", backend=backend)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("gt", type=Path, help="LettuceMOT BF1/gt.txt")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    gt = read_mot(args.gt)
    cases = {"sort+field noise": noisy_sort_tracks(gt), "gt as tracks": gt}
    backends = [b for b in BACKENDS if importlib.util.find_spec(BACKENDS[b][0].split(".")[0]) is not None]
    print(f"B&F1: {len(gt)} gt rows, {gt.max_frame()} frames; median of {args.repeat} calls, 1 process")
    for case, tracks in cases.items():
        res = {b: time_backend(b, gt, tracks, args.repeat) for b in backends}
        m0 = next(iter(res.values()))[2]
        print(f"  {case} ({len(tracks)} rows): HOTA {m0.hota:.3f}, IDF1 {m0.idf1:.3f}, IDSW {m0.idsw}")
        for b, (metric_s, total_s, _) in res.items():
            print(f"    {b:<10} metrics {metric_s * 1000:7.1f} ms   end to end {total_s * 1000:7.1f} ms")
        if len(res) == 2:
            (ma_s, ta_s, ma), (mb_s, tb_s, mb) = res.values()
            da, db = dataclasses.asdict(ma), dataclasses.asdict(mb)
            diff = max(abs(da[k] - db[k]) for k in SCORES)
            print(f"    trackeval / motrics: metrics {mb_s / ma_s:.1f}x, end to end {tb_s / ta_s:.1f}x; "
                  f"largest difference of any score {diff:.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
