"""External peer trackers on rowsight's detections, and the LettuceMOT replay benchmark.

Adapters run trackers from PyPI on the same ``{frame: Detections}`` that rowsight's trackers get
(e.g. from :func:`rowsight.sim.replay.replay_detections`) and return MOTChallenge rows
(:class:`rowsight.io.mot.MotRecords`). Peers are imported lazily; a peer whose package is missing is
reported as "not installed" and skipped, never a crash. They are not dependencies of rowsight.

Peers (roboflow ``trackers`` 2.6.1, with its defaults): ``trackers-sort`` (``SORTTracker``),
``trackers-bytetrack`` (``ByteTrackTracker``), ``trackers-ocsort`` (``OCSORTTracker``). Their output
boxes are the input detections of the matched tracks; ids are shifted to start at 1.

Peer environment. ``trackers`` needs the GUI build of OpenCV (``opencv-python``) and ``supervision``,
which must not go into rowsight's own environment (it would fight ``opencv-python-headless`` over
``cv2``). Set up a separate venv::

    python3 -m venv /tmp/peers-venv
    /tmp/peers-venv/bin/pip install --upgrade pip
    /tmp/peers-venv/bin/pip install trackers==2.6.1       # pulls opencv-python, supervision, scipy
    /tmp/peers-venv/bin/pip install --no-deps -e .         # rowsight itself (keeps opencv-python's cv2)
    /tmp/peers-venv/bin/pip install typer rich pyyaml motrics   # rowsight's remaining runtime needs (metrics: motrics)
    /tmp/peers-venv/bin/python -c "import trackers, cv2, rowsight"

``pip check`` then reports that rowsight wants ``opencv-python-headless``: harmless, ``opencv-python``
provides the same ``cv2``. Where the GUI OpenCV fails to import for want of ``libGL.so.1``, install
``apt-get install -y libgl1 libglib2.0-0``, or install ``trackers`` with ``--no-deps`` and add its
needs (``supervision scipy rich requests pydeprecate``) with ``opencv-python-headless``.

Benchmark (one core; HOTA/IDF1/IDSW and spray-once duplicates from :mod:`rowsight.eval.mot`, latency
of ``update`` per frame)::

    /tmp/peers-venv/bin/python bench/peers.py --gt ../shared/data/lettucemot/BF1/gt.txt --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.detections import Detections
from rowsight.io.mot import MotRecords, read_mot

#: name -> (module, class) of the peer trackers.
PEERS: dict[str, tuple[str, str]] = {
    "trackers-sort": ("trackers", "SORTTracker"),
    "trackers-bytetrack": ("trackers", "ByteTrackTracker"),
    "trackers-ocsort": ("trackers", "OCSORTTracker"),
}


class PeerUnavailable(RuntimeError):
    """A peer tracker's package is not installed (or does not import)."""


def _load(name: str) -> tuple[Any, Any]:
    """The peer's tracker class and the ``supervision`` module, imported now."""
    if name not in PEERS:
        raise KeyError(f"unknown peer {name!r}; known: {', '.join(PEERS)}")
    module, cls = PEERS[name]
    try:
        sv = importlib.import_module("supervision")
        return getattr(importlib.import_module(module), cls), sv
    except Exception as exc:  # ImportError, or a broken install (e.g. libGL missing)
        raise PeerUnavailable(f"not installed ({type(exc).__name__}: {exc})".splitlines()[0]) from None


def peer_status(name: str) -> str:
    """``"ok"`` if the peer imports, else ``"not installed (...)"`` saying why."""
    try:
        _load(name)
    except PeerUnavailable as exc:
        return str(exc)
    return "ok"


@dataclass(frozen=True)
class Run:
    """One tracker's output on one replay.

    Attributes:
        name: Tracker name.
        status: ``"ok"`` or why it did not run (``"not installed (...)"``).
        records: The tracks as MOTChallenge rows (empty when it did not run).
        latency_s: ``(T,)`` seconds spent in ``update`` for each frame.
    """

    name: str
    status: str
    records: MotRecords = field(default_factory=MotRecords.empty)
    latency_s: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))


def _collect(
    step: Callable[[Detections], tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]],
    detections: Mapping[int, Detections],
) -> tuple[MotRecords, NDArray[np.float64]]:
    frames, ids, boxes, scores, lat = [], [], [], [], []
    for f in sorted(detections):
        t0 = time.perf_counter()
        i, b, s = step(detections[f])
        lat.append(time.perf_counter() - t0)
        frames.append(np.full(len(i), f, dtype=np.int64))
        ids.append(i)
        boxes.append(b.reshape(-1, 4))
        scores.append(s)
    if not frames or sum(len(i) for i in ids) == 0:
        return MotRecords.empty(), np.asarray(lat)
    rec = MotRecords(
        np.concatenate(frames), np.concatenate(ids), np.concatenate(boxes), np.concatenate(scores)
    )
    return rec, np.asarray(lat)


def run_peer(name: str, detections: Mapping[int, Detections], **kwargs: Any) -> Run:
    """Run peer *name* (constructed with *kwargs*) over the frames of *detections*, in frame order.

    Returns:
        The run; ``status`` is ``"not installed (...)"`` and nothing ran when the peer is missing.
    """
    try:
        cls, sv = _load(name)
    except PeerUnavailable as exc:
        return Run(name, str(exc))
    tracker = cls(**kwargs)

    def step(d: Detections) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        if len(d):
            svd = sv.Detections(xyxy=d.xyxy.copy(), confidence=d.scores.copy(), class_id=d.class_ids.copy())
        else:
            svd = sv.Detections.empty()
        out = tracker.update(svd)
        tid = np.asarray(out.tracker_id if out.tracker_id is not None else [], dtype=np.int64)
        keep = tid >= 0
        conf = out.confidence if out.confidence is not None else np.ones(len(tid))
        return tid[keep] + 1, np.asarray(out.xyxy, dtype=np.float64)[keep], np.asarray(conf, float)[keep]

    rec, lat = _collect(step, detections)
    return Run(name, "ok", rec, lat)


def run_rowsight(name: str, detections: Mapping[int, Detections], **kwargs: Any) -> Run:
    """Run a registered rowsight tracker the same way (same timing harness)."""
    from rowsight.track.base import create_tracker

    tracker = create_tracker(name, **kwargs)

    def step(d: Detections) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        t = tracker.update(d)
        return t.ids, t.xyxy, t.scores

    rec, lat = _collect(step, detections)
    return Run(name, "ok", rec, lat)


def run_peers(detections: Mapping[int, Detections], names: Iterable[str] | None = None) -> dict[str, Run]:
    """Run every peer (or *names*); missing ones come back with their "not installed" status."""
    return {n: run_peer(n, detections) for n in (names or PEERS)}


def _pin_one_core() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:
        pass


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gt", type=Path, required=True, help="MOTChallenge gt.txt to replay")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--trackers", nargs="+", default=["sort", "lettucetrack", *PEERS])
    p.add_argument("--jitter-px", type=float, default=3.0)
    p.add_argument("--size-jitter", type=float, default=0.05)
    p.add_argument("--drop-rate", type=float, default=0.05)
    p.add_argument("--fp-per-frame", type=float, default=0.3)
    p.add_argument("--frame-drop-rate", type=float, default=0.0)
    p.add_argument("--image-size", type=int, nargs=2, default=[810, 1080], metavar=("W", "H"))
    p.add_argument("--json", type=Path, help="also write the per-seed results here")
    a = p.parse_args(argv)
    _pin_one_core()

    from rowsight.sim.replay import ReplayNoise, replay_detections

    try:
        from rowsight.eval.mot import evaluate_mot
    except ImportError:  # the evaluation module may be absent in older trees
        evaluate_mot = None
    gt = read_mot(a.gt)
    noise = ReplayNoise(a.jitter_px, a.size_jitter, a.drop_rate, a.fp_per_frame, a.frame_drop_rate)
    rows: dict[str, list[dict[str, float]]] = {}
    status: dict[str, str] = {}
    for seed in a.seeds:
        dets = replay_detections(gt, noise, seed, image_size=tuple(a.image_size))
        for name in a.trackers:
            run = run_peer(name, dets) if name in PEERS else run_rowsight(name, dets)
            status[name] = run.status
            if run.status != "ok":
                continue
            r = {
                "seed": seed,
                "median_ms": 1e3 * float(np.median(run.latency_s)),
                "p99_ms": 1e3 * float(np.percentile(run.latency_s, 99)),
                "ids": len(np.unique(run.records.ids)),
            }
            if evaluate_mot is not None:
                try:
                    m = evaluate_mot(gt, run.records, num_frames=gt.max_frame())
                    r.update(hota=m.hota, idf1=m.idf1, idsw=m.idsw, duplicates=m.spray.duplicates,
                             deta=m.deta, assa=m.assa)
                except Exception as exc:  # metrics backend missing: latency only
                    status[name] = f"ok (no metrics: {exc})"
            rows.setdefault(name, []).append(r)
    keys = ["hota", "idf1", "idsw", "duplicates", "ids", "median_ms", "p99_ms"]
    print(f"{'tracker':20s} " + " ".join(f"{k:>10s}" for k in keys) + f"   (mean of seeds {a.seeds})")
    for name in a.trackers:
        if name not in rows:
            print(f"{name:20s} skipped: {status.get(name)}")
            continue
        mean = {k: float(np.mean([r[k] for r in rows[name]])) for k in keys if k in rows[name][0]}
        print(f"{name:20s} " + " ".join(f"{mean[k]:10.2f}" if k in mean else f"{'-':>10s}" for k in keys))
    if a.json:
        a.json.write_text(json.dumps({"noise": vars(noise), "status": status, "runs": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
