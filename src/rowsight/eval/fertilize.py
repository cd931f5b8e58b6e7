"""Scores of a fertilizing run against a simulated strips scene's ground truth (``rowsight eval fertilize``).

**Characterisation (paper 001, eq. 2).** In every frame the run's plants (``plants.csv``) are matched to the
ground-truth plants *completely in view* (their pixels in ``gt/instances`` clear of the image border) by
Hungarian matching on the centre distance in the arm frame, gated at half the true radius (at least 3 cm).

* ``class_accuracy``: plant views given the right one of the four classes, over **all** complete views
  (a missed plant counts as wrong; ``class_accuracy_matched`` divides by the matched ones only).
* ``e_R_pct``, ``e_X_pct``, ``e_Y_pct``: eq. 2, ``|R₁ − R₂| / R₁`` (and the same for X, Y in the arm
  frame), **pooled over the matched views**: ``100 · Σ|R₁ − R₂| / Σ R₁``. Eq. 2 read per plant divides by
  the plant's own X or Y, which is ill-conditioned for a plant near the arm's axes (a plant at Y = 1 mm
  would turn a 1 mm error into 100 %); the pooled reading keeps the paper's relative error and stays
  finite. The per-plant reading is reported beside it for R (``e_R_pct_p90``), and absolute errors in
  millimetres for all three.
* ``radius_sd_coverage``: fraction of views whose radius error is within twice the run's own 1-sigma
  (``radius_sd_m``): the stated uncertainty is honest when this is near 0.95.

**Speed.** ``ms_per_frame``: the run's own per-frame characterisation time (median; ``p90`` and the whole
CLI wall time per frame beside it), from ``run.json``.

**Fertilizer.** The plants that needed fertilizer (``needs_fertilizer`` in the ground truth) and were in
the arm's reach at some stop (the nozzle circle's farthest point, at the true radius and height plus the run's
clearances, within ``reach_m`` of the arm's reach centre, from ``run.json``: necessary, not sufficient — joint
limits and the arm's speed near its base axis can still exclude a plant); the dose
they needed by the run's own dose law (``dose_ml_per_m2 · π R²`` with the *true* R); the dose applied
(``treatments.csv``, status ``sprayed``, matched to the true plant whose canopy holds the treated
position). ``treated_twice`` must be 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.assignment import Assignment, assign
from rowsight.io.fertilize_run import FertilizeRunRecord
from rowsight.io.strips_scene import CLASS_NAMES, StripsScene

#: Floors in simulation (issue 11).
FLOORS: dict[str, tuple[str, float]] = {
    "class_accuracy": (">=", 0.95), "e_R_pct": ("<", 1.5), "e_X_pct": ("<", 1.5), "e_Y_pct": ("<", 1.5),
    "ms_per_frame": ("<", 50.0),
}
MIN_GATE_M = 0.03


@dataclass
class FertilizeEval:
    """The scores (module docs); ``floors`` says which floor each one meets."""

    frames: int
    plant_views: int
    matched_views: int
    false_positive_views: int
    recall: float
    precision: float
    class_accuracy: float
    class_accuracy_matched: float
    confusion: list[list[int]]
    e_R_pct: float
    e_X_pct: float
    e_Y_pct: float
    e_R_pct_p90: float
    e_R_mm: float
    e_X_mm: float
    e_Y_mm: float
    radius_sd_coverage: float
    ms_per_frame: float
    ms_per_frame_p90: float
    cli_ms_per_frame: float
    plants_needing: int
    plants_needing_treated: int
    plants_treated_not_needing: int
    treated_twice: int
    needed_ml: float
    applied_ml: float
    applied_vs_needed_pct: float
    dose_error_pct: float
    floors: dict[str, bool] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}


def _meets(value: float, op: str, bound: float) -> bool:
    return bool(math.isfinite(value) and (value >= bound if op == ">=" else value < bound))


def complete_views(scene: StripsScene, index: int) -> set[int]:
    """Ids of the plants whose pixels are in frame *index* and clear of the image border."""
    instances, _ = scene.gt_labels(index)
    present = set(np.unique(instances).tolist()) - {0}
    border = np.concatenate([instances[0], instances[-1], instances[:, 0], instances[:, -1]])
    return present - set(np.unique(border).tolist())


def match_views(true_xy: NDArray[np.float64], true_radius_m: NDArray[np.float64], est_xy: NDArray[np.float64]
                ) -> Assignment:
    """One-to-one matches of the true plants of a view to the estimated ones, by centre distance.

    Args:
        true_xy: ``(N, 2)`` true centres, metres (any frame: the same one as *est_xy*).
        true_radius_m: ``(N,)`` true radii: a plant matches an estimate within ``max(R / 2, MIN_GATE_M)``.
        est_xy: ``(M, 2)`` estimated centres, metres.
    """
    t = np.asarray(true_xy, dtype=np.float64).reshape(-1, 2)
    e = np.asarray(est_xy, dtype=np.float64).reshape(-1, 2)
    gate = np.maximum(0.5 * np.asarray(true_radius_m, dtype=np.float64).reshape(-1), MIN_GATE_M)
    d = np.linalg.norm(t[:, None] - e[None], axis=2) if len(e) else np.zeros((len(t), 0))
    return assign(np.where(d <= gate[:, None], d / gate[:, None], np.inf), 1.0)


def _pct(num: float, den: float) -> float:
    return 100.0 * num / den if den > 0 else math.nan


def _characterisation(scene: StripsScene, run: FertilizeRunRecord) -> dict[str, Any]:
    gt = {p.id: p for p in scene.gt_plants}
    by_frame: dict[int, list[Any]] = {}
    for o in run.observations:
        by_frame.setdefault(o.frame, []).append(o)
    T_arm_robot = scene.T_robot_arm.inverse()
    names = list(CLASS_NAMES)
    confusion = np.zeros((len(names), len(names) + 1), dtype=np.int64)  # last column: missed
    dR, dX, dY, R1, X1, Y1, rel_R, covered = [], [], [], [], [], [], [], []
    views = matched = fps = 0
    for k, fr in enumerate(scene.frames):
        ids = sorted(i for i in complete_views(scene, k) if i in gt and gt[i].plant_class in names)
        T_robot_field = fr.T_field_robot.inverse()
        c_field = np.array([gt[i].centre_xy_field_m for i in ids]).reshape(-1, 2)
        c_robot = np.column_stack([T_robot_field.apply(c_field).reshape(-1, 2), np.zeros(len(ids))])
        true_xy = T_arm_robot.apply(c_robot).reshape(-1, 3)[:, :2]
        obs = [o for o in by_frame.get(fr.index, []) if o.complete]
        est_xy = np.array([o.xyz_arm_m[:2] for o in obs]).reshape(-1, 2)
        views += len(ids)
        if not ids:
            fps += len(obs)
            continue
        res = match_views(true_xy, np.array([gt[i].radius_m for i in ids]), est_xy)
        fps += len(res.unmatched_cols)
        for a in res.unmatched_rows:
            confusion[names.index(gt[ids[a]].plant_class), -1] += 1
        for a, b in res.matches:
            p, o = gt[ids[a]], obs[b]
            matched += 1
            col = names.index(o.cls) if o.cls in names else len(names)
            confusion[names.index(p.plant_class), col] += 1
            dR.append(abs(o.radius_m - p.radius_m))
            R1.append(p.radius_m)
            rel_R.append(abs(o.radius_m - p.radius_m) / p.radius_m)
            dX.append(abs(est_xy[b, 0] - true_xy[a, 0]))
            dY.append(abs(est_xy[b, 1] - true_xy[a, 1]))
            X1.append(abs(true_xy[a, 0]))
            Y1.append(abs(true_xy[a, 1]))
            covered.append(abs(o.radius_m - p.radius_m) <= 2 * o.radius_sd_m)
    correct = int(np.trace(confusion[:, : len(names)]))
    return {
        "frames": len(scene.frames), "plant_views": views, "matched_views": matched, "false_positive_views": fps,
        "recall": matched / views if views else math.nan,
        "precision": matched / (matched + fps) if matched + fps else math.nan,
        "class_accuracy": correct / views if views else math.nan,
        "class_accuracy_matched": correct / matched if matched else math.nan,
        "confusion": confusion.tolist(),
        "e_R_pct": _pct(sum(dR), sum(R1)), "e_X_pct": _pct(sum(dX), sum(X1)), "e_Y_pct": _pct(sum(dY), sum(Y1)),
        "e_R_pct_p90": 100 * float(np.percentile(rel_R, 90)) if rel_R else math.nan,
        "e_R_mm": 1000 * float(np.mean(dR)) if dR else math.nan,
        "e_X_mm": 1000 * float(np.mean(dX)) if dX else math.nan,
        "e_Y_mm": 1000 * float(np.mean(dY)) if dY else math.nan,
        "radius_sd_coverage": float(np.mean(covered)) if covered else math.nan,
    }


def _fertilizer(scene: StripsScene, run: FertilizeRunRecord) -> dict[str, Any]:
    s: Mapping[str, Any] = run.summary
    dose_per_m2 = float(s.get("dose_ml_per_m2", math.nan))
    reach = float(s.get("reach_m", math.inf))
    rc = np.asarray(s.get("reach_centre_arm_m", [0.0, 0.0, 0.0]), dtype=np.float64).reshape(3)
    out_m, up_m = float(s.get("radial_clearance_m", 0.0)), float(s.get("vertical_clearance_m", 0.0))
    plants = [p for p in scene.gt_plants if p.plant_class in CLASS_NAMES]
    centres = np.array([p.centre_xy_field_m for p in plants]).reshape(-1, 2)
    radii = np.array([p.radius_m for p in plants])
    heights = np.array([p.height_m for p in plants])
    T_arm_robot = scene.T_robot_arm.inverse()
    in_reach = np.zeros(len(plants), dtype=bool)
    for fr in scene.frames:  # the nozzle circle's farthest point within the arm's reach sphere at some stop
        c_robot = fr.T_field_robot.inverse().apply(centres).reshape(-1, 2)
        c_arm = T_arm_robot.apply(np.column_stack([c_robot, np.zeros(len(plants))])).reshape(-1, 3)
        far_h = np.linalg.norm(c_arm[:, :2] - rc[:2], axis=1) + radii + out_m
        dz = c_arm[:, 2] + heights + up_m - rc[2]
        in_reach |= np.hypot(far_h, dz) <= reach
    applied = np.zeros(len(plants))
    times = np.zeros(len(plants), dtype=np.int64)
    for t in run.treatments:
        if t.status != "sprayed" or not len(plants):
            continue
        d = np.linalg.norm(centres - np.asarray(t.xy_field_m), axis=1)
        j = int(np.argmin(d))
        if d[j] <= radii[j]:
            applied[j] += t.dose_ml
            times[j] += 1
    needs = np.array([bool(p.needs_fertilizer) for p in plants]) & in_reach
    lo, hi = float(s.get("min_dose_ml", 0.0)), float(s.get("max_dose_ml", math.inf))
    needed = np.where(needs, np.clip(dose_per_m2 * np.pi * radii**2, lo, hi), 0.0)
    treated = times > 0
    both = needs & treated
    return {
        "plants_needing": int(needs.sum()), "plants_needing_treated": int(both.sum()),
        "plants_treated_not_needing": int((treated & ~needs).sum()), "treated_twice": int((times > 1).sum()),
        "needed_ml": float(needed.sum()), "applied_ml": float(applied.sum()),
        "applied_vs_needed_pct": _pct(float(applied.sum()), float(needed.sum())),
        "dose_error_pct": _pct(float(np.abs(applied[both] - needed[both]).sum()), float(needed[both].sum())),
    }


def evaluate_fertilize(scene: StripsScene, run: FertilizeRunRecord) -> FertilizeEval:
    """Score *run* against *scene*'s ground truth (module docs)."""
    timing = run.summary.get("timing", {}) if isinstance(run.summary.get("timing"), dict) else {}
    vals: dict[str, Any] = {**_characterisation(scene, run), **_fertilizer(scene, run)}
    vals["ms_per_frame"] = float(timing.get("characterize_ms_median", math.nan))
    vals["ms_per_frame_p90"] = float(timing.get("characterize_ms_p90", math.nan))
    vals["cli_ms_per_frame"] = float(timing.get("wall_ms_per_frame", math.nan))
    ev = FertilizeEval(**vals)
    ev.floors = {k: _meets(float(getattr(ev, k)), op, b) for k, (op, b) in FLOORS.items()}
    return ev
