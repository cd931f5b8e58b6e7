"""``FertilizeCycle``: one ledger run over several stops, each stop's plan plant by plant, claim before spray.

**Ledger mapping** (through :class:`rowsight.act.claims.ClaimRun`): treatment ``kind="fertilize"``,
``nozzle`` = :data:`NOZZLE`, ``dose_ml`` = the planned dose; plants are
:class:`~rowsight.act.ledger.PlantRecord` in the **field frame** (the targets' ``xy_field_m``), so the
ledger's position rule holds across stops and runs; every commit carries the stop's ``T_field_robot``. The
valve's open and close commands are :class:`~rowsight.act.ledger.ValveEvent` s at their command times
(the spray itself starts and stops ``valve_latency_s`` later). ``frame`` is a step number.

**Per stop** (:meth:`FertilizeCycle.run_stop`): the plan is committed with its plants (first time only: a
resumed stop uses the plan stored in the checkpoint), then for each plant in order: the transit leg is
planned from where the arm is (a plant whose leg fails is skipped, unclaimed); a plant the ledger already
holds at its field position is skipped ("already fertilized"); the claim is committed (durable) **before**
the arm moves to it and the valve opens; the leg and the circle are one trajectory with the valve commands
in it; the result (``"sprayed"`` with the open and close events, or ``"failed"`` on a fault) is committed
after the circle. After the last plant the arm goes home and the stop is marked done.

**Crashes.** Every commit's checkpoint holds every stored stop's plan and every plant's state, so a run
killed at any point resumes by name (:meth:`FertilizeCycle.open`): the valve is commanded closed first,
claims left ``"planned"`` are marked ``"failed"`` ("claimed before the crash") and never repeated, plants
sprayed are not repeated, and the remaining plants of an unfinished stop continue.

**Faults.** A driver fault closes the valve, stops the arm, records ``"failed"`` and ends the stop with
``stopped=True``; the run stays open (resume it after fixing the fault).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rowsight.act.claims import ClaimRun, Pose
from rowsight.act.fertilize.arm import ArmModel
from rowsight.act.fertilize.config import FertilizeConfig
from rowsight.act.fertilize.driver import ArmDriver
from rowsight.act.fertilize.plan import FertilizePlan, FertilizeTarget, PlannedPlant, transit
from rowsight.act.ledger import Ledger, PlantRecord
from rowsight.core.transforms import Pose2D

KIND = "fertilize"
#: The ledger's nozzle index of the arm's nozzle.
NOZZLE = 0
CHECKPOINT_VERSION = 1
CRASH_REASON = "claimed before the crash: may or may not have been fertilized"
STOP_DONE = "stop done — move the robot to the next stop"


@dataclass
class PlantOutcome:
    """What happened to one planned plant.

    Attributes:
        plant_id: The plant.
        state: ``"sprayed"``, ``"failed"``, ``"skipped"`` or ``"pending"`` (never reached after a fault).
        reason: Why (empty when sprayed).
        dose_ml: Planned dose (ml).
        open_cmd_s, close_cmd_s: Driver times of the valve commands (``None``: not sent).
        restored: Read back from an earlier invocation's checkpoint.
    """

    plant_id: int
    state: str = "pending"
    reason: str = ""
    dose_ml: float = 0.0
    open_cmd_s: float | None = None
    close_cmd_s: float | None = None
    restored: bool = False


@dataclass
class StopResult:
    """One stop: the outcome of every planned plant (plan order), counts, and whether a fault stopped it."""

    stop: int
    plan: FertilizePlan
    outcomes: list[PlantOutcome] = field(default_factory=list)
    stopped: bool = False
    message: str = ""
    resumed: bool = False

    def count(self, state: str) -> int:
        return sum(1 for o in self.outcomes if o.state == state)


class FertilizeCycle:
    """One fertilizing run over several stops (module docs).

    Args:
        ledger: The open ledger.
        run_name: Run name (resumed when it exists in *field*).
        field: Field name (positions are field-frame: one field per field).
        arm: The arm model (transit legs are planned at run time from where the arm is).
        driver: The arm's driver.
        config: The configuration (``None``: the defaults).
        meta: Extra run meta (e.g. ``{"source": scene path}``; a resumed run must name the same source).
        after_commit: Called with each committed step number (tests, live views).
    """

    def __init__(self, ledger: Ledger, run_name: str, field: str, arm: ArmModel, driver: ArmDriver,
                 config: FertilizeConfig | None = None, *, meta: dict[str, Any] | None = None,
                 after_commit: Callable[[int], None] | None = None) -> None:
        self.ledger, self.field, self.arm, self.driver = ledger, field, arm, driver
        self.config = config if config is not None else FertilizeConfig()
        self.meta = {"app": "fertilize", "kind": KIND, **(meta or {})}
        self.claims = ClaimRun(ledger, run_name, field, KIND, checkpoint=self._checkpoint,
                               version=CHECKPOINT_VERSION, clock=driver.now_s, tool=NOZZLE,
                               after_commit=after_commit)
        self._stops: dict[str, dict[str, Any]] = {}
        self._states: dict[str, dict[str, Any]] = {}
        self.resumed = False
        self.crashed: tuple[int, ...] = ()
        self._opened = False

    def _checkpoint(self) -> dict[str, Any]:
        return {"version": CHECKPOINT_VERSION, "stops": self._stops, "plants": self._states}

    def _set(self, pid: int, state: str, reason: str = "", **extra: Any) -> None:
        self._states[str(pid)] = {"state": state, "reason": reason, **extra}

    # ------------------------------------------------------------------ run
    def open(self) -> bool:
        """Open or resume the run (module docs); returns whether it was resumed.

        Raises:
            InputError: A resumed run whose checkpoint is not a fertilize checkpoint of this version.
        """
        opened = self.claims.open(self.meta)
        self._opened, self.resumed = True, opened.resumed
        if opened.resumed:
            ck = opened.checkpoint or {}
            self._stops = {str(k): dict(v) for k, v in ck.get("stops", {}).items()}
            self._states = {str(k): dict(v) for k, v in ck.get("plants", {}).items()}
            self.driver.valve(False)  # a killed process may have left it open
            self.crashed = self.claims.settle_crashed()
            for pid in self.crashed:
                self._set(pid, "failed", CRASH_REASON)
            if self.crashed:
                self.claims.commit()  # the crashed plants' states into the checkpoint
        return opened.resumed

    def stored_plan(self, stop: int) -> FertilizePlan | None:
        """The plan of *stop* stored by an earlier invocation (a resumed stop runs it), or ``None``."""
        s = self._stops.get(str(stop))
        return FertilizePlan.from_dict(s["plan"], f"run {self.claims.run_name!r} stop {stop}") if s else None

    def stop_done(self, stop: int) -> bool:
        return bool(self._stops.get(str(stop), {}).get("done", False))

    def is_treated(self, target: FertilizeTarget) -> bool:
        """Whether the ledger holds a fertilized plant at *target*'s field position (any run, this one too)."""
        x, y = target.xy_field_m
        return self.ledger.treated_at(self.field, KIND, float(x), float(y), float(target.radius_m))

    def finish(self) -> None:
        """Mark the run finished (after the last stop)."""
        self.claims.finish()

    def run_stop(self, plan: FertilizePlan, T_field_robot: Pose2D) -> StopResult:
        """Fertilize one stop (module docs). A stop already stored uses the stored plan instead of *plan*.

        An exception on the way (a ledger write error, a driver that raises) closes the valve and stops the
        arm (best effort) and propagates; the run resumes like after a crash.
        """
        if not self._opened:
            self.open()
        try:
            return self._run_stop(plan, T_field_robot)
        except BaseException:
            for call in (lambda: self.driver.valve(False), self.driver.stop):
                try:
                    call()
                except Exception:  # the driver broke too: the original error matters more
                    pass
            raise

    def _run_stop(self, plan: FertilizePlan, T_field_robot: Pose2D) -> StopResult:
        pose: Pose = (T_field_robot.x_m, T_field_robot.y_m, T_field_robot.yaw_rad)
        stored = self.stored_plan(plan.stop)
        res = StopResult(plan.stop, stored or plan, resumed=stored is not None)
        plan = res.plan
        if stored is None:
            self._stops[str(plan.stop)] = {"plan": plan.to_dict(), "done": False, "pose": list(pose)}
            f, t = self.claims.step + 1, self.driver.now_s()
            self.claims.commit(pose, plants=tuple(_record(p.target, f, t) for p in plan.plants))
        stop_msg = ""
        for p in plan.plants:
            st = self._states.get(str(p.target.plant_id))
            if st is not None and st["state"] in ("sprayed", "failed", "skipped"):
                res.outcomes.append(PlantOutcome(p.target.plant_id, st["state"], st.get("reason", ""),
                                                 p.path.dose_ml, restored=True))
                continue
            if stop_msg:
                res.outcomes.append(PlantOutcome(p.target.plant_id, dose_ml=p.path.dose_ml))
                continue
            out = self._plant(plan, p, pose)
            res.outcomes.append(out)
            if out.state == "failed":
                stop_msg = f"safe stop at plant {p.target.plant_id} ({out.reason})"
        if not stop_msg:
            leg = transit(self.arm, self.driver.joints(), plan.home_q_rad, plan.travel_z_m, plan.canopies,
                          self.config)
            back = self.driver.follow(leg.t_s, leg.q_rad) if not leg.reason else None
            if back is not None and not back.ok:
                self.driver.stop()
                stop_msg = f"safe stop going home ({back.reason})"
            elif leg.reason:
                stop_msg = f"no safe way home: {leg.reason}"
        if not stop_msg:
            self._stops[str(plan.stop)]["done"] = True
            self.claims.commit(pose)
        res.stopped, res.message = bool(stop_msg), stop_msg or STOP_DONE
        return res

    def _plant(self, plan: FertilizePlan, p: PlannedPlant, pose: Pose) -> PlantOutcome:
        pid, dose = p.target.plant_id, p.path.dose_ml
        out = PlantOutcome(pid, dose_ml=dose)
        leg = transit(self.arm, self.driver.joints(), p.q_rad[0], plan.travel_z_m, plan.canopies, self.config)
        why = leg.reason or ("already fertilized" if self.is_treated(p.target) else "")
        if not why:
            self._set(pid, "claimed")
            if not self.claims.claim(_record(p.target, 0, 0.0), dose, pose):
                why = "claim rejected: already fertilized"
        if why:
            out.state, out.reason = "skipped", why
            self._set(pid, "skipped", why)
            self.claims.commit(pose)
            return out
        lat = self.config.valve_latency_s
        t_leg = leg.duration_s
        ts = np.concatenate([leg.t_s, t_leg + p.path.t_s[1:]])
        qs = np.concatenate([leg.q_rad, p.q_rad[1:]])
        t_open, t_close = t_leg - lat, t_leg + p.path.duration_s - lat
        t0 = self.driver.now_s()
        moved = self.driver.follow(ts, qs, [(t_open, True), (t_close, False)])
        events: list[tuple[float, str]] = []
        if moved.ok:
            out.state, out.open_cmd_s, out.close_cmd_s = "sprayed", t0 + t_open, t0 + t_close
            events = [(t0 + t_open, "open"), (t0 + t_close, "close")]
        else:
            self.driver.valve(False)
            self.driver.stop()
            out.state, out.reason = "failed", moved.reason
            if moved.t_s >= t0 + t_open:  # the valve was opened: record it and its closing
                out.open_cmd_s, out.close_cmd_s = t0 + t_open, self.driver.now_s()
                events = [(out.open_cmd_s, "open"), (max(out.close_cmd_s, out.open_cmd_s), "close")]
        self._set(pid, out.state, out.reason, dose_ml=dose)
        self.claims.result(pid, True, out.state == "sprayed", events, pose)
        return out


def _record(t: FertilizeTarget, frame: int, t_s: float) -> PlantRecord:
    r = float(t.radius_m) if math.isfinite(t.radius_m) else 0.0
    return PlantRecord(t.plant_id, float(t.xy_field_m[0]), float(t.xy_field_m[1]), r, t.class_id, frame, frame,
                       t_s, t_s)
