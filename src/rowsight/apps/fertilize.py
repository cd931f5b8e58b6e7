"""The fertilizing application (paper 001): a robot stopping along the strips, a tilted camera, a 5-DOF arm.

:func:`run_fertilize` composes the layers below it, stop by stop:

1. the scene (:func:`rowsight.io.strips_scene.read_strips_scene`): the tilted camera's colour (with red and
   NIR bands and depth where present), its calibration, the arm's mounting ``T_robot_arm``, each stop's
   ``T_field_robot``, and an earlier multispectral pass's NDVI map where there is one;
2. detection and characterisation (:class:`rowsight.detect.characterize.PlantCharacterizer`) →
   :class:`~rowsight.core.plants.Plants` in the robot frame: class of four, centre, canopy radius and their
   1-sigma, NDVI;
3. one id per plant across stops (:class:`rowsight.track.metric_map.MetricPlantMap`, field frame), and the
   earlier pass's map registered to the mapped plants (:func:`rowsight.track.msmap.register_map`);
4. the need decision (:meth:`rowsight.act.fertilize.FertilizeConfig.need_rule`) from the chosen NDVI source;
5. the stop's plan (:func:`rowsight.act.fertilize.plan_fertilize`: order, cone paths, IK, exclusions with
   reasons) and the cycle (:class:`rowsight.act.fertilize.FertilizeCycle`: the ledger claim before the
   valve opens, kind ``fertilize``, resumable) on the arm's driver;
6. the sinks (:mod:`rowsight.io.fertilize_run`, :mod:`rowsight.apps.fertilize_report`).

**Safety.** Nothing is assumed: the scene must give the camera's and the arm's mountings; a plant with no
NDVI is not fertilized; a plant without a measured height is not fertilized unless the configuration names the
canopy top to clear; a plant cut by the image border is never planned from that frame.

**Resume.** The ledger run (same ledger, same run name) resumes: stops the cycle finished are skipped, the
plant map comes back from ``RUN/map.json`` (ids are the ledger's plant ids), ``plants.csv`` drops the rows
of the frames it redoes, and nothing fertilized before the crash is fertilized again.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from rowsight.act.fertilize import (
    ArmDriver,
    ArmModel,
    FertilizeCycle,
    FertilizePlan,
    FertilizeTarget,
    SimulatedArm,
    StopResult,
    default_arm,
    plan_fertilize,
)
from rowsight.act.ledger import open_ledger
from rowsight.apps.common import Progress, no_progress
from rowsight.apps.fertilize_config import FertilizeSettings, load_fertilize_settings
from rowsight.apps.result_sinks import fertilize_results
from rowsight.core.errors import InputError
from rowsight.core.files import write_text_atomic
from rowsight.core.plants import Plants
from rowsight.core.transforms import Pose2D
from rowsight.detect.characterize import PlantCharacterizer
from rowsight.io.fertilize_run import (
    PLANTS_FILE,
    append_observations,
    append_trajectory,
    forget_run,
    write_plan,
    write_summary,
    write_treatments,
)
from rowsight.io.jsonfiles import read_json
from rowsight.io.overlay import FrameResults
from rowsight.io.strips_scene import StripsScene, read_strips_scene
from rowsight.track.metric_map import MetricPlantMap
from rowsight.track.msmap import MapRegistration, register_map, sample_map

MAP_FILE = "map.json"
#: The earlier pass's NDVI is read inside this fraction of a plant's radius (its rim mixes leaves and soil).
CORE_DISK_FRACTION = 0.5


@dataclass
class StopRecord:
    """What one stop saw and did (for the sinks)."""

    index: int
    plants: Plants
    run_ids: list[int]
    characterize_ms: float
    result: StopResult | None = None


@dataclass
class FertilizeResult:
    """What :func:`run_fertilize` did."""

    out_dir: Path
    frames: int
    frames_skipped: list[str]
    plants_mapped: int
    fertilized: int
    excluded: dict[str, int]
    dose_ml: float
    characterize_ms_median: float
    ndvi_source: str
    registration: str
    resumed: bool
    message: str
    stops: list[StopRecord] = field(default_factory=list)
    fate: dict[int, str] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)

    def summary(self) -> str:
        ex = ", ".join(f"{v} {k}" for k, v in sorted(self.excluded.items())) or "none"
        skipped = f" ({len(self.frames_skipped)} skipped: unreadable)" if self.frames_skipped else ""
        return "\n".join([
            f"fertilize: {self.frames} stops{skipped}, {self.plants_mapped} plants mapped, "
            f"{self.characterize_ms_median:.1f} ms per frame (characterisation){' (resumed)' if self.resumed else ''}",
            f"  {self.fertilized} plants fertilized ({self.dose_ml:.1f} ml); excluded: {ex}",
            f"  NDVI from {self.ndvi_source}; earlier pass: {self.registration}",
            f"  {self.message}",
            f"  → {self.out_dir}",
        ])


def _row_groups(y_m: np.ndarray, gap_m: float = 0.15) -> np.ndarray:
    """Row index per plant: plants sorted by field y, a new row where the gap exceeds *gap_m*."""
    if not len(y_m):
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(y_m)
    breaks = np.r_[0, np.cumsum(np.diff(y_m[order]) > gap_m)]
    out = np.empty(len(y_m), dtype=np.int64)
    out[order] = breaks
    return out


class _Ndvi:
    """The need decision's NDVI per mapped plant: this pass's bands, or the registered earlier pass."""

    def __init__(self, scene: StripsScene, source: str, min_plants: int) -> None:
        self.scene, self.source, self.min_plants = scene, source, min_plants
        self.registration: MapRegistration | None = None
        self.bands: dict[int, list[float]] = {}
        if source == "map" and scene.ms_map is None:
            raise InputError(scene.path, "an earlier pass's NDVI map (ms_map/) for --ndvi map", "none")

    def observe(self, ids: Sequence[int], ndvi: np.ndarray) -> None:
        for pid, v in zip(ids, ndvi, strict=True):
            if np.isfinite(v):
                self.bands.setdefault(int(pid), []).append(float(v))

    def register(self, pmap: MetricPlantMap) -> None:
        """Register the earlier pass's map once enough plants are mapped (kept once it succeeds)."""
        if self.scene.ms_map is None or self.source == "bands" or (self.registration and self.registration.ok):
            return
        if len(pmap) >= self.min_plants:
            self.registration = register_map(self.scene.ms_map, pmap.xy_field_m)

    def values(self, pmap: MetricPlantMap, ids: Sequence[int], have_bands: bool) -> tuple[np.ndarray, str]:
        """NDVI per plant id and its source: ``bands`` (median of this pass's plant means), ``map`` (the
        registered earlier pass, over the plant's core disk: half its radius, where leaves cover the soil)."""
        rows = pmap.rows(ids)
        use_map = self.source == "map" or (self.source == "auto" and not have_bands)
        if use_map:
            if self.registration is None or not self.registration.ok:
                return np.full(len(ids), np.nan), "map (not registered)"
            s = sample_map(self.scene.ms_map, self.registration, pmap.xy_field_m[rows],
                           CORE_DISK_FRACTION * pmap.radius_m[rows])
            return s.mean, "map"
        return np.array([np.median(self.bands[i]) if i in self.bands else np.nan for i in ids]), "bands"

    def describe(self) -> str:
        r = self.registration
        if self.scene.ms_map is None:
            return "none in the scene"
        if r is None:
            return "not registered (too few plants mapped)" if self.source != "bands" else "not used"
        if not r.ok:
            return f"not registered: {r.reason}"
        T = r.T_field_map
        return (f"registered to {r.n_matched} plants, residual {1000 * r.residual_m:.1f} mm, offset "
                f"({100 * T.x_m:.1f}, {100 * T.y_m:.1f}) cm, {math.degrees(T.yaw_rad):.2f}°")


def _observation_rows(stem: str, frame: int, plants: Plants, ids: Sequence[int], arm_xyz: np.ndarray,
                      field_xy: np.ndarray, ndvi: np.ndarray, source: str, needs: np.ndarray) -> list[dict[str, Any]]:
    d = plants.data
    rows = []
    for i in range(len(plants)):
        rows.append({
            "frame": frame, "stem": stem, "plant_id": int(ids[i]),
            "class": plants.class_names[int(plants.class_ids[i])],
            "x_arm_m": arm_xyz[i, 0], "y_arm_m": arm_xyz[i, 1], "z_arm_m": arm_xyz[i, 2],
            "radius_m": float(d["radius_m"][i]), "radius_sd_m": float(d["radius_sd_m"][i]),
            "centre_sd_m": float(d["centre_sd_m"][i]), "x_field_m": field_xy[i, 0], "y_field_m": field_xy[i, 1],
            "height_m": float(plants.height_m[i]), "ndvi": float(ndvi[i]), "ndvi_source": source,
            "needs": bool(needs[i]), "complete": True,
        })
    return rows


def _truncate_observations(out_dir: Path, from_frame: int) -> None:
    """Drop ``plants.csv`` rows of frames >= *from_frame* (a resumed run measures them again)."""
    path = out_dir / PLANTS_FILE
    if not path.is_file():
        return
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    keep = lines[:1] + [ln for ln in lines[1:] if ln.split(",", 1)[0].isdigit() and int(ln.split(",", 1)[0])
                        < from_frame]
    write_text_atomic(path, "".join(keep), "the plants file")


class _Stops:
    """The per-stop loop's state and steps (one instance per run)."""

    def __init__(self, scene: StripsScene, out_dir: Path, settings: FertilizeSettings, arm: ArmModel,
                 cycle: FertilizeCycle, ndvi: _Ndvi, pmap: MetricPlantMap) -> None:
        self.scene, self.out_dir, self.s, self.arm, self.cycle = scene, out_dir, settings, arm, cycle
        self.ndvi, self.pmap = ndvi, pmap
        self.characterizer = PlantCharacterizer(settings.characterizer)
        self.T_arm_robot = scene.T_robot_arm.inverse()
        self.need_rule = settings.fertilize.need_rule()
        self.fate: dict[int, str] = {}
        self.plan_docs: list[dict[str, Any]] = []
        self.dose_ml = 0.0

    def _arm_frame(self, T_field_robot: Pose2D, xy_field: np.ndarray, z: np.ndarray) -> np.ndarray:
        xy_robot = T_field_robot.inverse().apply(xy_field)
        return self.T_arm_robot.apply(np.column_stack([xy_robot, z]))

    def characterize(self, k: int) -> tuple[Plants, float]:
        img = self.scene.load(k)
        t0 = time.perf_counter()
        plants = self.characterizer.characterize(img.rgb, self.scene.camera, nir=img.nir, red=img.red,
                                                 depth_m=img.depth_m)
        return plants, 1000.0 * (time.perf_counter() - t0)

    def targets(self, k: int, plants: Plants, ids: np.ndarray) -> tuple[list[FertilizeTarget], np.ndarray,
                                                                        np.ndarray, str]:
        """This stop's plants as targets (map estimates, arm frame), with their NDVI, need and its source.

        Plants beyond the arm's reach (before the last stop) wait for a later stop and are not targets."""
        fr = self.scene.frames[k]
        rows = self.pmap.rows(ids)
        xy_f = self.pmap.xy_field_m[rows].reshape(-1, 2)
        radius = self.pmap.radius_m[rows]
        soil = plants.soil_z_m if len(plants) else np.zeros(0)
        z = np.where(np.isfinite(soil), soil, 0.0)
        arm_xyz = self._arm_frame(fr.T_field_robot, xy_f, z)
        have_bands = bool(len(plants)) and bool(np.isfinite(plants.data.get("ndvi_mean", np.full(1, np.nan))).any())
        ndvi, source = self.ndvi.values(self.pmap, [int(i) for i in ids], have_bands)
        groups = _row_groups(xy_f[:, 1]) if len(xy_f) else np.zeros(0, dtype=np.int64)
        needs = self.need_rule.needs(ndvi, groups) & np.isfinite(ndvi)
        reach = self.arm.reach_m + self.s.run.reach_margin_m
        centre = self.arm.reach_centre_m
        out: list[FertilizeTarget] = []
        last = k == len(self.scene.frames) - 1
        for i, pid in enumerate(ids):
            height = float(plants.height_m[i])
            if not np.isfinite(height):
                top = self.s.run.canopy_top_without_depth_m
                if top is None:
                    self.fate.setdefault(int(pid), "canopy height unknown")
                    continue
                height = float(top)
            if not np.isfinite(ndvi[i]):
                self.fate.setdefault(int(pid), "no NDVI")
                continue
            if np.linalg.norm(arm_xyz[i, :2] - np.asarray(centre)[:2]) > reach and not last:
                continue
            out.append(FertilizeTarget(int(pid), self.pmap.class_of(int(pid)), tuple(float(v) for v in arm_xyz[i]),
                                       float(radius[i]), height, tuple(float(v) for v in xy_f[i]),
                                       float(ndvi[i]), bool(needs[i])))
        return out, ndvi, needs, source

    def run_stop(self, k: int, targets: list[FertilizeTarget]) -> StopResult:
        plan: FertilizePlan = plan_fertilize(targets, self.arm, self.s.fertilize, stop=k,
                                             is_treated=self.cycle.is_treated)
        res = self.cycle.run_stop(plan, self.scene.frames[k].T_field_robot)
        for e in res.plan.excluded:
            if self.fate.get(e.plant_id) != "fertilized":
                self.fate[e.plant_id] = e.code
        for o in res.outcomes:
            if o.state == "sprayed":
                self.fate[o.plant_id] = "fertilized"
                if not o.restored:
                    self.dose_ml += o.dose_ml
            elif o.state in ("failed", "skipped") and self.fate.get(o.plant_id) != "fertilized":
                self.fate[o.plant_id] = o.reason or o.state
        self._trajectories(k, res)
        self.plan_docs.append({"stop": k, "stem": self.scene.frames[k].stem, "plan": res.plan.to_dict(),
                               "outcomes": [{"plant_id": o.plant_id, "state": o.state, "reason": o.reason,
                                             "dose_ml": o.dose_ml} for o in res.outcomes],
                               "message": res.message})
        return res

    def _trajectories(self, k: int, res: StopResult) -> None:
        done = {o.plant_id for o in res.outcomes if o.state == "sprayed" and not o.restored}
        for p in res.plan.plants:
            if p.target.plant_id not in done:
                continue
            tip = p.path.tip_xyz_m
            q = np.asarray(p.q_rad, dtype=np.float64).reshape(len(tip), -1)
            cols = ["frame", "plant_id", "t_s", "valve_open", "x_arm_m", "y_arm_m", "z_arm_m"] + \
                [f"q{j}_rad" for j in range(q.shape[1])]
            rows = [[k, p.target.plant_id, float(p.path.t_s[j]), 1, *tip[j], *q[j]] for j in range(len(tip))]
            append_trajectory(self.out_dir, cols, rows)


def _fresh_or_resumed(out_dir: Path, ledger_url: str, run_name: str, field_name: str) -> bool:
    """Whether the ledger already holds this run (then it resumes); a fresh run clears the old files."""
    with open_ledger(ledger_url) as lg:
        exists = any(r.name == run_name for r in lg.runs(field_name))
    if not exists:
        forget_run(out_dir)
        (out_dir / MAP_FILE).unlink(missing_ok=True)
    return exists


def run_fertilize(source: str | Path, out: str | Path, *, config_path: str | Path | None = None,
                  settings: FertilizeSettings | None = None, order: str | None = None, ndvi_source: str | None = None,
                  ledger_url: str | None = None, run_name: str | None = None, field_name: str | None = None,
                  threads: int | None = None, video: bool = True, arm: ArmModel | None = None,
                  driver: ArmDriver | None = None, progress: Progress = no_progress,
                  after_stop: Callable[[int], None] | None = None,
                  on_frame: Callable[[FrameResults], None] | None = None) -> FertilizeResult:
    """Fertilize a strips scene stop by stop (module docs) and write the run folder.

    Args:
        source: The scene folder.
        out: The run folder (created).
        config_path: A fertilize YAML (``None``: the shipped defaults); ignored when *settings* is given.
        settings: The settings as objects.
        order: ``paper`` or ``optimised`` (overrides the configuration's).
        ndvi_source: ``auto``, ``bands`` or ``map`` (overrides the configuration's).
        ledger_url: The ledger (default ``sqlite:///OUT/ledger.db``).
        run_name: Run name (default: the scene folder's name); the same name in the same ledger resumes.
        field_name: Ledger field (default ``strips/<scene folder name>``).
        threads: OpenCV threads (``1`` measures one core).
        video: Write ``fertilize.mp4``.
        arm: The arm model (``None``: the shipped 5-DOF arm).
        driver: The arm's driver (``None``: a simulated arm).
        progress: Progress callback.
        after_stop: Called with each finished stop's index (tests).
        on_frame: A sink given each stop's image, plants (ids of the map), the plants fertilized so far and the
            robot's pose (a bag, the live view: :func:`rowsight.apps.result_sinks.fertilize_results`).

    Raises:
        InputError: A scene that is not one, a bad configuration, an ``ndvi_source`` the scene cannot give.
    """
    from dataclasses import replace

    t_start = time.perf_counter()
    if threads is not None:
        if threads < 1:
            raise InputError("--threads", "a positive thread count", str(threads))
        cv2.setNumThreads(threads)
    s = settings if settings is not None else load_fertilize_settings(config_path)
    if order is not None:
        s = replace(s, fertilize=replace(s.fertilize, order=order))
    if ndvi_source is not None:
        s = replace(s, run=replace(s.run, ndvi_source=ndvi_source))
    scene = read_strips_scene(source)
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    url = ledger_url or f"sqlite:///{(out_dir / 'ledger.db').resolve()}"
    name = run_name or scene.path.resolve().name
    fld = field_name or f"strips/{scene.path.resolve().name}"
    resumed_run = _fresh_or_resumed(out_dir, url, name, fld)
    arm_model = arm if arm is not None else default_arm()
    drv = driver if driver is not None else SimulatedArm(arm_model, valve_latency_s=s.fertilize.valve_latency_s)
    pmap = MetricPlantMap.from_config(s.map)
    if resumed_run and (out_dir / MAP_FILE).is_file():
        pmap = MetricPlantMap.from_state(read_json(out_dir / MAP_FILE, "a plant map state"), out_dir / MAP_FILE)
    ndvi = _Ndvi(scene, s.run.ndvi_source, s.run.min_plants_to_register)
    records: list[StopRecord] = []
    skipped: list[str] = []
    with open_ledger(url) as ledger:
        cycle = FertilizeCycle(ledger, name, fld, arm_model, drv, s.fertilize, meta={"source": str(scene.path)})
        resumed = cycle.open()
        first = next((k for k in range(len(scene.frames)) if not cycle.stop_done(k)), len(scene.frames))
        if resumed:
            _truncate_observations(out_dir, first)
        stops = _Stops(scene, out_dir, s, arm_model, cycle, ndvi, pmap)
        message = "all stops done"
        for k in range(len(scene.frames)):
            progress(k, len(scene.frames))
            if k < first:
                continue
            try:
                plants, ms = stops.characterize(k)
            except InputError as exc:  # an unreadable frame is counted and skipped
                skipped.append(f"{scene.frames[k].stem}: {exc}")
                continue
            rec = _stop(stops, k, plants, ms)
            records.append(rec)
            if on_frame is not None:
                on_frame(fertilize_results(rec, scene, pmap, stops.fate))
            if rec.result is not None and rec.result.stopped:
                message = rec.result.message
                break
            if after_stop is not None:
                after_stop(k)
        else:
            cycle.finish()
        progress(len(scene.frames), len(scene.frames))
        treatments = [t for t in ledger.treatments(fld) if t.kind == "fertilize"]
        plant_pos = {(p.plant_id): p for p in ledger.plants(fld)}
    rows = []
    for t in treatments:
        p = plant_pos.get(t.plant_id)
        rows.append({"plant_id": t.plant_id, "frame": t.frame, "status": t.status, "dose_ml": t.dose_ml,
                     "x_field_m": p.x_field_m if p else math.nan, "y_field_m": p.y_field_m if p else math.nan,
                     "radius_m": p.radius_m if p else math.nan, "t_s": t.t_s})
    write_treatments(out_dir, rows)
    write_plan(out_dir, stops.plan_docs)
    ms_all = [r.characterize_ms for r in records]
    wall_ms = 1000.0 * (time.perf_counter() - t_start) / max(len(records), 1)
    fate = stops.fate
    excluded: dict[str, int] = {}
    for what in fate.values():
        if what != "fertilized":
            excluded[what] = excluded.get(what, 0) + 1
    summary = {
        "scene": str(scene.path), "run_name": name, "field": fld, "ledger": url, "resumed": resumed,
        "frames": len(scene.frames), "frames_processed": len(records), "frames_skipped": skipped,
        "timing": {"characterize_ms_median": float(np.median(ms_all)) if ms_all else math.nan,
                   "characterize_ms_p90": float(np.percentile(ms_all, 90)) if ms_all else math.nan,
                   "characterize_ms_max": float(np.max(ms_all)) if ms_all else math.nan,
                   "wall_ms_per_frame": wall_ms, "threads": threads},
        "ndvi_source": s.run.ndvi_source, "map_registration": ndvi.describe(),
        "dose_ml_per_m2": s.fertilize.dose_ml_per_m2, "min_dose_ml": s.fertilize.min_dose_ml,
        "max_dose_ml": s.fertilize.max_dose_ml, "reach_m": float(arm_model.reach_m),
        "reach_centre_arm_m": [float(v) for v in arm_model.reach_centre_m],
        "radial_clearance_m": s.fertilize.radial_clearance_m, "vertical_clearance_m": s.fertilize.vertical_clearance_m,
        "order": s.fertilize.order,
        "plants_mapped": len(pmap), "fate": {str(k): v for k, v in sorted(fate.items())}, "message": message,
    }
    write_summary(out_dir, summary)
    result = FertilizeResult(
        out_dir, len(records), skipped, len(pmap), sum(1 for t in treatments if t.status == "sprayed"),
        excluded, sum(t.dose_ml for t in treatments if t.status == "sprayed"),
        summary["timing"]["characterize_ms_median"], s.run.ndvi_source, ndvi.describe(), resumed, message,
        records, fate)
    from rowsight.apps.fertilize_report import write_fertilize_sinks

    result.files = write_fertilize_sinks(out_dir, scene, result, video=video, plan_docs=stops.plan_docs)
    return result


def _stop(stops: _Stops, k: int, plants: Plants, ms: float) -> StopRecord:
    """One stop: map the plants, persist the map, decide, plan, run the cycle, record."""
    scene, pmap = stops.scene, stops.pmap
    fr = scene.frames[k]
    d = plants.data
    xy_field = fr.T_field_robot.apply(plants.xyz_m[:, :2]) if len(plants) else np.zeros((0, 2))
    ids = pmap.update(xy_field, d["radius_m"], d["centre_sd_m"], d["radius_sd_m"], plants.class_ids) \
        if len(plants) else np.zeros(0, dtype=np.int64)
    write_text_atomic(stops.out_dir / MAP_FILE, _json(pmap.state()), "the plant map")
    stops.ndvi.observe(ids, np.asarray(d.get("ndvi_mean", np.full(len(plants), np.nan))))
    stops.ndvi.register(pmap)
    targets, ndvi, needs, source = stops.targets(k, plants, ids)
    arm_xyz = stops._arm_frame(fr.T_field_robot, xy_field, np.where(np.isfinite(plants.soil_z_m), plants.soil_z_m, 0))
    append_observations(stops.out_dir, _observation_rows(fr.stem, fr.index, plants, ids, arm_xyz, xy_field, ndvi,
                                                         source, needs))
    rec = StopRecord(k, plants, [int(i) for i in ids], ms)
    rec.result = stops.run_stop(k, targets)
    return rec


def _json(obj: Any) -> str:
    import json

    return json.dumps(obj) + "\n"
