"""The seeded simulator runs behind the golden metric files (shared by the test and the regenerator)."""

from __future__ import annotations

from typing import Any

from rowsight.detect.base import create_detector
from rowsight.eval.detection import evaluate_detections
from rowsight.eval.mot import evaluate_mot
from rowsight.io.mot import tracks_to_mot
from rowsight.sim.topdown import TopDownSimulator, gt_records
from rowsight.track.base import create_tracker

#: (scenario, seed): natural-length runs at the default 810×1080.
RUNS = (("back-and-forth", 0), ("leave-reenter", 1))
TRACKERS = ("fieldmap", "lettucetrack", "sort")
DETECTORS = ("vegetation", "crops")


def compute() -> dict[str, Any]:
    """Detection precision/recall and tracking metrics of every golden run."""
    out: dict[str, Any] = {}
    for scenario, seed in RUNS:
        run = TopDownSimulator().run(scenario, seed=seed)
        gt = gt_records(run)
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
            per = {fr.index + 1: tr.update(per_det["crops"][fr.index + 1],
                                           image=fr.image if name == "fieldmap" else None, t_s=fr.t_s)
                   for fr in frames}
            m = evaluate_mot(gt, tracks_to_mot(per), num_frames=len(frames))
            entry["tracking"][name] = {"hota": round(m.hota, 2), "idf1": round(m.idf1, 2), "idsw": m.idsw,
                                       "duplicates": m.spray.duplicates, "missed": m.spray.missed}
        out[f"{scenario}/seed{seed}"] = entry
    return out
