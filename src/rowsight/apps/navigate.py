"""``rowsight navigate --sim``: follow a simulated corridor closed loop from one front camera.

Each control step the simulator renders the forward camera at the robot's true pose
(:class:`~rowsight.sim.corridor.CorridorWorld`), the :class:`~rowsight.nav.navigator.RowNavigator` turns the
frame into a steering command, and a unicycle model (:class:`~rowsight.nav.unicycle.UnicycleModel`) drives the
robot by it. The supervisor rule of :mod:`rowsight.eval.nav` applies: when the robot leaves the corridor
(|offset| > 0.2 m) or touches a stalk, or stands still longer than ``stuck_after_s``, it is re-placed on the
centre line and the navigator restarts; each such episode is an intervention.

Writes ``nav.csv`` (every step), ``truth.txt`` and ``vo.txt`` (TUM, the robot's true and VO poses),
``metrics.json``, ``report.html`` and ``navigate.mp4``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from rowsight.apps.common import Progress, no_progress, write_json
from rowsight.apps.navigate_config import NavRunConfig, load_navigate_settings
from rowsight.apps.result_sinks import navigate_results
from rowsight.core.errors import InputError
from rowsight.core.trajectory import Trajectory
from rowsight.core.transforms import Pose2D, Transform3D
from rowsight.eval.nav import NavMetrics, evaluate_nav_table, read_nav_table, write_nav_table
from rowsight.eval.row_estimates import evaluate_row_estimates
from rowsight.io.overlay import FrameResults
from rowsight.io.row_table import read_row_table
from rowsight.io.tum import write_tum
from rowsight.nav.control import SteeringCommand
from rowsight.nav.navigator import NavStep, RowNavigator
from rowsight.nav.unicycle import UnicycleModel


@dataclass
class NavRunResult:
    """What a closed-loop run produced."""

    out_dir: Path
    seed: int
    metrics: NavMetrics
    seconds: float
    frames: int
    controller: str
    ms_per_frame: dict[str, float]
    stopped_by_console: str | None = None

    def summary(self) -> str:
        m = self.metrics
        per = ", ".join(f"{k} {v:.1f}" for k, v in self.ms_per_frame.items())
        return "\n".join([
            f"navigate seed {self.seed} ({self.controller}): {m.summary()}",
            *([f"  stopped by the console: {self.stopped_by_console}"] if self.stopped_by_console else []),
            f"  estimate vs truth: offset {100 * m.est_lateral_rmse_m:.1f} cm, heading {m.est_heading_rmse_deg:.2f} "
            f"deg RMSE; {self.frames} frames in {self.seconds:.0f} s (ms per frame: {per})",
            f"  → {self.out_dir / 'nav.csv'}, {self.out_dir / 'metrics.json'}, {self.out_dir / 'report.html'}",
        ])


class _LedgerLink:
    """A navigate run's link to the ledger that ``rowsight console`` shows: the row filter's row-lost alarm is
    recorded on its rising edge, and the console's stop (field-wide) halts the robot.

    Args:
        url: Ledger URL (:func:`rowsight.act.ledger.open_ledger`).
        field: The field whose console controls apply, and where alarms are recorded.
    """

    def __init__(self, url: str, field: str) -> None:
        from rowsight.act.ledger import ControlWatch, open_ledger

        self.ledger = open_ledger(url)
        self.field = field
        self.watch = ControlWatch(self.ledger, field)
        self._alarm = False

    def step(self, t_s: float, step: NavStep, s_m: float) -> bool:
        """Record a new row-lost alarm; whether the console has the field stopped."""
        if step.alarm and not self._alarm:
            self.ledger.record_event("alarm", "row_lost", field=self.field,
                                     detail=f"navigate: t {t_s:.2f} s, {s_m:.2f} m along the row")
        self._alarm = step.alarm
        self.watch.poll()
        return self.watch.stopped

    def close(self) -> None:
        self.ledger.close()


class _Log:
    """Per-step columns of nav.csv, the poses for the TUM files, and the timings."""

    def __init__(self) -> None:
        self.cols: dict[str, list[float]] = {k: [] for k in (
            "t_s", "x_m", "y_m", "yaw_rad", "true_offset_m", "true_heading_rad", "est_offset_m", "est_heading_rad",
            "confidence", "row_lost", "v_mps", "omega_radps", "clearance_m", "intervention")}
        self.s_m: list[float] = []
        self.vo: list[tuple[float, Pose2D]] = []
        self.timings: dict[str, list[float]] = {}
        self.stopped_by: str | None = None  # why the console's stop ended the run, if it did

    def add(self, t_s: float, pose: Pose2D, truth: Any, clearance_m: float, step: NavStep, intervention: bool
            ) -> None:
        st = step.state
        est_ok = not st.row_lost_alarm
        for key, value in (("t_s", t_s), ("x_m", pose.x_m), ("y_m", pose.y_m), ("yaw_rad", pose.yaw_rad),
                           ("true_offset_m", truth.offset_m), ("true_heading_rad", truth.heading_rad),
                           ("est_offset_m", st.offset_m if est_ok else math.nan),
                           ("est_heading_rad", st.heading_rad if est_ok else math.nan),
                           ("confidence", st.confidence), ("row_lost", float(step.alarm)),
                           ("v_mps", step.command.v_mps), ("omega_radps", step.command.omega_radps),
                           ("clearance_m", clearance_m), ("intervention", float(intervention))):
            self.cols[key].append(float(value))
        self.s_m.append(float(truth.s_m))
        if step.vo_pose is not None:
            self.vo.append((t_s, step.vo_pose))
        for k, v in step.timings_ms.items():
            self.timings.setdefault(k, []).append(v)


def sim_world(seed: int, distance_m: float, overrides: dict[str, Any], width_px: int) -> Any:
    """The simulated corridor :func:`run_navigate` drives for *seed* and *distance_m* with the config's
    ``corridor`` *overrides* and ``run.width_px`` (benches read its truth, e.g. where the obstacle stands)."""
    from rowsight.core.config import from_mapping
    from rowsight.sim.corridor import CorridorConfig, CorridorWorld

    length = distance_m + 15.0
    base = {"row_length_m": (length, length), "obstacle_probability": 0.0,
            "width_px": width_px, "height_px": width_px * 3 // 4}
    cfg = from_mapping(CorridorConfig, {**base, **overrides}, "navigate corridor")
    return CorridorWorld.generate(seed, cfg)


def _start_pose(world: Any, in_row: bool) -> Pose2D:
    if not in_row:
        return world.start_pose()
    return _centre_pose(world, float(world.entrance_s_m))


def _centre_pose(world: Any, s_m: float) -> Pose2D:
    xy, yaw = world.line.at(np.array([s_m]))
    return Pose2D(float(xy[0, 0]), float(xy[0, 1]), float(yaw[0]))


def _replace_on_centre(world: Any, s_m: float, step_m: float = 0.1) -> Pose2D:
    """The supervisor's re-placement: on the centre line at *s_m*, or the first place after it clear of every
    stalk and the obstacle (an obstacle across the corridor is passed, as a person lifting the robot would)."""
    pose = _centre_pose(world, s_m)
    while world.clearance_m(pose) < 0 and s_m < float(world.exit_s_m):
        s_m += step_m
        pose = _centre_pose(world, s_m)
    return pose


def run_navigate(out: str | Path, *, seed: int = 0, distance_m: float = 100.0, controller: str | None = None,
                 config_path: str | Path | None = None, json_out: str | Path | None = None, video: bool = True,
                 progress: Progress = no_progress, on_frame: Callable[[FrameResults], None] | None = None,
                 ledger: str | None = None, field: str = "default") -> NavRunResult:
    """Drive *distance_m* metres along a simulated row closed loop and score it.

    Args:
        out: Run folder (created; earlier files of a run are replaced).
        seed: The simulated field (layout, look, camera mount).
        distance_m: Metres to drive along the row (> 0); the row is made long enough.
        controller: ``pid``, ``pure-pursuit`` or ``mpc`` (``None``: the config's).
        config_path: YAML with ``navigator``, ``unicycle``, ``run``, ``corridor`` sections.
        json_out: Also write the metrics here.
        video: Write ``navigate.mp4``.
        progress: ``progress(done_m, total_m)`` callback.
        on_frame: A sink given each frame's image, the rows seen, the robot's true field pose, the fused row
            estimate and the steering command (a bag, the live view).
        ledger: A ledger URL shared with ``rowsight console``: row-lost alarms are recorded in *field*, and the
            console's stop of *field* halts the robot; the simulated run then ends (nobody is there to restart
            it), saying so in :attr:`NavRunResult.stopped_by_console`.
        field: The ledger's field.

    Raises:
        InputError: A non-positive distance; a bad config (one line naming the file and key).
    """
    if not (math.isfinite(distance_m) and distance_m > 0):
        raise InputError("--distance", "a positive number of metres", repr(distance_m))
    settings = load_navigate_settings(config_path)
    nav_cfg = settings.navigator
    if controller is not None:
        nav_cfg = replace(nav_cfg, controller=controller)
    run_cfg = settings.run
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    world = sim_world(seed, distance_m, settings.corridor, run_cfg.width_px)
    navigator = RowNavigator(world.camera, nav_cfg)
    model = UnicycleModel.from_config(replace(settings.unicycle, seed=seed))
    link = _LedgerLink(ledger, field) if ledger is not None else None
    t0 = time.perf_counter()
    try:
        log = _drive(world, navigator, model, run_cfg, distance_m, out_dir if video else None, progress, on_frame,
                     link)
    finally:
        if link is not None:
            link.close()
    seconds = time.perf_counter() - t0
    write_nav_table(out_dir / "nav.csv", log.cols)
    metrics = evaluate_nav_table(read_nav_table(out_dir / "nav.csv"), lateral_limit_m=run_cfg.lateral_limit_m)
    _write_trajectories(out_dir, log)
    ms = {k: float(np.mean(v)) for k, v in log.timings.items()}  # mean: a stage run every other frame counts half
    doc = {"seed": seed, "controller": nav_cfg.controller, "detector": nav_cfg.detector,
           "distance_requested_m": distance_m, **metrics.as_dict(), "ms_per_frame_mean": ms,
           "wall_s": seconds, "frames": len(log.s_m)}
    write_json(out_dir / "metrics.json", doc)
    if json_out is not None:
        write_json(json_out, doc)
    from rowsight.apps.navigate_report import write_navigate_report

    write_navigate_report(out_dir / "report.html", log.cols, log.s_m, log.vo, metrics, doc)
    return NavRunResult(out_dir, seed, metrics, seconds, len(log.s_m), nav_cfg.controller, ms, log.stopped_by)


def _drive(world: Any, navigator: RowNavigator, model: UnicycleModel, run_cfg: NavRunConfig, distance_m: float,
           video_dir: Path | None, progress: Progress, on_frame: Callable[[FrameResults], None] | None = None,
           link: _LedgerLink | None = None) -> _Log:
    """The closed loop itself."""
    from rowsight.apps.navigate_report import NavVideo

    rng = np.random.default_rng(world.seed + 7919)
    log = _Log()
    pose = _start_pose(world, run_cfg.start_in_row)
    driven, t, stopped_s = 0.0, 0.0, 0.0
    vib = math.radians(run_cfg.vibration_deg)
    sink = NavVideo(video_dir / "navigate.mp4", fps=1.0 / run_cfg.dt_s) if video_dir is not None else None
    try:
        for _ in range(run_cfg.max_steps):
            r0 = time.perf_counter()
            frame = world.render(pose, pitch_rad=float(rng.normal(0, vib)), roll_rad=float(rng.normal(0, vib)))
            log.timings.setdefault("render (simulator)", []).append(1e3 * (time.perf_counter() - r0))
            step = navigator.step(frame.image_bgr, t)
            truth = world.truth(pose)
            clearance = float(world.clearance_m(pose))
            stopped_s = stopped_s + run_cfg.dt_s if step.command.stop else 0.0
            violating = abs(truth.offset_m) > run_cfg.lateral_limit_m or clearance < 0
            stuck = truth.in_row and stopped_s > run_cfg.stuck_after_s and not step.exited
            log.add(t, pose, truth, clearance, step, violating or stuck)
            if link is not None and link.step(t, step, float(truth.s_m)):
                log.stopped_by = f"at t {t:.2f} s, {float(truth.s_m):.2f} m along the row (the robot halted)"
                break
            if on_frame is not None:
                on_frame(navigate_results(len(log.s_m), t, frame.image_bgr, pose, step))
            if sink is not None:
                sink.write(frame.image_bgr, step, truth, log)
            if step.exited or driven >= distance_m or truth.s_m >= world.exit_s_m:
                break
            if violating or stuck:  # the supervisor re-places the robot on the centre line and restarts
                pose = _replace_on_centre(world, float(truth.s_m) + (0.3 if stuck else 0.0))
                navigator.reset(placed=True)
                model.reset()
                stopped_s = 0.0
            else:
                command = step.command
                new = model.step(pose, command if not command.stop else SteeringCommand.halt(command.reason),
                                 run_cfg.dt_s)
                driven += math.hypot(new.x_m - pose.x_m, new.y_m - pose.y_m)
                pose = new
            t += run_cfg.dt_s
            progress(int(driven), int(distance_m))
    finally:
        if sink is not None:
            sink.close()
    return log


def _write_trajectories(out_dir: Path, log: _Log) -> None:
    c = log.cols
    poses = [Pose2D(x, y, yaw) for x, y, yaw in zip(c["x_m"], c["y_m"], c["yaw_rad"], strict=True)]
    write_tum(Trajectory.from_matrices(c["t_s"], [Transform3D.from_pose2d(p) for p in poses], frame="field"),
              out_dir / "truth.txt")
    if log.vo:
        write_tum(Trajectory.from_matrices([t for t, _ in log.vo], [Transform3D.from_pose2d(p) for _, p in log.vo]),
                  out_dir / "vo.txt")


def evaluate_run(run: str | Path, json_out: str | Path | None = None, report: str | Path | None = None,
                 command: str = "") -> str:
    """``rowsight eval nav RUN``: score a run folder's ``nav.csv``; returns the summary line. With *report*, also
    write the HTML report there (*command*: the command line it shows)."""
    p = Path(run)
    table = read_nav_table(p / "nav.csv" if p.is_dir() else p)
    metrics = evaluate_nav_table(table)
    if json_out is not None:
        write_json(json_out, metrics.as_dict())
    if report is not None:
        from rowsight.apps.eval_reports import write_nav_report

        write_nav_report(report, table, metrics, run=p, command=command)
    return metrics.summary()


def evaluate_row_table(pred: str | Path, gt: str | Path, json_out: str | Path | None = None,
                       report: str | Path | None = None, command: str = "") -> str:
    """``rowsight eval rows PRED --gt SEQ``: heading and offset RMSE of a row table against a sequence's truth
    (with *report*, also the HTML report showing *command*)."""
    g = Path(gt)
    truth_path = g / "truth.csv" if g.is_dir() else g
    p = Path(pred)
    pred_table, truth = read_row_table(p / "rows.csv" if p.is_dir() else p), read_row_table(truth_path)
    metrics = evaluate_row_estimates(pred_table, truth)
    if json_out is not None:
        write_json(json_out, metrics.as_dict())
    if report is not None:
        from rowsight.apps.eval_reports import write_row_table_report

        write_row_table_report(report, pred_table, truth, metrics, pred_path=p, gt=g, command=command)
    return metrics.summary()
