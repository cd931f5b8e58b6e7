"""The seeded simulator runs behind the golden metric file (shared by the test and the regenerator).

``compute()`` gives the whole file's content; ``compute_run`` one entry. Each entry holds the run's frame
count, detection scores of every detector in ``DETECTORS`` and, for every tracker in ``TRACKERS`` fed
with the ``TRACK_INPUT`` detector's detections, its tracking scores and spray-once counts. The metric
names of each section are ``DETECTION_METRICS`` and ``TRACKING_METRICS``; the test checks the JSON has
exactly these runs, detectors, trackers and metrics.
"""

from __future__ import annotations

from typing import Any

from rowsight.detect.base import create_detector
from rowsight.eval.detection import evaluate_detections
from rowsight.eval.mot import evaluate_mot
from rowsight.io.mot import tracks_to_mot
from rowsight.sim.registry import SIMULATORS
from rowsight.sim.topdown import gt_records, random_look
from rowsight.track.base import create_tracker

#: (scenario, seed, look seed): natural-length runs at the default 810×1080 look (``None``), and runs of
#: randomised looks (:func:`rowsight.sim.topdown.random_look`, capped at ``LOOK_FRAMES`` frames).
RUNS = (("back-and-forth", 0, None), ("leave-reenter", 1, None), ("stop-and-go", 2, 32), ("back-and-forth", 3, 52))
LOOK_FRAMES = 240
#: Tracks are scored against MOTChallenge-style ground truth: plants less visible than this are left out.
MOT_VISIBILITY = 0.3
TRACKERS = ("fieldmap", "lettucetrack", "sort")
DETECTORS = ("vegetation", "crops")
#: The detector whose detections every tracker gets.
TRACK_INPUT = "crops"

DETECTION_METRICS = ("precision", "recall", "mean_iou")
#: Scores (hota, idf1, percent) and counts (identity switches; spray-once: plants with a second id,
#: plants with no id, ids covering several plants).
TRACKING_METRICS = ("hota", "idf1", "idsw", "duplicates", "missed", "merged_ids")


def run_key(scenario: str, seed: int, look: int | None = None) -> str:
    """The JSON key of a run, e.g. ``"back-and-forth/seed0"`` or ``"stop-and-go/seed2/look32"``."""
    return f"{scenario}/seed{seed}" + ("" if look is None else f"/look{look}")


#: JSON key → (scenario, seed, look), in ``RUNS`` order.
RUN_KEYS = {run_key(*r): r for r in RUNS}


def compute_run(scenario: str, seed: int, look: int | None = None) -> dict[str, Any]:
    """Detection and tracking metrics of one seeded run (one golden entry): detection against every crop in
    view, tracking against the MOTChallenge-style ground truth (crops at least 30 % visible)."""
    if look is None:
        run = SIMULATORS.build("topdown").run(scenario, seed=seed)
    else:
        run = SIMULATORS.build("topdown", random_look(look)).run(scenario, seed=seed, frames=LOOK_FRAMES)
    gt = gt_records(run)
    gt_mot = gt_records(run, MOT_VISIBILITY)
    frames = [sf.frame for sf in run]
    entry: dict[str, Any] = {"frames": len(frames), "detection": {}, "tracking": {}}
    per_det = {}
    for name in DETECTORS:
        det = create_detector(name, **({"camera": run.camera} if name == "crops" else {}))
        per_det[name] = {fr.index + 1: det.detect(fr) for fr in frames}
        m = evaluate_detections(gt, per_det[name])
        entry["detection"][name] = {"precision": round(m.precision, 4), "recall": round(m.recall, 4),
                                    "mean_iou": round(m.mean_iou, 4)}
    for name in TRACKERS:
        tr = create_tracker(name, camera=run.camera)
        per = {fr.index + 1: tr.update(per_det[TRACK_INPUT][fr.index + 1],
                                       image=fr.image if name == "fieldmap" else None, t_s=fr.t_s)
               for fr in frames}
        m = evaluate_mot(gt_mot, tracks_to_mot(per), num_frames=len(frames))
        entry["tracking"][name] = {"hota": round(m.hota, 2), "idf1": round(m.idf1, 2), "idsw": m.idsw,
                                   "duplicates": m.spray.duplicates, "missed": m.spray.missed,
                                   "merged_ids": m.spray.merged_ids}
    return entry


def compute() -> dict[str, Any]:
    """Every golden entry, keyed by :func:`run_key`."""
    return {key: compute_run(*r) for key, r in RUN_KEYS.items()}
