"""The spray application: detect → track → plan → claim in the ledger → command the valves, resumably.

Per frame, in this order (the order is what makes a crash safe):

1. detect and track the frame; the planner proposes claims and the valve changes due before the next frame;
2. **one ledger transaction** records the frame: robot pose, plant upserts, the new claims (``planned``),
   the valve events, ``sprayed`` for every plant whose valve opens now, and a checkpoint of everything the
   run needs to carry on (tracker map and pose, planner, this loop's own state);
3. only then are the committed events sent to the valves (events of a claim the ledger refused are dropped
   by the ledger and never sent).

A process killed at any point therefore leaves a ledger that is consistent on its own; run again with the
same ledger and run name, it resumes after the last committed frame with the checkpointed state (the tracker
restored exactly and primed with the last frame's image), so the rest of the run is what an uninterrupted
run would have done: no plant sprayed twice (the ledger refuses a second claim in any case), no treatment
record lost. ``valve_events.csv`` is written from the ledger at the end, so it holds every committed event
of every attempt. With the simulated driver, ``valve_actual.csv`` (same columns) holds when its valves
really switched (latency and jitter included), for an invocation that ran the whole sequence.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rowsight.act.drivers import SafeValveBank, create_driver
from rowsight.act.ledger import FrameCommit, PlantRecord, Treatment, ValveEvent, open_ledger
from rowsight.act.spray import Boom, PlanStep, SprayPlanner, ValveCommand, default_boom, load_boom, save_boom
from rowsight.apps.common import Progress, no_progress, write_json
from rowsight.apps.track import detections_by_frame, find_camera, source_has_images
from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.core.tracks import Tracks
from rowsight.detect.base import create_detector
from rowsight.eval.spray import ACTUAL_EVENTS_FILE
from rowsight.io.mot import read_mot, read_seqinfo
from rowsight.io.odometry import OdometryTrack, read_odometry_csv
from rowsight.io.sources import open_source
from rowsight.track.base import create_tracker

CHECKPOINT_VERSION = 1


@dataclass
class SprayResult:
    """What one invocation of :func:`run_spray` did (a resumed run reports only its own part)."""

    run_id: int
    run_name: str
    resumed_from: int | None
    frames: int
    claimed: int
    sprayed: int
    events: int
    out_dir: Path
    faults: list[str] = field(default_factory=list)
    rejected: int = 0

    def summary(self) -> str:
        start = f"resumed after frame {self.resumed_from}, " if self.resumed_from is not None else ""
        faults = f"; driver fault: {self.faults[0]}" if self.faults else ""
        return (f"run '{self.run_name}': {start}{self.frames} frames, {self.claimed} plants claimed, "
                f"{self.sprayed} sprayed, {self.events} valve events → {self.out_dir / 'valve_events.csv'}"
                f"{faults}")


@dataclass(frozen=True)
class SprayFrame:
    """What a sink sees after each committed and dispatched frame of :func:`run_spray`."""

    frame: int
    t_s: float
    image: np.ndarray | None
    tracks: Tracks
    step: PlanStep
    open_nozzles: dict[int, int]
    treated: frozenset[int]
    faulted: bool


class _FrameFeed:
    """Frames (with or without images) and their detections, from the frame after *start* on."""

    def __init__(self, source: Path, detections: Path | None, odometry: OdometryTrack | None,
                 use_images: bool, camera: Camera | None) -> None:
        self.source = source
        self.has_images = source_has_images(source)
        det_file = detections
        if det_file is None and (source / "det" / "det.txt").is_file():
            det_file = source / "det" / "det.txt"
        if det_file is None and not self.has_images:
            raise InputError(source, "images, a det/det.txt, or --detections", "none of them")
        num = read_seqinfo(source).seq_length if (source / "seqinfo.ini").is_file() else None
        self.det_map = detections_by_frame(read_mot(det_file), num) if det_file is not None else None
        self.detector = None if self.det_map is not None else create_detector("crops", camera=camera)
        self.odometry = odometry
        self.use_images = use_images and self.has_images
        self.frame_rate_hz = 30.0
        self.total: int | None = len(self.det_map) if self.det_map is not None else None

    def frames(self, start: int) -> Any:
        """Yield ``(frame_number, Frame | None, Detections, t_s, odometry)`` from frame ``start − 1`` on (the
        frame before *start* primes a resumed tracker's image ego-motion)."""
        if self.has_images and (self.use_images or self.det_map is None):
            with open_source(self.source) as src:
                self.frame_rate_hz = src.frame_rate_hz
                self.total = src.num_frames
                for frame in src.iter_from(max(start - 2, 0)):  # 0-based index of frame number start − 1
                    f = frame.index + 1
                    d = self.det_map.get(f, Detections.empty()) if self.det_map is not None else \
                        self.detector.detect(frame)  # type: ignore[union-attr]
                    odo = self.odometry.at_frame(frame.index) if self.odometry is not None else None
                    yield f, frame, d, frame.t_s, odo
        else:
            assert self.det_map is not None
            for f in sorted(self.det_map):
                if f < start:
                    continue
                odo = self.odometry.at_frame(f - 1) if self.odometry is not None else None
                t = self.odometry.t_at_frame(f - 1) if self.odometry is not None else None
                yield f, None, self.det_map[f], t if t is not None else (f - 1) / self.frame_rate_hz, odo


def _nearest_nozzle(boom: Boom, xy_robot: tuple[float, float]) -> int:
    g = boom.geometry()  # (N, 5): index, x, y, length, width
    k = int(np.argmin(np.hypot(g[:, 1] - xy_robot[0], g[:, 2] - xy_robot[1])))
    return int(g[k, 0])


def run_spray(
    source: str | Path,
    ledger_url: str,
    out_dir: str | Path,
    tracker: str = "fieldmap",
    nozzles: str | Path | Boom | None = None,
    run_name: str | None = None,
    field_name: str = "default",
    detections: str | Path | None = None,
    odometry: str | Path | None = None,
    camera: str | Path | Camera | None = None,
    use_images: bool = True,
    driver: str = "simulated",
    driver_options: dict[str, Any] | None = None,
    progress: Progress = no_progress,
    after_commit: Callable[[int], None] | None = None,
    on_frame: Callable[[SprayFrame], None] | None = None,
) -> SprayResult:
    """Spray every plant of a sequence once, recording into the ledger at *ledger_url* (resumable).

    Args:
        source: As for ``rowsight track``: a MOTChallenge sequence folder, a video or an image folder (or a
            folder with only detections when *detections* is given).
        ledger_url: ``sqlite:///path.db`` or ``postgresql://…``.
        out_dir: Writes ``valve_events.csv`` (``t_s,frame,nozzle,plant_id,action``: the planner's intended
            ground times), ``nozzles.yaml`` (the boom used) and ``spray_summary.json``; with the simulated
            driver also ``valve_actual.csv`` (the same columns, when the valves really switched), except
            after a resume, whose driver saw only part of the run (a stale one is then removed).
        tracker: Registered tracker name (it must have ``state_dict``/``load_state_dict`` to resume).
        nozzles: Boom YAML (default: ``configs/nozzles.yaml``).
        run_name: Name of the run in the ledger (default: the source folder's name). Running again with the
            same name resumes it.
        field_name: The ledger's field: a plant is treated at most once per kind in a field.
        detections: MOTChallenge detections to use instead of the detector.
        odometry: Wheel odometry CSV.
        camera: Calibration YAML or :class:`Camera` (default: the sequence's ``calib.yaml``).
        use_images: Give images to the tracker (image ego-motion) when the source has them.
        driver: Valve driver name (``simulated``, ``gpio``, ``serial``).
        driver_options: Keyword arguments of the driver. The simulated driver's latencies default to the
            boom's (valves that behave as configured); give ``open_latency_s``, ``close_latency_s``,
            ``jitter_s`` to simulate others.
        after_commit: Called with each committed frame number (tests and live views).
        on_frame: A sink called after each frame's valve commands were sent (overlays, live views).
    """
    src = Path(source)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    boom = nozzles if isinstance(nozzles, Boom) else (default_boom() if nozzles is None else load_boom(nozzles))
    cam = camera if isinstance(camera, Camera) else find_camera(src, camera)
    odo = read_odometry_csv(odometry) if odometry is not None else None
    feed = _FrameFeed(src, Path(detections) if detections is not None else None, odo, use_images, cam)
    trk = create_tracker(tracker, camera=cam)
    planner = SprayPlanner(boom)
    kind = planner.kind
    opts = dict(driver_options or {})
    if driver == "simulated":
        opts.setdefault("nozzles", boom.indices)
        opts.setdefault("open_latency_s", boom.valve_open_latency_s)
        opts.setdefault("close_latency_s", boom.valve_close_latency_s)
    bank = SafeValveBank(create_driver(driver, **opts))
    name = run_name or src.resolve().name

    with open_ledger(ledger_url) as ledger:
        run = ledger.open_run(name, field=field_name, meta={"source": str(src), "tracker": tracker},
                              contiguous=True)
        run_id = run.run_id
        app: dict[str, Any] = {"first_seen": {}, "open": {}, "fault": None, "last_det": [], "sprayed": [],
                               "released": []}
        resumed_from = run.last_frame
        if run.last_frame is not None:
            ck = run.checkpoint
            if ck is None or ck.get("version") != CHECKPOINT_VERSION:
                raise InputError(ledger_url, f"a resumable checkpoint for run '{name}'",
                                 "none (the run cannot continue in the same field frame)")
            trk.load_state_dict(ck["tracker"], resume_sigma_m=None)  # type: ignore[attr-defined]
            planner.load_state_dict(ck["planner"])
            app = ck["app"]
        treated = ledger.treated_ids(field_name, kind)
        own: set[int] = {t.plant_id for t in ledger.treatments(run_id=run_id)}
        start = (run.last_frame or 0) + 1

        def is_treated(pid: int) -> bool:
            """Treated by another run (asked for plants near the boom; the ledger is asked, not a stale cache,
            so that robots sharing a field rarely plan the same plant; the claim decides in any case)."""
            if pid in own:
                return False
            if pid in treated:
                return True
            if ledger.is_treated(field_name, pid, kind):
                treated.add(pid)
                return True
            return False

        frames = claimed = sprayed = rejected = events_n = 0
        faults: list[str] = []
        last_f = run.last_frame or 0
        last_t = -math.inf
        primed = run.last_frame is None
        for f, frame, dets, t_s, odom in feed.frames(start):
            if not primed:  # the frame before the resume point: give the tracker its image back
                primed = True
                if f == start - 1:
                    if frame is not None and hasattr(trk, "prime"):
                        last = np.asarray(app.get("last_det", []), dtype=np.float64).reshape(-1, 4)
                        trk.prime(frame.image, Detections(last))
                    last_t = t_s
                    continue
            if f < start:
                continue
            image = frame.image if (frame is not None and feed.use_images) else None
            tracks = trk.update(dets, image=image, odometry=odom, t_s=t_s)
            pose = trk.last_pose.T_field_robot  # type: ignore[attr-defined]
            if app["fault"] is None:
                step = planner.step(t_s, pose, tracks, is_treated)
            else:
                step = PlanStep(t_s, kind, (), ())
            app["last_det"] = dets.xyxy.tolist()
            commit, commands = _frame_commit(run_id, f, t_s, pose, tracks, step, boom, app, own, kind)
            commit = dataclasses.replace(commit, checkpoint=_checkpoint(trk, planner, app))
            res = ledger.commit(commit)
            if after_commit is not None:
                after_commit(f)
            for pid in res.claimed:
                own.add(pid)
                treated.add(pid)
            for pid in res.rejected:
                treated.add(pid)
            for pid, _, status in commit.status_updates:
                if status == "released":
                    own.discard(pid)
                    treated.discard(pid)
            claimed += len(res.claimed)
            rejected += len(res.rejected)
            refused = set(res.rejected)
            if refused:  # another writer treated these first: forget their pulses (the ledger dropped them)
                app["open"] = {k: v for k, v in app["open"].items() if int(v) not in refused}
                app["sprayed"] = [p for p in app["sprayed"] if p not in refused]
            send = [cmd for cmd, e in zip(commands, commit.events, strict=True) if e.plant_id not in refused]
            sprayed += sum(1 for e in commit.events if e.action == "open" and e.plant_id not in res.rejected)
            events_n += len(commit.events) - len(res.dropped_events)
            if send and app["fault"] is None:
                results = bank.apply(send)
                for cmd, r in zip(send, results, strict=True):
                    if cmd.action == "open" and cmd.plant_id >= 0:
                        app.setdefault("acked" if r.ok else "refused", []).append(int(cmd.plant_id))
                        if not r.ok:
                            app.setdefault("failed_ids", []).append(int(cmd.plant_id))
                if bank.faulted and bank.fault is not None:
                    fault = bank.fault
                    app["fault"] = {"t_s": fault.t_s, "reason": fault.reason, "plants": list(fault.plant_ids)}
                    faults.append(fault.reason)
                    planner.abort(t_s)
            frames += 1
            last_f, last_t = f, t_s
            if on_frame is not None:
                on_frame(SprayFrame(f, t_s, frame.image if frame is not None else None, tracks, step,
                                    bank.open_nozzles, frozenset(own), bank.faulted))
            progress(frames, feed.total)
        # close what is still open, settle every claim (sprayed, or released), then mark the run finished
        t_end = last_t + 1.0 / feed.frame_rate_hz if math.isfinite(last_t) else 0.0
        cut = {int(p) for p in planner.abort(t_end)} if math.isfinite(last_t) else set()
        closes = tuple(ValveEvent(t_end, last_f + 1, int(n), int(p), "close") for n, p in sorted(
            ((int(k), int(v)) for k, v in app["open"].items())))
        app["open"] = {}
        settle = []
        pending_ids = {t.plant_id for t in ledger.treatments(run_id=run_id) if t.status == "planned"}
        refused_now = {int(p) for p in app.pop("refused", [])} | {int(p) for p in app.get("failed_ids", [])}
        acked_now = {int(p) for p in app.pop("acked", [])}
        for pid in sorted(pending_ids):
            if pid in refused_now:
                settle.append((pid, kind, "failed"))
            elif pid in cut or pid in app["sprayed"] or pid in acked_now:
                if pid not in app["sprayed"]:
                    app["sprayed"].append(pid)
                settle.append((pid, kind, "sprayed"))
            elif app["fault"] is None:
                app["released"].append(pid)
                settle.append((pid, kind, "released"))
        if closes or settle:
            pose = trk.last_pose.T_field_robot  # type: ignore[attr-defined]
            ledger.commit(FrameCommit(run_id, last_f + 1, t_end, pose.x_m, pose.y_m, pose.yaw_rad, events=closes,
                                      status_updates=tuple(settle), checkpoint=_checkpoint(trk, planner, app)))
            events_n += len(closes)
        bank.close_all(t_end)
        if app["fault"] is not None:
            pending = [t.plant_id for t in ledger.treatments(run_id=run_id) if t.status == "planned"]
            if pending:
                t_end = last_t + 2.0 / feed.frame_rate_hz
                pose = trk.last_pose.T_field_robot  # type: ignore[attr-defined]
                ledger.commit(FrameCommit(run_id, ledger.last_frame(run_id) + 1, t_end, pose.x_m, pose.y_m,
                                          pose.yaw_rad, status_updates=tuple((p, kind, "failed") for p in pending),
                                          checkpoint=_checkpoint(trk, planner, app)))
        ledger.finish_run(run_id)
        all_events = ledger.valve_events(run_id)
        _write_events_csv(out / "valve_events.csv", all_events)
        switches = getattr(bank.driver, "switches", None)
        actual = out / ACTUAL_EVENTS_FILE
        if switches is not None and resumed_from is None:
            _write_events_csv(actual, _actual_events(switches, all_events, boom))
        else:  # only a driver that saw the whole run knows when its valves switched
            actual.unlink(missing_ok=True)
        save_boom(boom, out / "nozzles.yaml")
        treatments = ledger.treatments(run_id=run_id)
        result = SprayResult(run_id, name, resumed_from, frames, claimed, sprayed, events_n, out, faults, rejected)
        write_json(out / "spray_summary.json", {
            "run": name, "run_id": run_id, "ledger": _redact(ledger_url), "field": field_name,
            "frames_this_invocation": frames, "resumed_from": resumed_from,
            "treatments": len(treatments),
            "by_status": {s: sum(t.status == s for t in treatments) for s in ("planned", "sprayed", "failed")},
            "valve_events": len(all_events), "faults": faults, "rejected_claims": rejected,
            "valve_actual": actual.name if actual.is_file() else None,
        })
    bank.close()
    return result


def evaluate_spray_run(seq_dir: str | Path, events_csv: str | Path, nozzles: str | Path | None = None,
                       valve_times: str = "auto") -> Any:
    """Score a spray run on a simulated sequence (true poses and plants; eligibility from the camera view).

    *valve_times* (``auto``, ``actual``, ``intended``) picks the valve times scored
    (:func:`rowsight.eval.spray.valve_events_file`): ``auto`` scores ``valve_actual.csv`` beside
    *events_csv* when the run wrote it; the result's ``valve_times`` says which.
    """
    from rowsight.eval.spray import evaluate_spray, valve_events_file
    from rowsight.io.calibration import load_camera

    seq = Path(seq_dir)
    kw: dict[str, Any] = {}
    calib = seq / "calib.yaml"
    if calib.is_file():
        fp = load_camera(calib).footprint_robot_m()
        kw["camera_footprint_m"] = (float(np.nanmin(fp[:, 0])), float(np.nanmax(fp[:, 0])),
                                    float(np.nanmin(fp[:, 1])), float(np.nanmax(fp[:, 1])))
    path, which = valve_events_file(events_csv, valve_times)
    return evaluate_spray(seq / "poses.csv", seq / "plants.csv", path, nozzles, valve_times=which, **kw)


def evaluate_baseline_run(seq_dir: str | Path, nozzles: str | Path | Boom | None = None) -> Any:
    """Score paper 000's motivating baseline on a simulated sequence: no tracking, every detection sprayed
    in every frame (perfect detections and timing; its only fault is having no memory)."""
    from rowsight.eval.spray import (
        baseline_intervals_every_detection,
        detections_in_view,
        evaluate_spray_arrays,
        read_plants_csv,
        read_poses_csv,
    )
    from rowsight.io.calibration import load_camera

    seq = Path(seq_dir)
    boom = nozzles if isinstance(nozzles, Boom) else (default_boom() if nozzles is None else load_boom(nozzles))
    fp = load_camera(seq / "calib.yaml").footprint_robot_m()
    box = (float(np.nanmin(fp[:, 0])), float(np.nanmax(fp[:, 0])), float(np.nanmin(fp[:, 1])),
           float(np.nanmax(fp[:, 1])))
    poses, plants = read_poses_csv(seq / "poses.csv"), read_plants_csv(seq / "plants.csv")
    intervals = baseline_intervals_every_detection(detections_in_view(poses, plants, box), poses, boom)
    return evaluate_spray_arrays(poses, plants, intervals, boom, camera_footprint_m=box)


def _checkpoint(trk: Any, planner: SprayPlanner, app: dict[str, Any]) -> dict[str, Any]:
    return {"version": CHECKPOINT_VERSION, "tracker": trk.state_dict(), "planner": planner.state_dict(),
            "app": app}


def _frame_commit(run_id: int, f: int, t_s: float, pose: Any, tracks: Tracks, step: PlanStep, boom: Boom,
                  app: dict[str, Any], own: set[int], kind: str) -> tuple[FrameCommit, list[ValveCommand]]:
    """The ledger record of one frame (the checkpoint is added by the caller) and the valve commands that go
    with its events (one per event, in order): only these may be sent, after the commit."""
    first_seen: dict[str, list[float]] = app["first_seen"]
    plants = []
    ok = np.isfinite(tracks.xy_field_m).all(axis=1)
    radius = tracks.data.get("radius_m")
    for k in np.flatnonzero(ok):
        pid = int(tracks.ids[k])
        fs = first_seen.setdefault(str(pid), [f, t_s])
        r = float(radius[k]) if radius is not None and np.isfinite(radius[k]) else 0.0
        plants.append(PlantRecord(pid, float(tracks.xy_field_m[k, 0]), float(tracks.xy_field_m[k, 1]), r, 0,
                                  int(fs[0]), f, float(fs[1]), t_s))
    known = {p.plant_id for p in plants}
    claims = []
    for pid in step.claims:
        if pid in own:
            continue
        if pid not in known and str(pid) not in first_seen:
            continue  # never reported by the tracker in this run: nothing to record it against
        xy = _plant_xy(plants, pid)
        rel = pose.inverse().apply([xy])[0] if xy is not None else (0.0, 0.0)
        nozzle = _nearest_nozzle(boom, (float(rel[0]), float(rel[1])))
        dose = boom.flow_ml_per_s * (0.1 / max(abs(step.speed_mps), 0.1))
        claims.append(Treatment(pid, kind, t_s, f, dose, nozzle, pose.x_m, pose.y_m, pose.yaw_rad, run_id))
    claim_ids = {c.plant_id for c in claims}
    events = []
    commands: list[ValveCommand] = []
    updates: list[tuple[int, str, str]] = []
    opened: dict[str, int] = app["open"]
    sprayed: list[int] = app["sprayed"]

    def mark(pid: int) -> None:
        if (pid in own or pid in claim_ids) and pid not in sprayed:
            sprayed.append(pid)
            updates.append((pid, kind, "sprayed"))

    for c in step.events:
        if c.action == "open":
            pid = c.plant_id
            if pid < 0 or (pid not in own and pid not in claim_ids):
                continue  # never for a plant this run has not claimed
            opened[str(c.nozzle)] = pid  # 'sprayed' comes with the driver's acknowledgement (next commit)
        else:
            pid = int(opened.pop(str(c.nozzle), -1))  # a close ends the pulse its open started
            if pid < 0:
                continue
        events.append(ValveEvent(c.t_s, f, c.nozzle, pid, c.action))
        commands.append(c)
    # opens the driver acknowledged (or refused) after the previous commit
    for pid in app.pop("acked", []):
        mark(int(pid))
    for pid in app.pop("refused", []):
        pid = int(pid)
        if pid in own and pid not in sprayed and (pid, kind, "failed") not in updates:
            sprayed.append(pid)  # settled: never retried by this run
            updates.append((pid, kind, "failed"))
    # plants covered by a pulse opened for a neighbour, and passes cut short, were sprayed too
    for pid in (*step.completed, *step.interrupted):
        if int(pid) not in app.get("failed_ids", []):
            mark(int(pid))
    for pid in step.released:  # claimed, forgotten before any spray reached it: give the claim back
        pid = int(pid)
        if pid in own and pid not in sprayed and pid not in app["released"]:
            app["released"].append(pid)
            updates.append((pid, kind, "released"))
    return FrameCommit(run_id, f, t_s, pose.x_m, pose.y_m, pose.yaw_rad, plants=tuple(plants),
                       claims=tuple(claims), status_updates=tuple(updates), events=tuple(events)), commands


def _plant_xy(plants: list[PlantRecord], pid: int) -> tuple[float, float] | None:
    for p in plants:
        if p.plant_id == pid:
            return (p.x_field_m, p.y_field_m)
    return None


def _actual_events(switches: list[Any], events: list[ValveEvent], boom: Boom) -> list[ValveEvent]:
    """The simulated driver's switches (``ValveSwitch``) as events at the times the valves really switched,
    with the frame and plant of the committed event each carried out (matched by nozzle, action and command
    time); a close sent to every valve (end of run, fault) takes the plant of the nozzle's pulse and the last
    frame."""
    last_frame = max((e.frame for e in events), default=0)
    by_kind: dict[tuple[int, str], list[ValveEvent]] = {}
    for e in events:
        by_kind.setdefault((e.nozzle, e.action), []).append(e)
    pulse: dict[int, int] = {}
    out = []
    for sw in switches:
        action = "open" if sw.open else "close"
        planned = sw.command_t_s + boom.latency_s(sw.open)
        same = [e for e in by_kind.get((sw.nozzle, action), []) if abs(e.t_s - planned) < 1e-6]
        frame, pid = (same[0].frame, same[0].plant_id) if same else (last_frame, pulse.get(sw.nozzle, -1))
        if sw.open:
            pulse[sw.nozzle] = pid
        out.append(ValveEvent(sw.t_s, frame, sw.nozzle, pid, action))
    return sorted(out, key=lambda e: (e.t_s, e.nozzle))


def _write_events_csv(path: Path, events: list[ValveEvent]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w") as fh:
        fh.write("t_s,frame,nozzle,plant_id,action\n")
        for e in events:
            fh.write(f"{e.t_s:.6f},{e.frame},{e.nozzle},{e.plant_id},{e.action}\n")
    tmp.replace(path)


def _redact(url: str) -> str:
    if "@" in url and "://" in url:
        scheme, rest = url.split("://", 1)
        creds, host = rest.rsplit("@", 1)
        return f"{scheme}://{creds.split(':', 1)[0]}@{host}"
    return url


__all__ = ["SprayFrame", "SprayResult", "ValveCommand", "run_spray"]
