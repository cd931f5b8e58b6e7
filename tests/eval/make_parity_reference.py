"""Write the parity sequences (``tests/eval/data/parity/``) and TrackEval 1.3.0's scores of them.

The sequences are MOTChallenge folders (``gt/<seq>/gt/gt.txt``, ``seqinfo.ini``; tracker files in
``trackers/trk/data/<seq>.txt``) chosen to exercise what the metrics decide: re-entries with new ids, an id
swap, false positives (``row-0..2``); boxes at IoU exactly 0.5 and just either side of it (``threshold``);
dense, overlapping plants whose ids hop between neighbours (``crowded``); gaps in the ground truth, empty
frames at the start and after the last row, a tracker that starts late (``sparse``); a tracker far from
every plant (``false-positives``); zero-width, 2 px and partly outside boxes (``degenerate``); an empty
tracker file (``no-tracks``). ``trackeval_1.3.0.json`` holds TrackEval's own MOTChallenge route's
scores of them (``trackeval.Evaluator`` + ``datasets.MotChallenge2DBox``), per sequence and combined.

The files are committed: ``test_mot_parity.py`` compares rowsight's scores with the recorded ones on every
run, and with a live TrackEval when it can be imported. Regenerate (TrackEval installed aside, since its
wheel requires the GUI OpenCV)::

    pip install --no-deps --target /tmp/te trackeval==1.3.0
    PYTHONPATH=/tmp/te python -m tests.eval.make_parity_reference
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from rowsight.io.mot import MotRecords, SeqInfo, write_mot, write_seqinfo

PARITY = Path(__file__).resolve().parent / "data" / "parity"
REFERENCE = PARITY / "trackeval_1.3.0.json"
TRACKER = "trk"
#: TrackEval's result fields kept in the reference: HOTA's are arrays over its 19 α thresholds.
HOTA_FIELDS = ("HOTA", "DetA", "AssA", "AssRe", "AssPr", "LocA", "HOTA_TP", "HOTA_FN", "HOTA_FP")
CLEAR_FIELDS = ("MOTA", "MOTP", "IDSW", "Frag", "CLR_TP", "CLR_FN", "CLR_FP", "CLR_Frames", "MT", "ML")
IDENTITY_FIELDS = ("IDF1", "IDP", "IDR", "IDTP", "IDFN", "IDFP")


def _records(rows: list[tuple[float, float, float, float, float, float]]) -> MotRecords:
    """Rows ``(frame, id, left, top, width, height)``."""
    if not rows:
        return MotRecords.empty()
    a = np.asarray(rows, dtype=float)
    xyxy = np.column_stack([a[:, 2], a[:, 3], a[:, 2] + a[:, 4], a[:, 3] + a[:, 5]])
    return MotRecords(a[:, 0], a[:, 1], xyxy, np.ones(len(a)), np.ones(len(a)), np.ones(len(a)))


def _drive(rng: np.random.Generator, n_frames: int) -> tuple[list[Any], list[Any]]:
    """Plants in three rows under a camera that drives forward then backs up (plants leave and re-enter);
    the tracker jitters ~4 px, misses 10 %, gives a new id after each gap, swaps two ids, and has a false
    positive."""
    gt, tr = [], []
    for pid in range(1, 13):
        x, y0 = 150.0 + 200.0 * (pid % 3), -300.0 + 90.0 * pid
        track_id, was_visible = 100 + pid, False
        for f in range(1, n_frames + 1):
            y = y0 + 14.0 * (f if f <= 35 else 70 - f)
            visible = 0.0 <= y <= 700.0
            if visible:
                gt.append((f, pid, x - 20, y - 20, 40, 40))
                if not was_visible and f > 1:
                    track_id += 1000
                if rng.random() > 0.1:
                    tid = {101: 102, 102: 101}.get(track_id, track_id) if f > 40 else track_id
                    tr.append((f, tid, x - 20 + rng.normal(0, 4), y - 20 + rng.normal(0, 4), 40, 40))
            was_visible = visible
    tr += [(f, 900, 630.0, 40.0 * f - 20, 40, 40) for f in range(5, 15)]
    return gt, tr


def _threshold() -> tuple[list[Any], list[Any]]:
    """30×30 px plants; tracker boxes shifted so that IoU is exactly 0.5 (shift 10 px), or just below or
    above it, and HOTA's α grid points (IoU 0.25, 0.75)."""
    gt, tr = [], []
    shifts = {1: 10.0, 2: 10.01, 3: 9.99, 4: 18.0, 5: 3.0 + 3.0 / 7.0, 6: 0.0}
    for f in range(1, 16):
        for pid, dx in shifts.items():
            x, y = 60.0 * pid, 20.0 + 10.0 * f
            gt.append((f, pid, x, y, 30, 30))
            tid = pid + (50 if f > 8 and pid % 2 else 0)  # odd plants change id halfway
            tr.append((f, tid, x + dx, y, 30, 30))
    return gt, tr


def _crowded(rng: np.random.Generator) -> tuple[list[Any], list[Any]]:
    """A 5×4 grid of 40 px plants 32 px apart (neighbours overlap), jitter 6 px, ids hopping to a neighbour."""
    gt, tr = [], []
    ids = {pid: 200 + pid for pid in range(20)}
    for f in range(1, 31):
        if f % 7 == 0:
            a, b = rng.choice(20, size=2, replace=False)
            ids[a], ids[b] = ids[b], ids[a]
        for pid in range(20):
            x, y = 32.0 * (pid % 5) + 2.0 * f, 32.0 * (pid // 5) + 100
            gt.append((f, pid + 1, x, y, 40, 40))
            if rng.random() < 0.9:
                tr.append((f, ids[pid], x + rng.normal(0, 6), y + rng.normal(0, 6), 40 + rng.normal(0, 3), 40))
    return gt, tr


def _sparse() -> tuple[list[Any], list[Any]]:
    """Ground truth only in frames 4–10 and 16–20 of a 25-frame sequence; the tracker starts at frame 7."""
    gt, tr = [], []
    for f in [*range(4, 11), *range(16, 21)]:
        for pid in (1, 2):
            x, y = 100.0 * pid, 5.0 * f
            gt.append((f, pid, x, y, 50, 50))
            if f >= 7:
                tr.append((f, pid + 10 * (f >= 16), x + 5, y + 5, 50, 50))
    return gt, tr


def _false_positives() -> tuple[list[Any], list[Any]]:
    gt = [(f, 1, 100.0, 100.0, 40, 40) for f in range(1, 11)]
    tr = [(f, 7, 500.0, 500.0, 40, 40) for f in range(1, 11)]
    return gt, tr


def _degenerate() -> tuple[list[Any], list[Any]]:
    """Zero-width boxes (IoU 0 even with themselves, in TrackEval), 2 px boxes, boxes partly left of and
    above the image (negative coordinates)."""
    gt, tr = [], []
    for f in range(1, 9):
        gt += [(f, 1, 50.0, 50.0, 0, 30), (f, 2, 200.0, 20.0, 2, 2), (f, 3, -15.0, -10.0, 40, 40)]
        tr += [(f, 11, 50.0, 50.0, 0, 30), (f, 12, 200.5, 20.0, 2, 2), (f, 13, -14.0, -10.0, 40, 40)]
    return gt, tr


def sequences() -> dict[str, tuple[list[Any], list[Any], int]]:
    """Name → (gt rows, tracker rows, sequence length)."""
    rng = np.random.default_rng(7)
    out: dict[str, tuple[list[Any], list[Any], int]] = {}
    for i in range(3):
        n = 60 + 10 * i
        out[f"row-{i}"] = (*_drive(rng, n), n)
    out["threshold"] = (*_threshold(), 15)
    out["crowded"] = (*_crowded(rng), 30)
    out["sparse"] = (*_sparse(), 25)
    out["false-positives"] = (*_false_positives(), 10)
    out["degenerate"] = (*_degenerate(), 8)
    out["no-tracks"] = (_false_positives()[0], [], 10)
    return out


def write_sequences(root: Path) -> list[str]:
    """Write every sequence (MOTChallenge layout, TrackEval's folder conventions) under *root*."""
    names = []
    for name, (gt, tr, n) in sequences().items():
        write_mot(root / "gt" / name / "gt" / "gt.txt", _records(gt), kind="gt")
        write_seqinfo(root / "gt" / name, SeqInfo(name, n, 800, 720))
        write_mot(root / "trackers" / TRACKER / "data" / f"{name}.txt", _records(tr))
        names.append(name)
    (root / "seqmap.txt").write_text("name\n" + "\n".join(names) + "\n")
    return names


def trackeval_results(root: Path) -> dict[str, dict[str, dict[str, Any]]]:
    """TrackEval's own MOTChallenge evaluation of the files under *root*: sequence (and ``COMBINED_SEQ``)
    → metric → field → value (lists for HOTA's α arrays)."""
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        import trackeval

        evaluator = trackeval.Evaluator({
            "USE_PARALLEL": False, "PRINT_RESULTS": False, "PRINT_CONFIG": False, "TIME_PROGRESS": False,
            "OUTPUT_SUMMARY": False, "OUTPUT_DETAILED": False, "PLOT_CURVES": False, "LOG_ON_ERROR": None,
            "BREAK_ON_ERROR": True,
        })
        dataset = trackeval.datasets.MotChallenge2DBox({
            "GT_FOLDER": str(root / "gt"), "TRACKERS_FOLDER": str(root / "trackers"),
            "TRACKERS_TO_EVAL": [TRACKER], "SEQMAP_FILE": str(root / "seqmap.txt"), "SKIP_SPLIT_FOL": True,
            "PRINT_CONFIG": False, "OUTPUT_FOLDER": str(root / "out"),
        })
        metrics = [trackeval.metrics.HOTA(), trackeval.metrics.CLEAR({"PRINT_CONFIG": False}),
                   trackeval.metrics.Identity({"PRINT_CONFIG": False})]
        res, _ = evaluator.evaluate([dataset], metrics)
    fields = {"HOTA": HOTA_FIELDS, "CLEAR": CLEAR_FIELDS, "Identity": IDENTITY_FIELDS}
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for seq, by_class in res["MotChallenge2DBox"][TRACKER].items():
        r = by_class["pedestrian"]
        out[seq] = {m: {k: np.asarray(r[m][k]).tolist() for k in ks} for m, ks in fields.items()}
    return out


def main() -> int:
    import trackeval  # noqa: F401  (fail early, before anything is written)

    write_sequences(PARITY)
    results = trackeval_results(PARITY)
    REFERENCE.write_text(json.dumps({"trackeval": "1.3.0", "results": results}, indent=1) + "\n")
    print(f"wrote {len(results)} results to {REFERENCE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
