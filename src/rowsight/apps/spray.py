"""The spray application: feed → tracker → planner → treatment session → valves, plus sinks; resumable.

A short composition over :mod:`rowsight.io.feed` (frames, detections, odometry), a resumable tracker
(:class:`~rowsight.track.base.ResumableTracker`), the spray planner and
:class:`~rowsight.act.session.TreatmentSession`, which owns the order that makes a crash safe: the claims of a
frame are committed to the ledger **before** any valve command goes out (frames are grouped into one commit
until a command is due), and only committed commands are sent.

A process killed at any point therefore leaves a ledger that is consistent on its own; run again with the
same ledger and run name, it resumes after the last committed frame with the checkpointed state (the tracker
restored exactly and primed with the last committed frame's image), so the rest of the run is what an
uninterrupted run would have done: no plant sprayed twice (the ledger refuses a second claim in any case),
no treatment record lost. Every exit path — success, a ledger write error, Ctrl-C, SIGTERM, a crash in a
sink — closes every valve. ``valve_events.csv`` is written from the ledger at the end, so it holds every
committed event of every attempt. With the simulated driver, ``valve_actual.csv`` (same columns) holds when
its valves really switched (latency and jitter included), for an invocation that ran the whole sequence.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rowsight.act.drivers import SafeValveBank, SimulatedDriver, ValveDriver, create_driver
from rowsight.act.ledger import Ledger, ValveEvent, open_ledger
from rowsight.act.session import CommitGrouping, PlanStepLike, Shutdown, ToolFor, TreatmentSession
from rowsight.act.spray import Boom, SprayPlanner, ValveCommand, default_boom, load_boom, save_boom
from rowsight.apps.common import (
    FEED_PREFETCH,
    Progress,
    Warn,
    build_detector,
    build_tracker,
    no_progress,
    resolve_camera,
    warn_user,
    write_json,
)
from rowsight.apps.settings import build_component
from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.core.errors import ConfigError, InputError
from rowsight.core.files import write_text_atomic
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D
from rowsight.eval.spray import ACTUAL_EVENTS_FILE
from rowsight.io.bags.source import BagTopics
from rowsight.io.feed import FrameDetector, FrameFeed
from rowsight.io.odometry import read_odometry_csv
from rowsight.track.base import ResumableTracker, check_tracker
from rowsight.track.fieldmap.config import LifecycleConfig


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
    commits: int = 0
    untreated_while_stopped: list[int] = field(default_factory=list)

    def summary(self) -> str:
        start = f"resumed after frame {self.resumed_from}, " if self.resumed_from is not None else ""
        faults = f"; driver fault: {self.faults[0]}" if self.faults else ""
        stopped = (f"; {len(self.untreated_while_stopped)} plants left untreated while the console had spraying "
                   "stopped" if self.untreated_while_stopped else "")
        return (f"run '{self.run_name}': {start}{self.frames} frames, {self.claimed} plants claimed, "
                f"{self.sprayed} sprayed, {self.events} valve events → {self.out_dir / 'valve_events.csv'}"
                f"{faults}{stopped}")


@dataclass(frozen=True)
class SprayFrame:
    """What a sink sees after each frame of :func:`run_spray` (its commands committed and sent; ``detections``:
    the frame's detections the tracker was given)."""

    frame: int
    t_s: float
    image: np.ndarray | None
    tracks: Tracks
    step: PlanStepLike
    open_nozzles: dict[int, int]
    treated: frozenset[int]
    faulted: bool
    T_field_robot: Pose2D | None = None
    detections: Detections | None = None


def _nearest_nozzle(boom: Boom, xy_robot: tuple[float, float]) -> int:
    g = boom.geometry()  # (N, 5): index, x, y, length, width
    k = int(np.argmin(np.hypot(g[:, 1] - xy_robot[0], g[:, 2] - xy_robot[1])))
    return int(g[k, 0])


def boom_tool_for(boom: Boom) -> ToolFor:
    """The session's claim details for a spray boom: the nozzle nearest the plant and a 0.1 s pulse's dose
    at the current speed (millilitres)."""

    def tool_for(pid: int, xy_robot: tuple[float, float], step: PlanStepLike) -> tuple[int, float]:
        return _nearest_nozzle(boom, xy_robot), boom.flow_ml_per_s * (0.1 / max(abs(step.speed_mps), 0.1))

    return tool_for


def _valve_bank(driver: str | ValveDriver, options: dict[str, Any] | None, boom: Boom) -> SafeValveBank:
    if not isinstance(driver, str):
        return SafeValveBank(driver)
    opts = dict(options or {})
    if driver == "simulated":
        opts.setdefault("nozzles", boom.indices)
        opts.setdefault("open_latency_s", boom.valve_open_latency_s)
        opts.setdefault("close_latency_s", boom.valve_close_latency_s)
    return SafeValveBank(create_driver(driver, **opts))


def driver_options(driver: str, items: list[str] | tuple[str, ...] = (), port: str | None = None) -> dict[str, Any]:
    """Driver keyword arguments from ``KEY=VALUE`` strings (values read as YAML) and ``--port``, checked against
    the driver's config (unknown keys and wrong types are refused with one line).

    Raises:
        ConfigError: An item without ``=``, an unknown key, a bad value, or a port for a driver without one.
        UnknownNameError: An unknown driver.
    """
    from rowsight.act.drivers import DRIVERS
    from rowsight.core.config import from_mapping, parse_key_values

    cfg_cls = DRIVERS.config_class(driver)
    mapping = parse_key_values(items, "--driver-option")
    if port is not None:
        mapping["port"] = port
    if cfg_cls is None:
        return mapping
    if "port" in mapping and "port" not in {f.name for f in dataclasses.fields(cfg_cls)}:
        raise ConfigError(f"--port: the {driver} driver has no port (the serial driver has)")
    cfg = from_mapping(cfg_cls, mapping, where=f"--driver-option ({driver})")
    return {k: getattr(cfg, k) for k in mapping}


#: Ground speed assumed when checking that the boom leaves the pipeline time to react (m/s): a plant must
#: reach a nozzle no sooner than this speed × (frames to confirm a plant / frame rate + valve open latency)
#: after it enters the image. Raising it refuses booms mounted closer behind the camera.
REACTION_SPEED_MPS = 1.0
#: Frames the tracker needs before it reports a plant (fieldmap's default ``lifecycle.min_hits``).
REACTION_FRAMES = LifecycleConfig().min_hits


def _reaction_distance_m(boom: Boom, feed: FrameFeed) -> float:
    """Ground distance a plant travels between entering the image and a valve's spray reaching it (m)."""
    return REACTION_SPEED_MPS * (REACTION_FRAMES / feed.frame_rate_hz + boom.valve_open_latency_s)


def _resumable_tracker(name: str, feed: FrameFeed, camera: Camera | None, config: str | Path | None
                       ) -> ResumableTracker:
    check_tracker(name, images=feed.reads_images, purpose="spray", field_pose=True, resumable=True)
    trk = build_tracker(name, camera, config)
    if not isinstance(trk, ResumableTracker):  # a registration that declares more than it implements
        raise ConfigError(f"tracker {name!r} is declared resumable but lacks state_dict/load_state_dict/prime/"
                          "last_pose")
    return trk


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
    driver: str | ValveDriver = "simulated",
    driver_options: dict[str, Any] | None = None,
    progress: Progress = no_progress,
    after_commit: Callable[[int], None] | None = None,
    on_frame: Callable[[SprayFrame], None] | None = None,
    assume_camera: str | None = None,
    detector: str | FrameDetector | None = None,
    config: str | Path | None = None,
    grouping: CommitGrouping | None = None,
    warn: Warn = warn_user,
    prefetch: int = FEED_PREFETCH,
    topics: BagTopics | None = None,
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
        tracker: Registered tracker name; it must be resumable and keep a field pose (``fieldmap``); others
            are refused with one line.
        nozzles: Boom YAML (default: ``configs/nozzles.yaml``).
        run_name: Name of the run in the ledger (default: the source folder's name). Running again with the
            same name resumes it.
        field_name: The ledger's field: a plant is treated at most once per kind in a field.
        detections: MOTChallenge detections to use instead of the detector.
        odometry: Wheel odometry CSV.
        camera: Calibration YAML or :class:`Camera` (default: the sequence's ``calib.yaml``); a malformed one
            is refused.
        use_images: Give images to the tracker (image ego-motion) when the source has them.
        driver: Valve driver name (``simulated``, ``gpio``, ``serial``) or a driver instance.
        driver_options: Keyword arguments of the driver (``port`` for ``serial``). The simulated driver's
            latencies default to the boom's (valves that behave as configured); give ``open_latency_s``,
            ``close_latency_s``, ``jitter_s`` to simulate others.
        after_commit: Called with each committed frame number (tests and live views).
        on_frame: A sink called after each frame's valve commands were sent (overlays, live views).
        assume_camera: ``"HEIGHT_M,FOCAL_PX"`` of a downward camera to assume when there is no calibration;
            without either the run is refused (a sprayer never acts on guessed geometry).
        detector: Detector name or instance when there is no detection file (default ``crops``).
        config: YAML in the layout of ``configs/default.yaml`` (tracker and detector keys).
        grouping: Commit grouping bounds (default :class:`CommitGrouping`).
        warn: Receives visible warnings (an assumed camera).
        prefetch: Frames the feed decodes and detects ahead of the tracker, in two worker threads (0: none).
        topics: A ROS bag source's topics (image, depth, odometry); the bag's CameraInfo with a ``/tf_static``
            chain to the robot is its camera when *camera* is not given (intrinsics alone are not enough to act).

    Raises:
        InputError: Bad input (source, calibration, ledger, an old checkpoint), before any valve moves.
        ConfigError: A tracker that cannot drive a sprayer.
    """
    src, out = Path(source), Path(out_dir)
    boom = nozzles if isinstance(nozzles, Boom) else (default_boom() if nozzles is None else load_boom(nozzles))
    odo = read_odometry_csv(odometry) if odometry is not None else None
    feed = FrameFeed(src, detections, odometry=odo, use_images=use_images, prefetch=prefetch, topics=topics)
    cam = resolve_camera(src, feed, camera, assume_camera, acts=True, warn=warn).camera
    trk = _resumable_tracker(tracker, feed, cam, config)
    if feed.needs_detector:
        feed.detector = build_detector(detector, cam, config)
    if cam is not None:  # a nozzle the plants reach before the camera sees them would spray nothing, silently
        boom.check_camera_footprint(cam.footprint_robot_m(), reaction_distance_m=_reaction_distance_m(boom, feed),
                                    source=nozzles if isinstance(nozzles, str | Path) else "the boom")
    planner: SprayPlanner = build_component("planner", "spray", config, boom=boom)
    out.mkdir(parents=True, exist_ok=True)
    name = run_name or src.resolve().name
    bank = _valve_bank(driver, driver_options, boom)
    session: TreatmentSession | None = None
    shutdown = Shutdown(bank, lambda: session.last_t_s if session is not None else 0.0)
    with ExitStack() as stack:
        stack.callback(shutdown)  # whatever happens, also when the ledger cannot be opened
        ledger = stack.enter_context(open_ledger(ledger_url))
        stack.callback(shutdown)  # on the way out, the valves close before the ledger does
        run = ledger.open_run(name, field=field_name, meta={"source": str(src.resolve()), "tracker": tracker})
        session = TreatmentSession(ledger, run, field_name, planner.kind, planner=planner, actuator=bank,
                                   tracker=trk, tool_for=boom_tool_for(boom), grouping=grouping or
                                   CommitGrouping(), source=_redact(ledger_url), after_commit=after_commit)
        clock = str(odometry) if odometry is not None and not feed.reads_images else str(src)
        _spray_frames(feed, trk, session, use_images, on_frame, progress, clock)
        session.finish(1.0 / feed.frame_rate_hz)
        c = session.counts
        result = SprayResult(run.run_id, name, session.resumed_from, c.frames, c.claimed, c.sprayed, c.events,
                             out, list(c.faults), c.rejected, c.commits, list(c.untreated_while_stopped))
        _write_outputs(ledger, result, bank, boom, ledger_url, field_name)
    return result


def _spray_frames(feed: FrameFeed, trk: ResumableTracker, session: TreatmentSession, use_images: bool,
                  on_frame: Callable[[SprayFrame], None] | None, progress: Progress, clock: str) -> None:
    """The frame loop: track, then let the session plan, commit and act; then the sink. *clock* names where
    the frame times come from (the odometry file, or the source), for the message when they go backwards."""
    prime = session.begin()
    start = session.start_frame
    for item in feed.iter_from(start - 1 if prime is not None else start):
        if item.frame < start:  # the frame before the resume point: give the tracker its image back
            if use_images and item.image is not None and prime is not None:
                trk.prime(item.image, prime)
            session.note_primed(item.frame, item.t_s)
            continue
        if not item.t_s > session.last_t_s:
            raise InputError(clock, "frame times that increase",
                             f"{item.t_s:.6f} s at frame {item.frame} after {session.last_t_s:.6f} s")
        image = item.image if use_images else None
        tracks = trk.update(item.detections, image=image, odometry=item.odometry, t_s=item.t_s)
        outcome = session.step(item.frame, item.t_s, tracks, item.detections)
        if on_frame is not None:
            bank = session.actuator
            on_frame(SprayFrame(item.frame, item.t_s, item.image, tracks, outcome.step, bank.open_nozzles,
                                frozenset(session.own_ids), bank.faulted, trk.last_pose.T_field_robot,
                                item.detections))
        progress(session.counts.frames, feed.total_frames)


def _write_outputs(ledger: Ledger, result: SprayResult, bank: SafeValveBank, boom: Boom, ledger_url: str,
                   field_name: str) -> None:
    """valve_events.csv (from the ledger), valve_actual.csv (a simulated driver that saw it all),
    nozzles.yaml and spray_summary.json."""
    out = result.out_dir
    all_events = ledger.valve_events(result.run_id)
    _write_events_csv(out / "valve_events.csv", all_events)
    switches = bank.driver.switches if isinstance(bank.driver, SimulatedDriver) else None
    actual = out / ACTUAL_EVENTS_FILE
    if switches is not None and result.resumed_from is None:
        _write_events_csv(actual, _actual_events(switches, all_events, boom))
    else:  # only a driver that saw the whole run knows when its valves switched
        actual.unlink(missing_ok=True)
    save_boom(boom, out / "nozzles.yaml")
    treatments = ledger.treatments(run_id=result.run_id)
    write_json(out / "spray_summary.json", {
        "run": result.run_name, "run_id": result.run_id, "ledger": _redact(ledger_url), "field": field_name,
        "frames_this_invocation": result.frames, "resumed_from": result.resumed_from,
        "commits_this_invocation": result.commits,
        "treatments": len(treatments),
        "by_status": {s: sum(t.status == s for t in treatments) for s in ("planned", "sprayed", "failed")},
        "valve_events": len(all_events), "faults": result.faults, "rejected_claims": result.rejected,
        "untreated_while_stopped": result.untreated_while_stopped,
        "valve_actual": actual.name if actual.is_file() else None,
    })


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
    lines = ["t_s,frame,nozzle,plant_id,action\n"]
    lines += [f"{e.t_s:.6f},{e.frame},{e.nozzle},{e.plant_id},{e.action}\n" for e in events]
    write_text_atomic(path, "".join(lines), "the valve events")


def _redact(url: str) -> str:
    if "@" in url and "://" in url:
        scheme, rest = url.split("://", 1)
        creds, host = rest.rsplit("@", 1)
        return f"{scheme}://{creds.split(':', 1)[0]}@{host}"
    return url


__all__ = ["SprayFrame", "SprayResult", "ValveCommand", "run_spray"]
