"""``WeedingCycle``: one patch's targets through the state machine, recorded in the ledger, resumable.

**Ledger mapping.** The ledger was made for spraying; weeding uses it as follows (its schema is unchanged):

* treatment ``kind="weed"``, ``nozzle`` = :data:`GRIPPER_TOOL` (the gripper), ``dose_ml`` = 0;
* status ``"planned"`` = claimed, the jaws have not closed yet (or a crash came before the result commit);
  ``"sprayed"`` = **the tool acted on the plant**: grasped, lifted and released over a bin; ``"failed"`` = a
  fault after the claim (SAFE_STOP), or a claim found ``"planned"`` on resume (the process died between the
  claim and the result: the weed may or may not have been pulled, and it is never picked again);
* the grasp is a :class:`~rowsight.act.ledger.ValveEvent` on the gripper: ``"open"`` = jaws closed on the
  plant (the tool engaged, as a valve opens), ``"close"`` = jaws opened over the bin (disengaged);
* plants are :class:`~rowsight.act.ledger.PlantRecord` in the **gantry frame** (``x_field_m``/``y_field_m``
  are gantry x, y; radius = half the major diameter; the pose of every commit is 0, 0, 0). The ledger's
  cross-run identity rule compares positions within a field, so give **each patch its own field name**
  (e.g. ``"north/patch-07"``): two patches share gantry coordinates;
* ``frame`` is a step number: 1 = the plan (every plant, the plan in the checkpoint), then one commit per
  claim and one per target result.

**Claim before grasp.** A target's claim is committed (durable) before its descent; only a granted claim is
grasped; the result (``sprayed`` with both gripper events, or ``failed``) is committed after the release. The
checkpoint of every commit holds the plan and every target's state, so a run killed at any point (SIGKILL)
resumes by name: targets ``sprayed`` or skipped are not repeated, a target left ``planned`` is reported
"claimed before the crash" and marked ``failed`` — every weed is grasped at most once.

**The end.** After the last target the tool goes home, the run is finished and the operator message is
:data:`PATCH_DONE`. After a SAFE_STOP the run is left open (resume it after fixing the fault: the remaining
targets continue) and the message is the stop reason.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.act.claims import ClaimRun
from rowsight.act.ledger import Ledger, PlantRecord, ValveEvent
from rowsight.act.weeding.config import GantryConfig
from rowsight.act.weeding.fsm import Capture, State, TargetMachine, TargetOutcome, WristCheck
from rowsight.act.weeding.gantry.base import GantryDriver, GantryResult
from rowsight.act.weeding.motion import MotionModel
from rowsight.act.weeding.path import LegPlanner
from rowsight.act.weeding.picks import PickTarget
from rowsight.act.weeding.plan import PickPlan, safe_leg
from rowsight.core.plants import Plants

KIND = "weed"
#: The ledger's tool index of the gripper.
GRIPPER_TOOL = 0
CHECKPOINT_VERSION = 1
PATCH_DONE = "patch done — move the cart to the next patch"
CRASH_REASON = "claimed before the crash: may or may not have been pulled"


@dataclass(frozen=True)
class Grasp:
    """The jaws closed on a target: ``(target index in the plan, plant id, x, y, z metres, t_s seconds)``."""

    target_index: int
    plant_id: int
    x_m: float
    y_m: float
    z_m: float
    t_s: float


@dataclass
class CycleResult:
    """What one invocation of :meth:`WeedingCycle.run` did (restored targets included, marked so).

    Attributes:
        outcomes: One per plan target, in plan order (``restored`` ones come from the ledger of an earlier
            invocation; targets never reached after a SAFE_STOP stay PENDING).
        restored: Plant ids whose outcome was read back on resume.
        excluded: Weeds the plan left out, with reasons.
        picked, skipped, failed: Counts of DONE, SKIPPED, FAILED (+ SAFE_STOP) targets.
        total_time_s: Driver clock at the end of this invocation, seconds.
        weeds_per_min: Weeds picked by this invocation per minute of its clock.
        path: ``(K, 5)`` executed tool path ``(t_s, x, y, z, gripper_closed)`` from the driver's log when it keeps
            one (:attr:`SimulatedGantry.path <rowsight.act.weeding.gantry.SimulatedGantry.path>`); empty otherwise.
        grasps: Every grasp of this invocation.
        stopped: A SAFE_STOP ended the cycle.
        message: For the operator: :data:`PATCH_DONE` or the stop reason.
        resumed: The run existed (this invocation resumed it).
    """

    outcomes: list[TargetOutcome]
    restored: set[int]
    excluded: int
    picked: int = 0
    skipped: int = 0
    failed: int = 0
    total_time_s: float = 0.0
    weeds_per_min: float = 0.0
    path: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 5)))
    grasps: list[Grasp] = field(default_factory=list)
    stopped: bool = False
    message: str = ""
    resumed: bool = False


def _plant_records(plants: Plants, frame: int, t_s: float) -> tuple[PlantRecord, ...]:
    out = []
    for i in range(len(plants)):
        r = 0.5 * float(plants.max_diameter_m[i])
        out.append(PlantRecord(int(plants.ids[i]), float(plants.xyz_m[i, 0]), float(plants.xyz_m[i, 1]),
                               r if np.isfinite(r) else 0.0, int(plants.class_ids[i]), frame, frame, t_s, t_s))
    return tuple(out)


class WeedingCycle:
    """Runs a :class:`PickPlan` on a gantry, one target at a time, recorded in *ledger* (module docs).

    Args:
        ledger: The open ledger.
        run_name: Run name (resumed when it exists in *field*).
        field: Field name — one per patch (positions are gantry-frame).
        plan: The plan (a resumed run uses the plan stored in its checkpoint instead).
        driver: The gantry.
        wrist_check: The wrist camera's perception.
        capture: The wrist camera: ``capture(T_gantry_camera) → RGBDImage``.
        config: The gantry configuration (``None``: the defaults).
        plants: The patch's plants, recorded with the plan (``None``: only the targets are recorded).
        on_grasp: ``on_grasp(target, pick_xyz)`` after the jaws closed (e.g. pull the weed in a simulated world).
        after_commit: Called with each committed step number (tests, live views).
    """

    def __init__(self, ledger: Ledger, run_name: str, field: str, plan: PickPlan, driver: GantryDriver,
                 wrist_check: WristCheck, capture: Capture, config: GantryConfig | None = None, *,
                 plants: Plants | None = None, on_grasp: Callable[[PickTarget, tuple[float, float, float]], None]
                 | None = None, after_commit: Callable[[int], None] | None = None) -> None:
        self.ledger, self.run_name, self.field, self.plan = ledger, run_name, field, plan
        self.driver, self.wrist_check, self.capture = driver, wrist_check, capture
        self.config = config if config is not None else GantryConfig()
        self.plants, self.on_grasp, self.after_commit = plants, on_grasp, after_commit
        self._claims = ClaimRun(ledger, run_name, field, KIND, checkpoint=self._checkpoint,
                                version=CHECKPOINT_VERSION, clock=driver.now_s, tool=GRIPPER_TOOL,
                                after_commit=after_commit)
        self._states: dict[str, dict[str, Any]] = {}
        self._grasps: list[Grasp] = []
        self._index: dict[int, int] = {}
        self._holds = -1  # plant id the jaws were left closed on by a SAFE_STOP (-1: none)

    # ------------------------------------------------------------------ ledger
    def _checkpoint(self) -> dict[str, Any]:
        return {"version": CHECKPOINT_VERSION, "plan": self.plan.to_dict(), "targets": self._states,
                "gripper_holds": self._holds}

    def _commit(self, **kw: Any) -> Any:
        return self._claims.commit(**kw)

    def _set(self, pid: int, state: str, reason: str = "") -> None:
        self._states[str(pid)] = {"state": state, "reason": reason}

    def _claim(self, target: PickTarget, xyz: tuple[float, float, float]) -> bool:
        self._set(target.plant_id, "claimed")
        rec = PlantRecord(target.plant_id, xyz[0], xyz[1], target.radius_m, 1, 0, 0, 0.0, 0.0)
        if not self._claims.claim(rec):
            self._set(target.plant_id, State.SKIPPED.value, "claim rejected: already treated")
            return False
        return True

    def _record(self, target: PickTarget, out: TargetOutcome) -> None:
        """Commit a target's result (its state in the checkpoint; status and gripper events when claimed)."""
        pid = target.plant_id
        self._set(pid, out.state.value, out.reason)
        events: list[tuple[float, str]] = []
        if out.grasp_t_s is not None:
            events.append((out.grasp_t_s, "open"))
            if out.release_t_s is not None:
                events.append((out.release_t_s, "close"))
        if out.grasp_t_s is not None and out.release_t_s is None and out.gripper_closed:
            self._holds = pid
        self._claims.result(pid, out.claimed, out.state is State.DONE, events)

    # ------------------------------------------------------------------ start
    def _begin(self) -> bool:
        """Open (or resume) the run; returns whether it was resumed. A new run commits the plan as step 1."""
        opened = self._claims.open({"app": "weeding", "kind": KIND})
        if not opened.resumed:
            t = self.driver.now_s()
            recs = _plant_records(self.plants, 1, t) if self.plants is not None else ()
            self._commit(plants=recs)
            return False
        ck = opened.checkpoint
        assert ck is not None
        self.plan = PickPlan.from_dict(ck["plan"], f"run {self.run_name!r}")
        self._states = {str(k): dict(v) for k, v in ck.get("targets", {}).items()}
        self._holds = int(ck.get("gripper_holds", -1))
        return True

    def _release_held(self) -> GantryResult:
        """After a SAFE_STOP that left the jaws on a plant: drop it in the nearest bin and record the release."""
        x, y, _ = self.driver.position()
        bins = self.config.bins_xy_m
        bx, by = min(bins, key=lambda b: (b[0] - x) ** 2 + (b[1] - y) ** 2)
        res = self.driver.move_to((bx, by, self.plan.carry_z_m))
        res = self.driver.wait(self.config.state_timeout_s) if res.ok else res
        res = self.driver.grip(False) if res.ok else res
        if res.ok:
            pid, self._holds = self._holds, -1
            self._commit(events=(ValveEvent(res.t_s, self._claims.step + 1, GRIPPER_TOOL, pid, "close"),))
        return res

    def _restore(self) -> dict[int, TargetOutcome]:
        """Outcomes of targets an earlier invocation settled; settles claims a crash left ``planned``."""
        status = self._claims.statuses()
        out: dict[int, TargetOutcome] = {}
        crashed = []
        for t in self.plan.targets:
            st = self._states.get(str(t.plant_id), {})
            s = status.get(t.plant_id)
            if s == "planned":
                crashed.append(t.plant_id)
                out[t.plant_id] = TargetOutcome(t.plant_id, State.FAILED, CRASH_REASON, claimed=True)
                self._set(t.plant_id, State.FAILED.value, CRASH_REASON)
            elif s in ("sprayed", "failed"):
                state = State.DONE if s == "sprayed" else State.FAILED
                out[t.plant_id] = TargetOutcome(t.plant_id, state, st.get("reason", ""), claimed=True)
            elif st.get("state") == State.SKIPPED.value:
                out[t.plant_id] = TargetOutcome(t.plant_id, State.SKIPPED, st.get("reason", ""))
        self._claims.settle_crashed(crashed)
        return out

    # ------------------------------------------------------------------ run
    def _lift(self, z_m: float) -> GantryResult:
        """First move of every invocation: straight up to *z_m* (above every keep-out) when the tool is lower
        (a vertical move up never meets a keep-out: each reaches from below the z travel to its top)."""
        x, y, z = self.driver.position()
        if z >= z_m:
            return GantryResult.success(self.driver.now_s())
        res = self.driver.move_to((x, y, z_m))
        return self.driver.wait(self.config.state_timeout_s) if res.ok else res

    def _home(self) -> GantryResult:
        """The leg home (:func:`~rowsight.act.weeding.plan.safe_leg`, as planned)."""
        plan = self.plan
        legs = LegPlanner(plan.keep_outs, self.config, MotionModel(self.config))
        leg = safe_leg(legs, self.driver.position(), self.config.home_xyz_m, False, plan.travel_z_m)
        res = GantryResult.success(self.driver.now_s())
        for p in leg.points[1:]:
            res = self.driver.move_to(p)
            res = self.driver.wait(self.config.state_timeout_s) if res.ok else res
            if not res.ok:
                return res
        return res

    def _on_grasp(self, target: PickTarget, xyz: tuple[float, float, float]) -> None:
        self._grasps.append(Grasp(self._index[target.plant_id], target.plant_id, *xyz, self.driver.now_s()))
        if self.on_grasp is not None:
            self.on_grasp(target, xyz)

    def run(self) -> CycleResult:
        """Run (or resume) the patch; returns what happened (module docs).

        An exception on the way (a ledger write error, a wrist check that raises) stops the gantry
        (:meth:`GantryDriver.stop`, best effort) and propagates; the run resumes like after a crash.

        Raises:
            InputError: A resumed run whose checkpoint is not a weeding checkpoint of this version.
        """
        try:
            return self._run()
        except BaseException:
            try:
                self.driver.stop()
            except Exception:  # the driver broke too: the original error matters more
                pass
            raise

    def _run(self) -> CycleResult:
        resumed = self._begin()
        plan = self.plan
        if plan.path_problems:
            return self._result([], set(), resumed, True, f"plan refused: {plan.path_problems[0]}")
        self._index = {t.plant_id: k for k, t in enumerate(plan.targets)}
        restored = self._restore() if resumed else {}
        fsm = TargetMachine(self.driver, self.wrist_check, self.capture, self.config, plan, self._claim,
                            self._on_grasp)
        outcomes: list[TargetOutcome] = []
        todo = [k for k, t in enumerate(plan.targets) if t.plant_id not in restored]
        if todo or self._holds >= 0:  # a held weed hangs below the jaws: lift it over every keep-out too
            res = self._lift(plan.carry_z_m if self._holds >= 0 else plan.travel_z_m)
            if res.ok and self._holds >= 0:
                res = self._release_held()
            if not res.ok:
                self.driver.stop()
                return self._result(list(restored.values()), set(restored), resumed, True, f"lift: {res.reason}")
        bins = self.config.bins_xy_m
        stop = ""
        for k, t in enumerate(plan.targets):
            if t.plant_id in restored:
                outcomes.append(restored[t.plant_id])
                continue
            if stop:
                outcomes.append(TargetOutcome(t.plant_id))
                continue
            out = fsm.run(t, bins[plan.bins[k]], plan.bins[k])
            self._record(t, out)
            outcomes.append(out)
            if out.state is State.SAFE_STOP:
                held = " (the gripper is closed: it holds a plant)" if out.gripper_closed else ""
                stop = f"safe stop at weed {t.plant_id} ({out.reason}){held}"
        if not stop:
            res = self._home()
            if not res.ok:
                self.driver.stop()
                stop = f"safe stop going home ({res.reason})"
        if not stop:
            self._claims.finish()  # the operator's console shows the notice until the cart moved
            self.ledger.record_event("alarm", "patch_done", field=self.field, run_id=self._claims.run_id,
                                     detail=PATCH_DONE)
        return self._result(outcomes, set(restored), resumed, bool(stop), stop or PATCH_DONE)

    def _result(self, outcomes: list[TargetOutcome], restored: set[int], resumed: bool, stopped: bool,
                message: str) -> CycleResult:
        states = [o.state for o in outcomes]
        picked_now = sum(1 for o in outcomes if o.state is State.DONE and o.plant_id not in restored)
        t_end = self.driver.now_s()
        path = getattr(self.driver, "path", None)
        path_arr = np.asarray(path, dtype=np.float64).reshape(-1, 5) if path is not None else np.zeros((0, 5))
        return CycleResult(
            outcomes, restored, len(self.plan.excluded), picked=states.count(State.DONE),
            skipped=states.count(State.SKIPPED), failed=states.count(State.FAILED) + states.count(State.SAFE_STOP),
            total_time_s=t_end, weeds_per_min=60.0 * picked_now / t_end if t_end > 0 else 0.0, path=path_arr,
            grasps=list(self._grasps), stopped=stopped, message=message, resumed=resumed)
