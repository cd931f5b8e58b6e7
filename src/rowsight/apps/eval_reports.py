"""``--report PATH`` of every ``rowsight eval`` command: the scores an evaluation returned, drawn in one look.

Each ``write_*_report`` takes what its evaluation returned (and the inputs it read, for the plots over time or
space), never recomputes a metric, and writes one self-contained page through
:class:`rowsight.viz.eval_report.EvalReport` (charts from :mod:`rowsight.viz.plots`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from rowsight.core.trajectory import Trajectory
from rowsight.eval.fertilize import FertilizeEval
from rowsight.eval.mot import COMBINED, MotMetrics
from rowsight.eval.nav import FLOORS as NAV_FLOORS
from rowsight.eval.nav import NavMetrics, driven_distance_m
from rowsight.eval.row_estimates import RowEstimateMetrics
from rowsight.eval.spray import (
    SprayEval,
    intervals_from_events,
    read_boom_geometry,
    read_poses_csv,
    read_valve_events_csv,
    valve_events_file,
)
from rowsight.eval.vo import FLOORS as VO_FLOORS
from rowsight.eval.vo import associate, umeyama
from rowsight.eval.weeding import WeedingEval
from rowsight.io.row_table import RowTable
from rowsight.io.strips_scene import CLASS_NAMES
from rowsight.viz.eval_report import EvalReport
from rowsight.viz.plots import (
    bar_chart,
    grouped_bar_chart,
    histogram_chart,
    line_chart,
    stacked_bar_chart,
    timeline_chart,
)

#: Charts as wide as the page.
WIDE_PX = 900
#: Per-item tables longer than this are cut (the JSON output has every row).
MAX_TABLE_ROWS = 300


def _cut(rep: EvalReport, rows: Mapping[str, Any]) -> dict[str, Any]:
    """The first :data:`MAX_TABLE_ROWS` rows, saying so on the page when there are more."""
    if len(rows) > MAX_TABLE_ROWS:
        rep.paragraph(f"The first {MAX_TABLE_ROWS} of {len(rows)} rows (--json writes every one).", small=True)
    return dict(list(rows.items())[:MAX_TABLE_ROWS])


def _nan(v: float | None) -> float:
    return math.nan if v is None else float(v)


def _meets(value: float, op: str, bound: float) -> bool:
    """A floor ``value op bound`` (``<=`` or ``>=``); NaN never meets one."""
    return math.isfinite(value) and (value <= bound if op == "<=" else value >= bound)


# ------------------------------------------------------------------------------------------------- mot
def write_mot_report(path: str | Path, results: Mapping[str, MotMetrics], *, gt: Path, tracks: Path,
                     command: str) -> None:
    """``rowsight eval mot --report``: the headline (the combination when there are several sequences),
    tracking metrics and spray-once counts per sequence."""
    seqs = [k for k in results if k != COMBINED]
    top = results.get(COMBINED, results[seqs[0]])
    s = top.spray
    headline = {"sequences": len(seqs), "HOTA": f"{top.hota:.1f}", "DetA": f"{top.deta:.1f}",
                "AssA": f"{top.assa:.1f}", "MOTA": f"{top.mota:.1f}", "IDF1": f"{top.idf1:.1f}", "IDSW": top.idsw,
                "plants": s.plants, "sprayed once": s.sprayed_once, "sprayed twice+": s.sprayed_multiple,
                "missed": s.missed, "merged ids": s.merged_ids}
    rep = EvalReport(f"rowsight eval mot — {seqs[0] if len(seqs) == 1 else f'{len(seqs)} sequences'}", headline,
                     command=command, intro=f"Tracks {tracks} scored against the ground truth {gt} "
                     "(TrackEval's HOTA, CLEAR and Identity metrics; spray-once counts per ground-truth plant).")
    rep.section("Tracking metrics per sequence", "Higher is better; the summary above is the combination "
                "of all sequences (TrackEval's combine_sequences) when there are several.")
    rep.chart(grouped_bar_chart({k: {"HOTA": m.hota, "DetA": m.deta, "AssA": m.assa, "MOTA": m.mota,
                                     "IDF1": m.idf1} for k, m in results.items()},
                                "HOTA, DetA, AssA, MOTA and IDF1", "%", width=WIDE_PX))
    rep.item_table("sequence", {k: {"HOTA": f"{m.hota:.1f}", "DetA": f"{m.deta:.1f}", "AssA": f"{m.assa:.1f}",
                                    "LocA": f"{m.loca:.1f}", "MOTA": f"{m.mota:.1f}", "MOTP": f"{m.motp:.1f}",
                                    "IDF1": f"{m.idf1:.1f}", "IDSW": m.idsw, "Frag": m.frag,
                                    "gt ids": m.num_gt_ids, "tracker ids": m.num_tracker_ids,
                                    "frames": m.num_frames} for k, m in results.items()})
    rep.section("Spray once", "What each ground-truth plant would get if every tracker id were sprayed once: "
                "exactly once, twice or more (a returning plant given a new id), or never (missed; also the "
                "later plants of a merged id, which the ledger holds as treated).")
    rep.chart(stacked_bar_chart({k: {"sprayed once": m.spray.sprayed_once, "sprayed twice+": m.spray.sprayed_multiple,
                                     "missed": m.spray.missed} for k, m in results.items()},
                                "ground-truth plants by treatment", "plants", width=WIDE_PX))
    rep.chart(grouped_bar_chart({k: {"extra ids": m.spray.duplicates, "merged ids": m.spray.merged_ids}
                                 for k, m in results.items()}, "tracker ids that spray wrongly", "ids",
                                width=WIDE_PX))
    rep.item_table("sequence", {k: {"plants": m.spray.plants, "sprayed once": m.spray.sprayed_once,
                                    "sprayed twice+": m.spray.sprayed_multiple, "extra ids": m.spray.duplicates,
                                    "missed": m.spray.missed, "merged ids": m.spray.merged_ids,
                                    "missed through a merge": m.spray.lost_to_merged_ids}
                                for k, m in results.items()})
    rep.write(path)


# ----------------------------------------------------------------------------------------------- spray
def write_spray_report(path: str | Path, ev: SprayEval, *, gt: Path, events: Path, nozzles: Path | None,
                       command: str) -> None:
    """``rowsight eval spray --report``: coverage per plant, sprays per plant, the valves over time, chemical.

    Args:
        gt: The simulated sequence (its ``poses.csv`` ends the last open interval).
        events: The run's ``valve_events.csv`` (the file scored is the one of ``ev.valve_times``: this or
            ``valve_actual.csv`` beside it).
        nozzles: The boom YAML scored (``None``: ``nozzles.yaml`` beside the events, when there): every nozzle
            gets a lane, idle ones included.
    """
    ratio = ev.chemical_vs_blanket
    headline = {"valve times": ev.valve_times, "crops": ev.crops, "eligible": ev.eligible,
                "coverage ≥ 95 %": f"{ev.covered_95} of {ev.eligible} ({100 * ev.covered_95_fraction:.1f} %)",
                "mean coverage": f"{100 * ev.mean_coverage:.1f} %", "double-sprayed plants": ev.double_sprayed,
                "sprayed in two or more passes": ev.sprayed_in_several_passes,
                "sprays missing every plant": f"{ev.sprays_missing} of {ev.sprays}",
                "chemical": f"{ev.chemical_ml:.1f} ml", "of blanket spraying": f"{100 * ratio:.1f} %"
                if math.isfinite(ratio) else "—", "blanket": f"{ev.blanket_ml:.1f} ml"}
    rep = EvalReport(f"rowsight eval spray — {gt.name}", headline, command=command,
                     intro=f"Valve events {events} scored against the simulated sequence {gt}: each eligible crop "
                     "(the boom passed over it after the camera saw it) should be ≥ 95 % covered, once.")
    rep.verdicts({"coverage ≥ 95 % on 99 % of eligible crops, no double spray, no spray on bare soil":
                  ev.floors_met()})
    eligible = [p for p in ev.plants if p.eligible]
    rep.section("Coverage per plant", f"{len(eligible)} eligible crops; coverage is the sprayed fraction of "
                "each plant's disc.")
    rep.chart(histogram_chart([100 * p.coverage for p in eligible], [0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 95, 100],
                              "eligible crops by sprayed area", "coverage (%)", "crops", width=WIDE_PX))
    sprays: dict[str, float] = {}
    for p in sorted(ev.plants, key=lambda p: p.sprays):
        sprays[str(p.sprays)] = sprays.get(str(p.sprays), 0.0) + 1.0
    rep.chart(bar_chart(sprays, "crops by number of sprays meeting them", "crops"))
    rep.section("Valves", "Open intervals per nozzle over the run (the times scored).")
    poses = read_poses_csv(gt / "poses.csv")
    iv = intervals_from_events(read_valve_events_csv(valve_events_file(events, ev.valve_times)[0]),
                               float(poses.t_s[-1]))
    lanes = {f"nozzle {n}": [(float(a), float(b)) for k, a, b in zip(iv.nozzle, iv.t_open_s, iv.t_close_s,
                                                                     strict=True) if k == n]
             for n in _nozzles(iv.nozzle.tolist(), nozzles or events.with_name("nozzles.yaml"))}
    rep.chart(timeline_chart(lanes, f"valve open intervals ({len(iv)} sprays)", "time (s)", width=WIDE_PX))
    rep.chart(bar_chart({"rowsight": ev.chemical_ml, "blanket": ev.blanket_ml}, "chemical used", "ml"))
    rep.section("Per plant")
    rep.item_table("plant", _cut(rep, {str(p.id): {"eligible": p.eligible, "coverage (%)": 100 * p.coverage,
                                              "sprays": p.sprays, "passes": p.passes,
                                              "passes sprayed": p.passes_sprayed,
                                              "double-sprayed area (%)": 100 * p.double_fraction,
                                              "double sprayed": p.double_sprayed} for p in ev.plants}), digits=1)
    rep.write(path)


def _nozzles(used: list[int], boom_yaml: Path) -> list[int]:
    """Every nozzle of the boom file (when it exists) and every nozzle in the events, in order."""
    boom = read_boom_geometry(boom_yaml).index.tolist() if boom_yaml.is_file() else []
    return sorted(set(used) | set(boom))


# ------------------------------------------------------------------------------------------------- nav
def write_nav_report(path: str | Path, table: Mapping[str, np.ndarray], metrics: NavMetrics, *, run: Path,
                     command: str) -> None:
    """``rowsight eval nav --report``: offset and heading along the driven distance (true and estimated),
    interventions marked, the clearance to the stalks and the driven path."""
    m = metrics
    headline = {"distance": f"{m.distance_m:.1f} m", "lateral RMSE": f"{m.lateral_rmse_m * 100:.1f} cm",
                "heading RMSE": f"{m.heading_rmse_deg:.2f} deg", "interventions": m.interventions,
                "distance per intervention": f"{m.distance_per_intervention_m:.1f} m",
                "estimated offset RMSE": f"{m.est_lateral_rmse_m * 100:.1f} cm",
                "estimated heading RMSE": f"{m.est_heading_rmse_deg:.2f} deg",
                "estimate coverage": f"{100 * m.est_coverage:.1f} %", "steps": m.steps,
                "duration": f"{m.duration_s:.1f} s"}
    rep = EvalReport(f"rowsight eval nav — {run.name}", headline, command=command,
                     intro=f"The closed-loop run {run}: true offset and heading from the simulator, the "
                     "navigator's fused estimate, and the supervisor's interventions (red dashed lines).")
    rep.verdicts({f"{k} {op} {bound:g}": _meets(_nan(getattr(m, k)), op, bound)
                  for k, (op, bound) in NAV_FLOORS.items()})
    s = driven_distance_m(table["x_m"], table["y_m"], table["intervention"]).tolist()
    marks = [s[i] for i in np.flatnonzero(table["intervention"] > 0)]
    rep.section("Along the row")
    rep.chart(line_chart({"true offset": (s, (100 * table["true_offset_m"]).tolist()),
                          "estimated": (s, (100 * table["est_offset_m"]).tolist())},
                         "lateral offset from the centre line", "driven distance (m)", "cm", width=WIDE_PX,
                         vlines=marks))
    rep.chart(line_chart({"true heading": (s, np.degrees(table["true_heading_rad"]).tolist()),
                          "estimated": (s, np.degrees(table["est_heading_rad"]).tolist())},
                         "heading relative to the rows", "driven distance (m)", "deg", width=WIDE_PX, vlines=marks))
    if np.isfinite(table["clearance_m"]).any():
        rep.chart(line_chart({"clearance": (s, (100 * table["clearance_m"]).tolist())},
                             "clearance to the nearest stalk", "driven distance (m)", "cm", width=WIDE_PX,
                             vlines=marks))
    rep.chart(line_chart({"path": (table["x_m"].tolist(), table["y_m"].tolist())}, "driven path (field frame)",
                         "x (m)", "y (m)", width=WIDE_PX))
    rep.section("All metrics")
    rep.item_table("metric", {k: {"value": v} for k, v in m.as_dict().items()}, digits=4)
    rep.write(path)


# -------------------------------------------------------------------------------------------------- vo
def write_vo_report(path: str | Path, est: Trajectory, gt: Trajectory, metrics: Mapping[str, Any], *,
                    est_path: Path, gt_path: Path, command: str) -> None:
    """``rowsight eval vo --report``: the estimate SE(3)-aligned on the truth (top view) and its position
    error along the ground-truth distance."""
    m = metrics
    headline = {"matched poses": m["matched"], "distance": f"{m['distance_m']:.2f} m",
                "ATE": f"{m['ate_m']:.4g} m ({m['ate_pct']:.3g} %)", "scale error": f"{m['scale_error']:.4g}",
                "RPE translation": f"{m['rpe_trans_pct']:.4g} %",
                "RPE rotation": f"{m['rpe_rot_deg_per_m']:.4g} deg/m",
                "drift per 10 m": f"{m['drift_m_per_10m']:.4g} m", "final drift": f"{m['final_drift_pct']:.4g} %"}
    rep = EvalReport(f"rowsight eval vo — {est_path.name}", headline, command=command,
                     intro=f"The estimate {est_path} against the ground truth {gt_path}, poses matched by time.")
    rep.verdicts({f"ATE ≤ {VO_FLOORS['ate_pct']:g} % of distance": m["ate_pct"] <= VO_FLOORS["ate_pct"],
                  f"scale error ≤ {VO_FLOORS['scale_error']:g}": m["scale_error"] <= VO_FLOORS["scale_error"]})
    i_e, i_g = associate(est, gt)
    pe, pg = est.xyz_m[i_e], gt.xyz_m[i_g]
    R, t, _ = umeyama(pe, pg, with_scale=False)
    aligned = pe @ R.T + t
    dist = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pg, axis=0), axis=1))]).tolist()
    rep.section("Trajectory", "Top view; the estimate rotated and shifted onto the truth (SE(3), as for the ATE).")
    rep.chart(line_chart({"ground truth": (pg[:, 0].tolist(), pg[:, 1].tolist()),
                          "estimate (aligned)": (aligned[:, 0].tolist(), aligned[:, 1].tolist())},
                         "trajectory (top view)", "x (m)", "y (m)", width=WIDE_PX, height=360))
    rep.chart(line_chart({"position error": (dist, np.linalg.norm(aligned - pg, axis=1).tolist())},
                         "position error after alignment", "ground-truth distance (m)", "m", width=WIDE_PX))
    rep.section("All metrics")
    rep.item_table("metric", {k: {"value": v} for k, v in m.items()}, digits=4)
    rep.write(path)


# ------------------------------------------------------------------------------------------------ rows
def write_row_table_report(path: str | Path, pred: RowTable, truth: RowTable, metrics: RowEstimateMetrics, *,
                           pred_path: Path, gt: Path, command: str) -> None:
    """``rowsight eval rows --kind sequence --report``: estimated and true heading and offset over the frames."""
    m = metrics
    headline = {"heading RMSE": f"{m.heading_rmse_deg:.2f}°", "heading p95": f"{m.heading_p95_deg:.2f}°",
                "offset RMSE": f"{100 * m.offset_rmse_m:.1f} cm", "offset p95": f"{100 * m.offset_p95_m:.1f} cm",
                "scored frames": f"{m.scored} of {m.in_row} in-row frames", "lost": f"{100 * m.lost_fraction:.1f} %",
                "rows claimed in the headland": m.false_rows}
    rep = EvalReport(f"rowsight eval rows — {pred_path.name}", headline, command=command,
                     intro=f"The row table {pred_path} against the sequence's truth {gt}.")
    common, ip, it = np.intersect1d(pred.frame, truth.frame, return_indices=True)
    frames = common.tolist()
    shown = np.where(pred.row_lost[ip], np.nan, 1.0)
    rep.section("Over the frames", "Estimates called lost are left out of the lines.")
    rep.chart(line_chart({"truth": (frames, np.degrees(truth.heading_rad[it]).tolist()),
                          "estimate": (frames, (np.degrees(pred.heading_rad[ip]) * shown).tolist())},
                         "heading relative to the rows", "frame", "deg", width=WIDE_PX))
    rep.chart(line_chart({"truth": (frames, (100 * truth.offset_m[it]).tolist()),
                          "estimate": (frames, (100 * pred.offset_m[ip] * shown).tolist())},
                         "lateral offset", "frame", "cm", width=WIDE_PX))
    if np.isfinite(pred.confidence[ip]).any():
        rep.chart(line_chart({"confidence": (frames, pred.confidence[ip].tolist())}, "the detector's confidence",
                             "frame", "", width=WIDE_PX))
    rep.section("All metrics")
    rep.item_table("metric", {k: {"value": v} for k, v in m.as_dict().items()}, digits=4)
    rep.write(path)


def write_rows_dataset_report(path: str | Path, result: Mapping[str, Any], *, pred_path: Path, gt: Path,
                              command: str) -> None:
    """``rowsight eval rows --kind crbd|crdld --report``: the summary, the per-image scores' histogram and table."""
    headline = {k: v for k, v in result.items() if not isinstance(v, list | dict)}
    rep = EvalReport(f"rowsight eval rows --kind {result.get('kind', '')} — {gt.name}", headline, command=command,
                     intro=f"The rows {pred_path} scored on {gt}.")
    per = result.get("per_image", {})
    if result.get("kind") == "crbd":
        scores = {"CRDA": [float(v) for v in per.values()]}
        rep.item_table("statistic", {k: {"all images": v, "predicted images": result["crda_predicted"].get(k)}
                                     for k, v in result["crda"].items()})
    else:
        keys = ("iou", "recall")
        scores = {k: [float(d[k]) for d in per.values()] for k in keys}
        rep.item_table("statistic", {s: {k: result[k].get(s) for k in (*keys, "angle_err_deg",
                                                                       "central_angle_err_deg")}
                                     for s in result["iou"]})
    rep.section("Per image")
    for name, vals in scores.items():
        rep.chart(histogram_chart(vals, np.linspace(0.0, 1.0, 11).tolist(), f"images by {name}", name, "images",
                                  width=WIDE_PX))
    rows = {k: (v if isinstance(v, dict) else {"CRDA": v}) for k, v in per.items()}
    rep.item_table("image", _cut(rep, rows))
    rep.write(path)


# ---------------------------------------------------------------------------------------- fertilize
def write_fertilize_report(path: str | Path, ev: FertilizeEval, *, gt: Path, run: Path, command: str) -> None:
    """``rowsight eval fertilize --report``: characterisation errors, the class confusion, fertilizer."""
    headline = {"class accuracy": f"{ev.class_accuracy:.3f}", "plant views": ev.plant_views,
                "recall": f"{ev.recall:.3f}", "precision": f"{ev.precision:.3f}", "e_R": f"{ev.e_R_pct:.2f} %",
                "e_X": f"{ev.e_X_pct:.2f} %", "e_Y": f"{ev.e_Y_pct:.2f} %",
                "ms per frame": f"{ev.ms_per_frame:.1f}",
                "fertilizer": f"{ev.applied_ml:.0f} ml applied of {ev.needed_ml:.0f} ml needed",
                "needing plants treated": f"{ev.plants_needing_treated} of {ev.plants_needing}",
                "treated without need": ev.plants_treated_not_needing, "treated twice": ev.treated_twice}
    rep = EvalReport(f"rowsight eval fertilize — {run.name}", headline, command=command,
                     intro=f"The run {run} scored against the scene's ground truth {gt} (paper 001, eq. 2).")
    rep.verdicts(ev.floors)
    rep.section("Characterisation")
    rep.chart(bar_chart({"e_R": ev.e_R_pct, "e_R p90": ev.e_R_pct_p90, "e_X": ev.e_X_pct, "e_Y": ev.e_Y_pct},
                        "radius and centre errors (paper eq. 2)", "%"))
    rep.chart(bar_chart({"e_R": ev.e_R_mm, "e_X": ev.e_X_mm, "e_Y": ev.e_Y_mm}, "the same errors in millimetres",
                        "mm"))
    rep.paragraph("Class confusion over the plant views (rows: true class; columns: assigned class, or missed).",
                  small=True)
    rep.table(["true \\ assigned", *CLASS_NAMES, "missed"],
              [[CLASS_NAMES[i], *row] for i, row in enumerate(ev.confusion)])
    rep.section("Fertilizer")
    rep.chart(grouped_bar_chart({"fertilizer": {"needed": ev.needed_ml, "applied": ev.applied_ml}},
                                "fertilizer needed and applied", "ml"))
    rep.chart(bar_chart({"needing": float(ev.plants_needing), "needing, treated": float(ev.plants_needing_treated),
                         "treated, no need": float(ev.plants_treated_not_needing),
                         "treated twice": float(ev.treated_twice)}, "plants", "plants"))
    rep.section("All metrics")
    rep.item_table("metric", {k: {"value": v} for k, v in ev.to_dict().items() if not isinstance(v, list | dict)},
                   digits=4)
    rep.write(path)


# ------------------------------------------------------------------------------------------ weeding
def write_weeding_report(path: str | Path, ev: WeedingEval, *, gt: Path, run: Path, command: str) -> None:
    """``rowsight eval weeding --report``: detection, identification and picking rates, crop damage."""
    headline = {"plants detected": f"{ev.plants_detected_pct:.1f} %",
                "crops identified": f"{ev.crops_identified_pct:.1f} %",
                "weeds identified": f"{ev.weeds_identified_pct:.1f} %",
                "weed over-estimation": f"{ev.weed_overestimation_pct:+.1f} %",
                "weeds picked": f"{ev.weeds_picked} of {ev.weeds} ({ev.weeds_picked_pct:.1f} %)",
                "crops damaged": f"{ev.crops_damaged} of {ev.crops} ({ev.crops_damaged_pct:.1f} %)",
                "weeds per minute": f"{ev.weeds_per_min:.1f}", "cycle": f"{ev.cycle_s:.1f} s"}
    rep = EvalReport(f"rowsight eval weeding — {run.name}", headline, command=command,
                     intro=f"The run {run} scored against the scene's ground truth {gt} (paper 002).")
    rep.verdicts(ev.floors)
    rep.section("Perception and picking")
    rep.chart(bar_chart({"detected": ev.plants_detected_pct, "crops identified": ev.crops_identified_pct,
                         "weeds identified": ev.weeds_identified_pct, "weeds picked": ev.weeds_picked_pct,
                         "picked of reachable": ev.weeds_picked_reachable_pct, "crops damaged": ev.crops_damaged_pct},
                        "rates", "%", width=WIDE_PX))
    rep.chart(bar_chart({"weeds": float(ev.weeds), "reachable": float(ev.weeds_reachable),
                         "weed detections": float(ev.weed_detections), "picked": float(ev.weeds_picked),
                         "grasps": float(ev.grasps), "empty grasps": float(ev.grasps_empty), "crops": float(ev.crops),
                         "crops damaged": float(ev.crops_damaged)}, "counts", "plants", width=WIDE_PX))
    rep.table(["damaged crops", "missed weeds"], [[", ".join(map(str, ev.damaged_crop_ids)) or "—",
                                                   ", ".join(map(str, ev.missed_weed_ids)) or "—"]])
    rep.section("All metrics")
    rep.item_table("metric", {k: {"value": v} for k, v in ev.as_dict().items()
                              if not isinstance(v, list | dict | tuple)}, digits=4)
    rep.write(path)
