"""Spray evaluation of simulator runs: coverage, double sprays, misses and chemical use.

Inputs (one run's folder): the simulator's ``poses.csv`` (``frame,t_s,x_field_m,y_field_m,yaw_rad``: true
``T_field_robot`` per frame; further columns ignored) and ``plants.csv``
(``id,kind,x_field_m,y_field_m,radius_m,stage``, kind ``crop``/``weed``), the spray app's
``valve_events.csv`` (``t_s,frame,nozzle,plant_id,action``: ``t_s`` is when the spray starts or stops on
the ground, action ``open``/``close``) and a copy of the boom YAML (``nozzles.yaml``). A run whose valves
reported when they really switched (the simulated driver with latency and jitter) also has
``valve_actual.csv`` with the same columns; scoring it instead of the intended times shows what the valves'
timing did to coverage (:func:`valve_events_file`).

Definitions
    * **Open interval**: one ``open`` of a nozzle up to its next ``close``. Repeated opens (or closes) are
      ignored; an interval still open at the end closes at the last pose.
    * **Swept footprint**: the union of the nozzle's ground rectangle over the interval along the *true*
      trajectory (poses interpolated linearly in time; the rectangle sampled at least every quarter of its
      shorter side, always at both ends, so the union is exact up to slivers of that step's rotation).
    * **Coverage** of a plant: fraction of its disc (``radius_m`` around its position; rasterised on
      ``cell_m`` cells, at most 2 mm) inside the union of all swept footprints. Per plant also
      ``sprays`` (open intervals whose swept footprint touches the disc).
    * **Pass** over a plant: a maximal time span during which the plant's disc is within reach of the boom
      (within one sampling step of the bounding box of all footprints, robot frame) along the true
      trajectory while the boom sweeps it in one direction: the plant's robot-frame ``x`` keeps moving the
      same way (a retreat of more than ``reversal_m`` from its furthest point is a reversal). A reversal
      starts a new pass at the turning point; so does leaving reach and coming back. A stop does not end a
      pass. An open interval spanning several passes is cut at their boundaries: each piece belongs to
      its pass.
    * **Application**: what one pass lays on a plant. Within a pass the strips of *different* nozzles are
      one application (adjacent nozzles on their seam stay one application even where their swept strips
      overlap when the robot turns); a nozzle that closes and reopens within the pass applies again where
      its pulses cover the same ground. A second pass is a second application, even when a nozzle stayed
      open between the passes. Per disc cell: ``layers = Σ_passes max_nozzles (pieces of that nozzle in
      that pass covering the cell)``.
    * **Double-sprayed** area: cells with two or more layers; the plant is *double sprayed* when that
      exceeds ``double_tolerance`` (2 %) of its area. Per plant ``passes`` counts the passes over it and
      ``passes_sprayed`` those in which spray touched the disc (``sprayed_in_several_passes``: crops with
      two or more, whatever the area).
    * **Eligible** plants (crops only): those the boom *could* have covered completely after the plant was
      first seen: the union of every nozzle's footprint over the trajectory after ``t_seen + min_lead_s``
      covers at least ``eligible_coverage`` (99 %) of the disc. ``t_seen`` is the first pose whose camera
      footprint (``camera_footprint_m``, robot frame) contains the plant's centre, or the first pose when no
      footprint is given. A plant that the boom never passes completely (the robot stopped over it and
      reversed, or reversed before reaching it) cannot be sprayed and is not held against the planner.
    * **Miss**: an open interval whose swept footprint meets no plant disc at all (crop or weed);
      ``sprays_on_weeds_only`` counts those meeting weeds but no crop.
    * **Chemical**: open nozzle-seconds × ``flow_ml_per_s``. **Blanket**: every nozzle open whenever the
      robot moves (true speed above ``moving_speed_mps``). The **every-detection baseline**
      (:func:`baseline_intervals_every_detection`) opens a nozzle whenever any earlier detection's disc is
      under it, on every pass (no tracking, no memory of what was treated), with ideal timing along the
      true trajectory; the spray planner's ``treat_once=False`` mode gives the same behaviour in the app.

Floors the spray app aims for on back-and-forth and stop-and-go runs (:meth:`SprayEval.floors_met`):
coverage ≥ 95 % for ≥ 99 % of the eligible crops, no double spray, no spray missing every plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.eval.spray_baseline import (  # re-exported: the no-memory baseline
    FieldDetections,
    baseline_events_every_detection,
    baseline_intervals_every_detection,
    detections_in_view,
    events_from_intervals,
)
from rowsight.eval.spray_geometry import (
    _boom_box,
    _covered,
    _disc_cells,
    _footprint_meets_discs,
    _layers,
    _near_spans,
    _passes,
    _sample_times,
    _seen_times,
)
from rowsight.eval.spray_inputs import (  # re-exported: the evaluation's public inputs
    ACTUAL_EVENTS_FILE,
    EVENTS_HEADER,
    VALVE_TIMES,
    BoomGeometry,
    BoomLike,
    PlantDiscs,
    PoseTrack,
    ValveEventRow,
    ValveIntervals,
    intervals_from_events,
    read_boom_geometry,
    read_plants_csv,
    read_poses_csv,
    read_valve_events_csv,
    valve_events_file,
    write_valve_events_csv,
)

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


# ------------------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class PlantSprayResult:
    """One plant's outcome (see the module docs for the definitions)."""

    id: int
    kind: str
    coverage: float
    sprays: int
    double_fraction: float
    double_sprayed: bool
    eligible: bool
    passes: int = 0
    passes_sprayed: int = 0


@dataclass(frozen=True)
class SprayEval:
    """The spray evaluation of one run.

    Attributes:
        crops: Crop plants in the run.
        eligible: Crops the boom could have covered after seeing them.
        covered_95: Eligible crops with coverage ≥ 95 %.
        covered_95_fraction: ``covered_95 / eligible`` (1.0 with no eligible crop).
        mean_coverage: Mean coverage of the eligible crops (0–1).
        double_sprayed: Crops (eligible or not) with a double-sprayed area above the tolerance.
        sprayed_in_several_passes: Crops that spray touched in two or more passes (any area).
        sprays: Open intervals in the run.
        sprays_missing: Open intervals meeting no plant disc at all (those cut short by the end of the
            recording are counted apart, in ``sprays_cut_at_end``).
        sprays_on_weeds_only: Open intervals meeting weeds but no crop.
        sprays_cut_at_end: Open intervals still open at the last pose that met no plant before it.
        open_nozzle_s: Sum of the open intervals' lengths, nozzle-seconds.
        chemical_ml: ``open_nozzle_s × flow``, millilitres.
        blanket_nozzle_s: Every nozzle open whenever the robot moves, nozzle-seconds.
        blanket_ml: Chemical of blanket spraying, millilitres.
        plants: Per-crop results.
        valve_times: Which valve times were scored: ``"intended"`` (the planner's ground times,
            ``valve_events.csv``) or ``"actual"`` (when the valves really switched, ``valve_actual.csv``).
    """

    crops: int
    eligible: int
    covered_95: int
    covered_95_fraction: float
    mean_coverage: float
    double_sprayed: int
    sprays: int
    sprays_missing: int
    sprays_on_weeds_only: int
    sprays_cut_at_end: int
    open_nozzle_s: float
    chemical_ml: float
    blanket_nozzle_s: float
    blanket_ml: float
    plants: tuple[PlantSprayResult, ...] = field(default_factory=tuple)
    sprayed_in_several_passes: int = 0
    valve_times: str = "intended"

    @property
    def chemical_vs_blanket(self) -> float:
        """Chemical used as a fraction of blanket spraying (``nan`` when the robot never moved)."""
        return self.chemical_ml / self.blanket_ml if self.blanket_ml > 0 else math.nan

    def floors_met(self, min_coverage_fraction: float = 0.99) -> bool:
        """Coverage ≥ 95 % on ≥ *min_coverage_fraction* of eligible crops, no double spray, no miss."""
        return (self.covered_95_fraction >= min_coverage_fraction and self.double_sprayed == 0
                and self.sprays_missing == 0)

    def as_dict(self, per_plant: bool = True) -> dict[str, Any]:
        """JSON-ready ``dict`` (``chemical_vs_blanket`` is ``None`` when undefined)."""
        d: dict[str, Any] = {k: getattr(self, k) for k in (
            "crops", "eligible", "covered_95", "covered_95_fraction", "mean_coverage", "double_sprayed",
            "sprayed_in_several_passes", "sprays", "sprays_missing", "sprays_on_weeds_only", "sprays_cut_at_end",
            "open_nozzle_s", "chemical_ml", "blanket_nozzle_s", "blanket_ml", "valve_times")}
        r = self.chemical_vs_blanket
        d["chemical_vs_blanket"] = None if math.isnan(r) else r
        d["floors_met"] = self.floors_met()
        if per_plant:
            d["plants"] = [p.__dict__.copy() for p in self.plants]
        return d


# ------------------------------------------------------------------------------------------ evaluation
def evaluate_spray_arrays(
    poses: PoseTrack,
    plants: PlantDiscs,
    intervals: ValveIntervals,
    boom: BoomLike | BoomGeometry | str | Path,
    *,
    camera_footprint_m: tuple[float, float, float, float] | None = None,
    min_lead_s: float = 0.5,
    eligible_coverage: float = 0.99,
    double_tolerance: float = 0.02,
    cell_m: float | None = None,
    moving_speed_mps: float = 0.05,
    reversal_m: float = 0.01,
    valve_times: str = "intended",
) -> SprayEval:
    """Evaluate open intervals against the true trajectory and plants (definitions in the module docs).

    Args:
        poses: True robot poses.
        plants: Ground-truth plants (crops are scored; weeds count for misses).
        intervals: Open intervals (ground times).
        boom: Boom object, :class:`BoomGeometry` or boom YAML path.
        camera_footprint_m: ``(x_min, x_max, y_min, y_max)`` of the camera's ground view in the robot frame,
            metres, for eligibility; ``None``: every plant counts as seen at the first pose.
        min_lead_s: A plant is eligible only for boom passes at least this long after it was first seen.
        eligible_coverage: Least fraction of the disc the boom must be able to cover for eligibility.
        double_tolerance: Largest double-sprayed fraction of a disc that does not count as a double spray.
        cell_m: Raster cell size, metres; ``None``: 1/40 of each plant's radius, at most 2 mm (≈ 5000 cells a
            disc, coverage right to about 1 %). Smaller is more exact (error ≈ cell / radius) and slower.
        moving_speed_mps: Blanket spraying runs while the true speed is above this.
        reversal_m: How far a plant must move back (robot frame, along x) from its furthest point under
            the boom before the sweep counts as reversed and a new pass begins, metres. Raising it ignores
            larger back-and-forth wobbles; lowering it splits passes on smaller ones.
        valve_times: What *intervals* hold, reported as :attr:`SprayEval.valve_times`: ``"intended"``
            (the planner's ground times) or ``"actual"`` (when the valves really switched).
    """
    if valve_times not in ("intended", "actual"):
        raise InputError("valve_times", "'intended' or 'actual'", repr(valve_times))
    geo = BoomGeometry.of(boom)
    crops = np.flatnonzero(plants.crop)
    reach = float(np.max(np.hypot(np.abs(geo.x_m) + 0.5 * geo.length_m, np.abs(geo.y_m) + 0.5 * geo.width_m)))

    # sample every interval once
    samples: list[tuple[int, F64, F64, F64]] = []
    for m in range(len(intervals)):
        j = geo.row(int(intervals.nozzle[m]))
        ts = _sample_times(poses, float(intervals.t_open_s[m]), float(intervals.t_close_s[m]), geo)
        x, y, yaw = poses.at(ts)
        samples.append((j, x, y, yaw))

    # misses
    crop_mask = plants.crop
    missing = weeds_only = cut_at_end = 0
    t_last = float(poses.t_s[-1]) if len(poses) else 0.0
    for m, (j, x, y, yaw) in enumerate(samples):
        hit = _footprint_meets_discs(x, y, yaw, geo, j, plants).any(axis=0) if len(plants) else np.zeros(0, bool)
        if not hit.any():
            # a pulse the end of the recording cut short never had the chance to reach its plant
            if float(intervals.t_close_s[m]) >= t_last - 1e-6:
                cut_at_end += 1
            else:
                missing += 1
        elif not hit[crop_mask].any():
            weeds_only += 1

    t_seen = _seen_times(poses, plants, camera_footprint_m)
    # the whole track, sampled finely enough for the passes (footprints move at most `step` between samples)
    tg = _sample_times(poses, float(poses.t_s[0]), float(poses.t_s[-1]), geo)
    xg, yg, wg = poses.at(tg)
    cg, sg = np.cos(wg), np.sin(wg)
    box = _boom_box(geo)
    pad = 0.25 * float(np.min(np.minimum(geo.length_m, geo.width_m))) + 1e-9
    results = []
    for i in crops:
        px, py, r = float(plants.x_m[i]), float(plants.y_m[i]), float(plants.radius_m[i])
        cells = _disc_cells(r, min(0.002, r / 40.0) if cell_m is None else cell_m)
        cx, cy = cells[:, 0] + px, cells[:, 1] + py
        dxg, dyg = px - xg, py - yg
        spans = _passes(tg, cg * dxg + sg * dyg, -sg * dxg + cg * dyg, r, box, pad, reversal_m)
        union = np.zeros(len(cells), dtype=bool)
        touched = 0
        pieces: list[tuple[int, int, NDArray[np.bool_]]] = []  # (pass, nozzle row, cells)
        for m, (j, x, y, yaw) in enumerate(samples):
            if np.hypot(x - px, y - py).min() > reach + r:
                continue
            cov = _covered(cx, cy, px, py, r, x, y, yaw, geo, j)
            if not cov.any():
                continue
            touched += 1
            union |= cov
            t0m, t1m = float(intervals.t_open_s[m]), float(intervals.t_close_s[m])
            for k, (a, b) in enumerate(spans):
                lo, hi = max(a, t0m), min(b, t1m)
                if hi < lo or (hi == lo and b > a):  # no overlap, or only the instant at a pass boundary
                    continue
                ts = _sample_times(poses, lo, hi, geo)
                part = _covered(cx, cy, px, py, r, *poses.at(ts), geo, j)
                if part.any():
                    pieces.append((k, j, part))
        layers, passes_sprayed = _layers(pieces, len(cells))
        layers = np.maximum(layers, union)  # (a cell no pass accounts for still counts once)
        coverage = float(np.mean(layers > 0))
        dbl = float(np.mean(layers >= 2))
        # eligibility: the whole boom's sweep after the plant was seen
        eligible = False
        if math.isfinite(t_seen[i]):
            potential = np.zeros(len(cells), dtype=bool)
            for t0, t1 in _near_spans(poses, px, py, reach + r + 0.05, float(t_seen[i]) + min_lead_s):
                ts = _sample_times(poses, t0, t1, geo)
                x, y, yaw = poses.at(ts)
                for j in range(len(geo)):
                    potential |= _covered(cx, cy, px, py, r, x, y, yaw, geo, j)
            eligible = bool(np.mean(potential) >= eligible_coverage)
        results.append(PlantSprayResult(int(plants.ids[i]), str(plants.kind[i]), coverage, touched, dbl,
                                        dbl > double_tolerance, eligible, len(spans), passes_sprayed))

    open_s = float(np.sum(intervals.t_close_s - intervals.t_open_s)) if len(intervals) else 0.0
    dt = np.diff(poses.t_s)
    speed = np.hypot(np.diff(poses.x_m), np.diff(poses.y_m)) / dt if len(poses) > 1 else np.zeros(0)
    moving_s = float(np.sum(dt[speed > moving_speed_mps])) if len(poses) > 1 else 0.0
    el = [p for p in results if p.eligible]
    c95 = sum(p.coverage >= 0.95 for p in el)
    return SprayEval(
        crops=len(crops), eligible=len(el), covered_95=c95, covered_95_fraction=c95 / len(el) if el else 1.0,
        mean_coverage=float(np.mean([p.coverage for p in el])) if el else math.nan,
        double_sprayed=sum(p.double_sprayed for p in results), sprays=len(intervals),
        sprayed_in_several_passes=sum(p.passes_sprayed >= 2 for p in results),
        sprays_missing=missing, sprays_cut_at_end=cut_at_end, sprays_on_weeds_only=weeds_only, open_nozzle_s=open_s,
        chemical_ml=open_s * geo.flow_ml_per_s, blanket_nozzle_s=len(geo) * moving_s,
        blanket_ml=len(geo) * moving_s * geo.flow_ml_per_s, plants=tuple(results), valve_times=valve_times,
    )


def evaluate_spray(
    poses_csv: str | Path,
    plants_csv: str | Path,
    events_csv: str | Path,
    boom: BoomLike | BoomGeometry | str | Path | None = None,
    **kwargs: Any,
) -> SprayEval:
    """Evaluate a simulator run's ``valve_events.csv`` (see :func:`evaluate_spray_arrays` for *kwargs*).

    Args:
        poses_csv: The simulator's ``poses.csv``.
        plants_csv: The simulator's ``plants.csv``.
        events_csv: The spray app's ``valve_events.csv``.
        boom: Boom object or YAML path; ``None`` reads ``nozzles.yaml`` next to *events_csv*.

    Raises:
        InputError: A file is missing or malformed (one line naming the file and line).
    """
    poses = read_poses_csv(poses_csv)
    plants = read_plants_csv(plants_csv)
    events = read_valve_events_csv(events_csv)
    geo = BoomGeometry.of(Path(events_csv).with_name("nozzles.yaml") if boom is None else boom)
    for e in events:
        geo.row(e.nozzle)
    intervals = intervals_from_events(events, float(poses.t_s[-1]))
    return evaluate_spray_arrays(poses, plants, intervals, geo, **kwargs)


__all__ = [
    "ACTUAL_EVENTS_FILE", "EVENTS_HEADER", "VALVE_TIMES", "BoomGeometry", "BoomLike", "FieldDetections",
    "PlantDiscs", "PlantSprayResult", "PoseTrack", "SprayEval", "ValveEventRow", "ValveIntervals",
    "baseline_events_every_detection", "baseline_intervals_every_detection", "detections_in_view",
    "evaluate_spray", "evaluate_spray_arrays", "events_from_intervals", "intervals_from_events",
    "read_boom_geometry", "read_plants_csv", "read_poses_csv", "read_valve_events_csv", "valve_events_file",
    "write_valve_events_csv",
]
