"""``TreatmentSession``: one run's claim → sprayed/failed/released lifecycle, commits and checkpoint.

Per frame the application hands the session the tracker's plants; the session asks the planner, records the
frame and, **before any tool command is sent**, makes the claims durable in the ledger; then it sends only
the committed commands to the actuator and keeps its acknowledgements for the next commit.

**Commit grouping.** A claim only has to be durable before its tool moves (a boom ~0.9 m behind the camera
opens about a second later), not before the next frame. Frames are therefore gathered into one ledger
commit (recorded under the last frame of the group) until a tool command is due — the group is committed
first, then the command is sent — or :class:`CommitGrouping` bounds the group (frames, seconds). A process
killed mid-group loses only the uncommitted frames' work: the run resumes after the last commit with that
commit's checkpoint and redoes them, reaching the same group boundaries (they depend only on the frames and
on the checkpointed state), so the resumed run records what an uninterrupted run records. No command is
ever sent for a claim that is not committed, so no plant is treated twice and no treated plant lacks its
record.

**Console controls.** Before planning each frame the session polls the ledger's ``control`` events of its
field (:class:`rowsight.act.ledger.events.ControlWatch`; one small indexed read). After a ``stop`` (field-wide
or for this run) it claims nothing and opens no tool: every open tool is closed (the closes are committed like any
command), and each frame the planner plans as usual and is aborted at once, so the plants it wanted to
treat are known; those the run never treats afterwards are reported
(:attr:`SessionCounts.untreated_while_stopped`, a warning). A ``start`` resumes planning. A run that begins
while its field is stopped begins stopped. An actuator fault records a ``driver_fault`` alarm in the ledger
for the console.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rowsight.act.ledger import ControlWatch, FrameCommit, Ledger, PlantRecord, RunInfo, Treatment, ValveEvent
from rowsight.act.session.protocols import Actuator, PlanStepLike, ToolCommand, TreatmentPlanner
from rowsight.act.session.state import Checkpoint, FaultRecord, SessionState
from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D
from rowsight.track.base import ResumableTracker

log = logging.getLogger(__name__)

ToolFor = Callable[[int, tuple[float, float], PlanStepLike], tuple[int, float]]
"""``tool_for(plant_id, xy_robot_m, step) → (tool index, dose_ml)`` for a claim: which nozzle (or tool) treats
the plant at *xy_robot_m* (robot frame, metres) and the dose it plans (millilitres)."""


@dataclass(frozen=True)
class CommitGrouping:
    """How many frames may share one ledger commit (a due tool command always commits first).

    Attributes:
        max_frames: At most this many frames per commit (1: one commit per frame).
        max_delay_s: A frame at least this long after the last commit commits (seconds of source time).
    """

    max_frames: int = 30
    max_delay_s: float = 1.0

    def __post_init__(self) -> None:
        if isinstance(self.max_frames, bool) or int(self.max_frames) != self.max_frames or self.max_frames < 1:
            raise InputError(None, "CommitGrouping.max_frames an integer >= 1", repr(self.max_frames))
        if not (math.isfinite(self.max_delay_s) and self.max_delay_s >= 0):
            raise InputError(None, "CommitGrouping.max_delay_s a finite number >= 0 (seconds)", repr(self.max_delay_s))


@dataclass
class SessionCounts:
    """What one invocation did: frames, claims granted and refused, opens sent, events recorded, faults, and
    the plants that passed while the console had spraying stopped and were never treated (ids)."""

    frames: int = 0
    claimed: int = 0
    rejected: int = 0
    sprayed: int = 0
    events: int = 0
    commits: int = 0
    faults: list[str] = field(default_factory=list)
    untreated_while_stopped: list[int] = field(default_factory=list)


@dataclass(frozen=True)
class _Close:
    """A tool close the session itself commands (a console stop)."""

    t_s: float
    command_t_s: float
    nozzle: int
    plant_id: int
    action: str = "close"


@dataclass(frozen=True)
class _IdleStep:
    """The plan of a faulted or stopped session: nothing (but the closes of a stop)."""

    claims: tuple[int, ...] = ()
    events: tuple[ToolCommand, ...] = ()
    completed: tuple[int, ...] = ()
    interrupted: tuple[int, ...] = ()
    released: tuple[int, ...] = ()
    speed_mps: float = 0.0


@dataclass
class _Group:
    """Frames recorded but not yet committed."""

    frames: int = 0
    plants: dict[int, PlantRecord] = field(default_factory=dict)
    claims: dict[int, tuple[float, float, int, Pose2D]] = field(default_factory=dict)  # t_s, dose, tool, pose
    updates: list[tuple[int, str, str]] = field(default_factory=list)


@dataclass(frozen=True)
class FrameOutcome:
    """One frame of a session: the plan, and the commands sent (committed first)."""

    step: PlanStepLike
    sent: tuple[ToolCommand, ...]
    committed: bool


class TreatmentSession:
    """One run of one treatment kind over a field, recorded in a ledger.

    Args:
        ledger: The open ledger.
        run: The run (from ``ledger.open_run``).
        field: Field name (a plant is treated at most once per kind in a field).
        kind: Treatment kind (the planner's).
        planner: Plans claims and tool commands.
        actuator: Carries the commands out (closed by :meth:`close` on every exit path).
        tracker: Gives the robot pose; its state goes into the checkpoint.
        tool_for: Chooses the tool and dose of a claim.
        grouping: Commit grouping bounds.
        source: The ledger's name for messages (a redacted URL).
        after_commit: Called with each committed frame number (tests, live views).
    """

    def __init__(self, ledger: Ledger, run: RunInfo, field: str, kind: str, *, planner: TreatmentPlanner,
                 actuator: Actuator, tracker: ResumableTracker, tool_for: ToolFor,
                 grouping: CommitGrouping = CommitGrouping(), source: str = "ledger",
                 after_commit: Callable[[int], None] | None = None) -> None:
        self.ledger, self.run, self.field, self.kind = ledger, run, field, kind
        self.planner, self.actuator, self.tracker = planner, actuator, tracker
        self.tool_for, self.grouping, self.source, self.after_commit = tool_for, grouping, source, after_commit
        self.state = SessionState()
        self.counts = SessionCounts()
        self.resumed_from = run.last_frame
        self.last_frame = run.last_frame or 0
        self.last_t_s = -math.inf
        self._group = _Group()
        self._pose = Pose2D.identity()
        self._pending_commands: list[tuple[ToolCommand, ValveEvent]] = []
        self._events: list[ValveEvent] = []
        self._treated: set[int] = set()
        self._own: set[int] = set()
        self._controls: ControlWatch | None = None  # the console's stop/start (see *console controls*)

    # ------------------------------------------------------------------ start
    def begin(self) -> Detections | None:
        """Restore a resumed run's tracker, planner and session from its checkpoint.

        Returns:
            The detections to prime the tracker with (with the image of frame :attr:`start_frame` − 1), or
            ``None`` for a new run.

        Raises:
            InputError: A resumed run without a checkpoint of this version (one line).
        """
        prime = None
        if self.run.last_frame is not None:
            ck = Checkpoint.from_dict(self.run.checkpoint, self.source, self.run.name)
            self.tracker.load_state_dict(ck.tracker, resume_sigma_m=None)
            self.planner.load_state_dict(ck.planner)
            self.state = ck.session
            prime = Detections(np.asarray(self.state.prime_boxes, dtype=np.float64).reshape(-1, 4))
        self._treated = self.ledger.treated_ids(self.field, self.kind, run_id=self.run.run_id)
        self._own = {t.plant_id for t in self.ledger.treatments(run_id=self.run.run_id)}
        self._read_controls()
        return prime

    @property
    def stopped(self) -> bool:
        """Whether the console has spraying stopped for this run (at the last frame's poll)."""
        return self._controls is not None and self._controls.stopped

    def _read_controls(self) -> bool:
        """Poll the console's controls; True when this poll turned the run from running to stopped."""
        if self._controls is None:
            self._controls = ControlWatch(self.ledger, self.field, self.run.run_id)
        if not self._controls.poll():
            return False
        log.warning("run '%s': the console %s spraying (control event %d)", self.run.name,
                    "stopped" if self.stopped else "restarted", self._controls.last_id)
        return self.stopped

    def _stopped_step(self, t_s: float, pose: Pose2D, tracks: Tracks, just_stopped: bool) -> _IdleStep:
        """A frame while stopped: the planner plans as usual and is aborted at once (no claim, no open);
        the plants it wanted to treat are remembered. The frame the stop arrives in closes every open tool."""
        closes = tuple(_Close(t_s, t_s, n, p) for n, p in sorted(self.state.open.items())) if just_stopped else ()
        if just_stopped:
            self.planner.abort(t_s)
        shadow = self.planner.step(t_s, pose, tracks, self.is_treated)
        self.planner.abort(t_s)
        wanted = {int(p) for p in shadow.claims} | {int(c.plant_id) for c in shadow.events
                                                    if c.action == "open" and c.plant_id >= 0}
        known = set(self.state.wanted_while_stopped)
        self.state.wanted_while_stopped.extend(sorted(wanted - known))
        return _IdleStep(events=closes)

    @property
    def own_ids(self) -> set[int]:
        """Plants this run holds a committed claim for."""
        return set(self._own)

    @property
    def start_frame(self) -> int:
        """The first frame this invocation processes (after the last committed one)."""
        return (self.run.last_frame or 0) + 1

    def is_treated(self, pid: int) -> bool:
        """Treated by another run (asked for plants near the tools; the ledger is asked, not a stale cache, so
        that robots sharing a field rarely plan the same plant; the claim decides in any case)."""
        if pid in self._own or pid in self._group.claims:
            return False
        if pid in self._treated:
            return True
        if self.ledger.is_treated(self.field, pid, self.kind, run_id=self.run.run_id):
            self._treated.add(pid)
            return True
        return False

    # ------------------------------------------------------------------ per frame
    def step(self, frame: int, t_s: float, tracks: Tracks, detections: Detections) -> FrameOutcome:
        """Plan, record and (when a command is due, after committing) act on one frame.

        Args:
            frame: 1-based frame number (after :attr:`start_frame` − 1, increasing).
            t_s: Frame time, seconds.
            tracks: The tracker's plants this frame (field positions in ``xy_field_m``, metres).
            detections: This frame's detections (kept to prime a resumed tracker).
        """
        pose = self.tracker.last_pose.T_field_robot
        self._pose = pose
        just_stopped = self._read_controls()
        plan: PlanStepLike
        if self.state.fault is not None:
            plan = _IdleStep()
        elif self.stopped:
            plan = self._stopped_step(t_s, pose, tracks, just_stopped)
        else:
            plan = self.planner.step(t_s, pose, tracks, self.is_treated)
        self.state.prime_boxes = detections.xyxy.tolist()
        commands = self._record(frame, t_s, pose, tracks, plan)
        due = bool(commands) or self._group.frames >= self.grouping.max_frames or (
            self.state.last_commit_t_s is None or t_s - self.state.last_commit_t_s >= self.grouping.max_delay_s)
        sent: tuple[ToolCommand, ...] = ()
        if due:
            sent = self._commit(frame, t_s, pose, commands)
            self._dispatch(sent, t_s)
        self.counts.frames += 1
        self.last_frame, self.last_t_s = frame, t_s
        return FrameOutcome(plan, sent, due)

    def note_primed(self, frame: int, t_s: float) -> None:
        """The frame before the resume point was shown to the tracker (no tracking, no record)."""
        self.last_frame, self.last_t_s = frame, t_s

    def _mine(self, pid: int) -> bool:
        return pid in self._own or pid in self._group.claims

    def _record(self, f: int, t_s: float, pose: Pose2D, tracks: Tracks,
                plan: PlanStepLike) -> list[tuple[ToolCommand, ValveEvent]]:
        """Add one frame to the group; returns its commands with their ledger events (one each, in order)."""
        st, g = self.state, self._group
        g.frames += 1
        seen: dict[int, tuple[float, float]] = {}
        radius = tracks.data.get("radius_m")
        for k in np.flatnonzero(np.isfinite(tracks.xy_field_m).all(axis=1)):
            pid = int(tracks.ids[k])
            fs = st.first_seen.setdefault(pid, (f, t_s))
            r = float(radius[k]) if radius is not None and np.isfinite(radius[k]) else 0.0
            x, y = float(tracks.xy_field_m[k, 0]), float(tracks.xy_field_m[k, 1])
            g.plants[pid] = PlantRecord(pid, x, y, r, 0, int(fs[0]), f, float(fs[1]), t_s)
            seen[pid] = (x, y)
        for pid in plan.claims:
            pid = int(pid)
            if self._mine(pid) or (pid not in seen and pid not in st.first_seen):
                continue  # claimed already, or never reported in this run: nothing to record it against
            rel = pose.inverse().apply([seen[pid]])[0] if pid in seen else (0.0, 0.0)
            tool, dose = self.tool_for(pid, (float(rel[0]), float(rel[1])), plan)
            g.claims[pid] = (t_s, dose, tool, pose)
        out: list[tuple[ToolCommand, ValveEvent]] = []
        for c in plan.events:
            if c.action == "open":
                pid = int(c.plant_id)
                if pid < 0 or not self._mine(pid):
                    continue  # never for a plant this run has not claimed
                st.open[int(c.nozzle)] = pid  # 'sprayed' comes with the actuator's acknowledgement
            else:
                pid = st.open.pop(int(c.nozzle), -1)  # a close ends the pulse its open started
                if pid < 0:
                    continue
            out.append((c, ValveEvent(c.t_s, f, int(c.nozzle), pid, c.action)))
        self._settle_frame(plan)
        return out

    def _mark(self, pid: int) -> None:
        if self._mine(pid) and pid not in self.state.settled:
            self.state.settled.append(pid)
            self._group.updates.append((pid, self.kind, "sprayed"))

    def _settle_frame(self, plan: PlanStepLike) -> None:
        """Status changes the actuator's replies and the plan imply (added to the group)."""
        st, g = self.state, self._group
        for pid in st.acked:  # opens the actuator acknowledged after the previous commit
            self._mark(pid)
        st.acked = []
        for pid in st.refused:
            if self._mine(pid) and pid not in st.settled and (pid, self.kind, "failed") not in g.updates:
                st.settled.append(pid)  # settled: never retried by this run
                g.updates.append((pid, self.kind, "failed"))
        st.refused = []
        # plants covered by a pulse opened for a neighbour, and passes cut short, were treated too
        for pid in (*plan.completed, *plan.interrupted):
            if int(pid) not in st.failed:
                self._mark(int(pid))
        for pid in plan.released:  # claimed, forgotten before any treatment reached it: give the claim back
            pid = int(pid)
            if pid in g.claims and pid not in st.settled:
                del g.claims[pid]  # never committed: nothing to give back
            elif pid in self._own and pid not in st.settled and pid not in st.released:
                st.released.append(pid)
                g.updates.append((pid, self.kind, "released"))

    def _commit(self, f: int, t_s: float, pose: Pose2D,
                commands: list[tuple[ToolCommand, ValveEvent]]) -> tuple[ToolCommand, ...]:
        """Commit the group (under frame *f*); returns the commands that may be sent."""
        g, st = self._group, self.state
        st.last_commit_t_s = t_s
        claims = tuple(Treatment(pid, self.kind, ct, f, dose, tool, p.x_m, p.y_m, p.yaw_rad, self.run.run_id)
                       for pid, (ct, dose, tool, p) in g.claims.items())
        events = tuple(e for _, e in commands)
        fc = FrameCommit(self.run.run_id, f, t_s, pose.x_m, pose.y_m, pose.yaw_rad,
                         plants=tuple(g.plants[p] for p in sorted(g.plants)), claims=claims,
                         status_updates=tuple(g.updates), events=events, checkpoint=self._checkpoint())
        res = self.ledger.commit(fc)
        self._group = _Group()
        self.counts.commits += 1
        if self.after_commit is not None:
            self.after_commit(f)
        self._own.update(res.claimed)
        self._treated.update(res.claimed)
        self._treated.update(res.rejected)
        for pid, _, status in fc.status_updates:
            if status == "released":
                self._own.discard(pid)
                self._treated.discard(pid)
        self.counts.claimed += len(res.claimed)
        self.counts.rejected += len(res.rejected)
        refused = set(res.rejected)
        if refused:  # another writer treated these first: forget their pulses (the ledger dropped them)
            st.open = {k: v for k, v in st.open.items() if v not in refused}
            st.settled = [p for p in st.settled if p not in refused]
        self.counts.sprayed += sum(1 for e in events if e.action == "open" and e.plant_id not in refused)
        self.counts.events += len(events) - len(res.dropped_events)
        return tuple(c for c, e in commands if e.plant_id not in refused)

    def _dispatch(self, send: tuple[ToolCommand, ...], t_s: float) -> None:
        """Send committed commands; keep the replies for the next commit; stop everything on a fault."""
        st = self.state
        if not send or st.fault is not None:
            return
        results = self.actuator.apply(send)
        for cmd, r in zip(send, results, strict=True):
            if cmd.action == "open" and cmd.plant_id >= 0:
                (st.acked if r.ok else st.refused).append(int(cmd.plant_id))
                if not r.ok:
                    st.failed.append(int(cmd.plant_id))
        fault = self.actuator.fault
        if self.actuator.faulted and fault is not None:
            st.fault = FaultRecord(fault.t_s, fault.reason, tuple(fault.plant_ids))
            self.counts.faults.append(fault.reason)
            self.planner.abort(t_s)
            self.ledger.record_event("alarm", "driver_fault", field=self.field, run_id=self.run.run_id,
                                     detail=" ".join(fault.reason.split())[:200])

    def _checkpoint(self) -> dict[str, object]:
        return Checkpoint(self.tracker.state_dict(), self.planner.state_dict(), self.state).to_dict()

    # ------------------------------------------------------------------ end
    def finish(self, frame_dt_s: float) -> None:
        """Commit what is left, close every tool, settle every claim and mark the run finished.

        Args:
            frame_dt_s: One frame period, seconds (the end of the run is one period after its last frame).
        """
        if self._group.frames:
            self._commit(self.last_frame, self.last_t_s, self._pose, [])
        finite = math.isfinite(self.last_t_s)
        t_end = self.last_t_s + frame_dt_s if finite else 0.0
        cut = {int(p) for p in self.planner.abort(t_end)} if finite else set()
        end_frame = self.last_frame + 1
        closes = tuple(ValveEvent(t_end, end_frame, n, p, "close") for n, p in sorted(self.state.open.items()))
        self.state.open = {}
        settle = self._final_statuses(cut)
        pose = self._pose
        if closes or settle:
            self.ledger.commit(FrameCommit(self.run.run_id, end_frame, t_end, pose.x_m, pose.y_m, pose.yaw_rad,
                                           events=closes, status_updates=tuple(settle),
                                           checkpoint=self._checkpoint()))
            self.counts.events += len(closes)
        self.actuator.close_all(t_end)
        self._report_untreated()
        if self.state.fault is not None:
            pending = [t.plant_id for t in self.ledger.treatments(run_id=self.run.run_id) if t.status == "planned"]
            if pending:
                last = self.ledger.last_frame(self.run.run_id) or end_frame
                self.ledger.commit(FrameCommit(
                    self.run.run_id, last + 1, self.last_t_s + 2.0 * frame_dt_s if finite else 0.0, pose.x_m,
                    pose.y_m, pose.yaw_rad, status_updates=tuple((p, self.kind, "failed") for p in pending),
                    checkpoint=self._checkpoint()))
        self.ledger.finish_run(self.run.run_id)

    def _report_untreated(self) -> None:
        """Plants the planner wanted to treat while stopped and this run never treated: counted and warned
        about, never silent."""
        treated = self.ledger.treated_ids(self.field, self.kind, run_id=self.run.run_id)  # by this run or another
        left = sorted({p for p in self.state.wanted_while_stopped if p not in treated})
        self.counts.untreated_while_stopped = left
        if left:
            log.warning("run '%s': %d plant(s) passed while the console had spraying stopped and were left "
                        "untreated: %s", self.run.name, len(left), ", ".join(map(str, left[:20])) +
                        (" …" if len(left) > 20 else ""))

    def _final_statuses(self, cut: set[int]) -> list[tuple[int, str, str]]:
        """Every claim still ``planned``: sprayed (its pass began or was acknowledged), failed, or released."""
        st = self.state
        planned = {t.plant_id for t in self.ledger.treatments(run_id=self.run.run_id) if t.status == "planned"}
        refused = set(st.refused) | set(st.failed)
        acked = set(st.acked)
        st.refused, st.acked = [], []
        out = []
        for pid in sorted(planned):
            if pid in refused:
                out.append((pid, self.kind, "failed"))
            elif pid in cut or pid in st.settled or pid in acked:
                if pid not in st.settled:
                    st.settled.append(pid)
                out.append((pid, self.kind, "sprayed"))
            elif st.fault is None:
                st.released.append(pid)
                out.append((pid, self.kind, "released"))
        return out


def close_safely(actuator: Actuator, t_s: float) -> None:
    """Close every tool and release the actuator, whatever happened before (never raises).

    Called on every exit path of an application (a ledger write error, Ctrl-C, a crash in a sink); a failure
    to close is logged at ERROR, never hidden behind the error that got here.
    """
    try:
        res = actuator.close_all(t_s if math.isfinite(t_s) else 0.0)
        if not res.ok:
            log.error("closing every valve failed: %s", res.reason)
    except Exception as exc:  # the driver itself broke: still try to release it
        log.error("closing every valve failed: %s: %s", type(exc).__name__, exc)
    try:
        actuator.close()
    except Exception as exc:
        log.error("releasing the valve driver failed: %s: %s", type(exc).__name__, exc)


class Shutdown:
    """Closes an actuator safely (:func:`close_safely`) once, on the first call; later calls do nothing.

    Register it on every exit path (e.g. twice on a :class:`contextlib.ExitStack`: before and after the
    ledger, so that the valves close before the ledger does, and also when opening the ledger fails).

    Args:
        actuator: The actuator to close.
        clock: Gives the time stamp of the close commands, seconds (the last frame's).
    """

    def __init__(self, actuator: Actuator, clock: Callable[[], float]) -> None:
        self.actuator, self.clock, self.done = actuator, clock, False

    def __call__(self) -> None:
        if not self.done:
            self.done = True
            close_safely(self.actuator, self.clock())


__all__ = ["CommitGrouping", "FrameOutcome", "SessionCounts", "Shutdown", "ToolFor", "TreatmentSession",
           "close_safely"]
