"""Ledger record types and the :class:`Ledger` protocol.

The ledger is the durable record of what the robot saw and did in a field: plants (field-frame
positions), treatments (who claimed which plant for which kind of treatment, and what became of it),
valve events, and one checkpoint of the tracker/planner state per run. It is the only place that decides
"already treated": a plant is treated at most once per treatment kind per field, whatever the robot does
(stops, reverses, restarts mid-row) and however many processes write to the same field.

All positions are in the field frame (metres, x along the rows, y across them), times in seconds, yaw in
radians (see :mod:`rowsight.core.transforms`).

Recommended ordering for a sprayer (claim before spray):

1. frame *n*: put a ``Treatment(status="planned")`` in ``FrameCommit.claims`` and commit;
2. only for plant ids in ``CommitResult.claimed`` command the valve (a rejected claim means some run
   already treated, or is treating, that plant);
3. a later frame's commit records the ``ValveEvent("open")`` (and ``"close"``) and the status update
   ``(plant_id, kind, "sprayed")`` — or ``"failed"`` when the driver reports a fault.

A crash between 1 and 3 leaves the treatment ``"planned"``: the plant may or may not have been sprayed,
and it is never sprayed again (at most once); the app reports such plants instead of re-spraying them.

**Plant identity.** A plant id is the id one run's tracker gave the plant; it means nothing to another run
(a fresh tracker counts from 1 again). Plants and treatments are therefore kept per run. A claim is
refused when

* the same run already treats that plant id with that kind (as before), or
* another run of the same field treated, with that kind, a plant whose recorded field position lies
  within ``radius_m`` of the claimed plant plus the ledger's ``same_plant_tolerance_m``
  (:data:`SAME_PLANT_TOLERANCE_M` by default; an argument of :func:`rowsight.act.ledger.open_ledger`):
  the same plant, seen by another run. Positions are the latest recorded ones of both plants, in the
  field frame, so runs over one field must share that frame.

The tolerance absorbs the difference between two runs' estimates of one plant's position; keep it well
below the gap between neighbouring plants' canopies (a larger one refuses neighbours, a smaller one lets
a re-localised second run treat a plant again).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from types import TracebackType
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from rowsight.core.errors import InputError, RowsightError

if TYPE_CHECKING:
    from rowsight.act.ledger.events import RunEvent

#: Default ``same_plant_tolerance_m`` (metres): a treated plant of another run counts as the claimed plant
#: when its recorded position lies within the claimed plant's radius plus this distance.
SAME_PLANT_TOLERANCE_M: float = 0.05
#: Run meta keys that identify what a run is over: resuming a run with another value is refused.
RUN_IDENTITY_KEYS: tuple[str, ...] = ("source", "tracker")
#: Longest run name, field name or treatment kind accepted.
MAX_NAME_CHARS = 200
_INT64 = (-(2**63), 2**63 - 1)


class LedgerError(RowsightError):
    """The ledger's storage failed: the database server went away, the disk is full, the file is read-only.

    The message is one line naming the ledger (a PostgreSQL URL with its password redacted) and says
    whether the failed write may have been stored.
    """


def utc_now() -> str:
    """The current UTC time, ISO 8601 with milliseconds."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def check_name(source: str | None, what: str, value: Any) -> str:
    """A run name, field name or treatment kind: a non-empty string of printable characters.

    Raises:
        InputError: empty, not a string, too long, or with control characters (NUL included).
    """
    if not isinstance(value, str) or not value:
        raise InputError(source, f"a non-empty {what}", repr(value))
    if len(value) > MAX_NAME_CHARS:
        raise InputError(source, f"a {what} of at most {MAX_NAME_CHARS} characters", f"{len(value)} characters")
    if not value.isprintable():
        raise InputError(source, f"a {what} without control characters", repr(value))
    return value

#: Treatment statuses: claimed but not yet sprayed; valve-open committed; driver fault.
TREATMENT_STATUSES: tuple[str, ...] = ("planned", "sprayed", "failed")
#: Status updates may also be ``"released"``: the run withdraws a ``planned`` claim it never sprayed (no valve
#: event for the plant), deleting it so that a later run may treat the plant.
STATUS_UPDATES: tuple[str, ...] = (*TREATMENT_STATUSES, "released")
#: Valve event actions.
VALVE_ACTIONS: tuple[str, ...] = ("open", "close")


def _as_int(owner: str, name: str, value: Any) -> int:
    try:
        out = operator.index(value)
    except TypeError:
        raise InputError(None, f"an integer {owner}.{name}", repr(value)) from None
    if not _INT64[0] <= out <= _INT64[1]:
        raise InputError(None, f"a 64-bit integer {owner}.{name}", repr(value))
    return out


def _as_float(owner: str, name: str, value: Any, *, min_value: float | None = None) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InputError(None, f"a number {owner}.{name}", repr(value)) from None
    if not math.isfinite(out):
        raise InputError(None, f"a finite {owner}.{name}", repr(value))
    if min_value is not None and out < min_value:
        raise InputError(None, f"{owner}.{name} >= {min_value}", repr(value))
    return out


def _coerce(obj: object, ints: tuple[str, ...], floats: tuple[str, ...], nonneg: tuple[str, ...] = ()) -> None:
    owner = type(obj).__name__
    for name in ints:
        object.__setattr__(obj, name, _as_int(owner, name, getattr(obj, name)))
    for name in floats:
        lo = 0.0 if name in nonneg else None
        object.__setattr__(obj, name, _as_float(owner, name, getattr(obj, name), min_value=lo))


def _choice(owner: str, name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise InputError(None, f"{owner}.{name} one of {', '.join(allowed)}", repr(value))
    return str(value)


@dataclass(frozen=True)
class PlantRecord:
    """One plant of the field map, as upserted by a frame commit.

    Attributes:
        plant_id: the run's tracker id, unique within the run and never reused (another run's tracker may
            give the same id to another plant: the ledger keeps plants per run).
        x_field_m, y_field_m: position in the field frame (metres).
        radius_m: canopy radius (metres, >= 0).
        class_id: crop/weed class.
        first_frame, last_frame: frames of the first and latest sighting. An upsert keeps the stored
            ``first_*`` values and replaces everything else.
        first_t_s, last_t_s: times of the first and latest sighting (seconds).
    """

    plant_id: int
    x_field_m: float
    y_field_m: float
    radius_m: float
    class_id: int
    first_frame: int
    last_frame: int
    first_t_s: float
    last_t_s: float

    def __post_init__(self) -> None:
        _coerce(
            self,
            ("plant_id", "class_id", "first_frame", "last_frame"),
            ("x_field_m", "y_field_m", "radius_m", "first_t_s", "last_t_s"),
            nonneg=("radius_m",),
        )


@dataclass(frozen=True)
class Treatment:
    """One treatment of one plant: a claim, and what became of it.

    Attributes:
        plant_id: the treated plant (an id of the claiming run, in its field).
        kind: treatment kind (``"spray"``, ``"fertilize"``, …); a plant is treated at most once per kind.
        t_s, frame: time and frame of the claim (the commit that carried it).
        dose_ml: planned dose (millilitres, >= 0).
        nozzle: nozzle index.
        x_robot_field_m, y_robot_field_m, yaw_robot_rad: robot pose ``T_field_robot`` at the claim.
        run_id: the run that claimed it.
        status: ``"planned"`` (claimed, not yet sprayed), ``"sprayed"`` (valve-open committed) or
            ``"failed"`` (driver fault). Claims are always ``"planned"``.
    """

    plant_id: int
    kind: str
    t_s: float
    frame: int
    dose_ml: float
    nozzle: int
    x_robot_field_m: float
    y_robot_field_m: float
    yaw_robot_rad: float
    run_id: int
    status: str = "planned"

    def __post_init__(self) -> None:
        _coerce(
            self,
            ("plant_id", "frame", "nozzle", "run_id"),
            ("t_s", "dose_ml", "x_robot_field_m", "y_robot_field_m", "yaw_robot_rad"),
            nonneg=("dose_ml",),
        )
        if not isinstance(self.kind, str) or not self.kind:
            raise InputError(None, "a non-empty string Treatment.kind", repr(self.kind))
        check_name(None, "Treatment.kind", self.kind)
        object.__setattr__(self, "status", _choice("Treatment", "status", self.status, TREATMENT_STATUSES))


@dataclass(frozen=True)
class ValveEvent:
    """A valve opening or closing, as commanded to the driver.

    Attributes:
        t_s, frame: when it happened.
        nozzle: nozzle index.
        plant_id: the plant the valve was opened for; it must have a treatment claimed by the same run in
            an earlier commit or granted in the same commit; commit first, then open the valve.
        action: ``"open"`` or ``"close"``.
    """

    t_s: float
    frame: int
    nozzle: int
    plant_id: int
    action: str

    def __post_init__(self) -> None:
        _coerce(self, ("frame", "nozzle", "plant_id"), ("t_s",))
        object.__setattr__(self, "action", _choice("ValveEvent", "action", self.action, VALVE_ACTIONS))


@dataclass(frozen=True)
class FrameCommit:
    """Everything one frame adds to the ledger; :meth:`Ledger.commit` applies it in one transaction.

    Attributes:
        run_id: the run (from :meth:`Ledger.open_run`).
        frame: frame number; strictly greater than the run's last committed frame (and exactly one more
            in a contiguous run).
        t_s: frame time (seconds).
        x_robot_field_m, y_robot_field_m, yaw_robot_rad: robot pose ``T_field_robot`` at this frame.
        plants: plant upserts.
        claims: new treatments, all ``"planned"``, with this commit's ``run_id`` and ``frame``; a claim
            for a plant already treated with that kind in the field (by this run, or by another run at
            that position: see the module's *plant identity*) is rejected (see :class:`CommitResult`),
            never raised.
        status_updates: ``(plant_id, kind, status)`` for treatments this run claimed;
            ``"planned"`` may become ``"sprayed"`` or ``"failed"``, or be ``"released"`` (the claim is
            deleted: it was never sprayed, so a later run may treat the plant); repeating a status is a
            no-op.
        events: valve events with this commit's ``frame``, in the order they happened.
        checkpoint: JSON-serialisable tracker/planner state at this frame, returned by
            :meth:`Ledger.open_run` on resume. ``None`` clears the stored one, so a resumed run never
            restores a state older than its last committed frame.
    """

    run_id: int
    frame: int
    t_s: float
    x_robot_field_m: float
    y_robot_field_m: float
    yaw_robot_rad: float
    plants: tuple[PlantRecord, ...] = ()
    claims: tuple[Treatment, ...] = ()
    status_updates: tuple[tuple[int, str, str], ...] = ()
    events: tuple[ValveEvent, ...] = ()
    checkpoint: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        _coerce(self, ("run_id", "frame"), ("t_s", "x_robot_field_m", "y_robot_field_m", "yaw_robot_rad"))
        for name, kind in (("plants", PlantRecord), ("claims", Treatment), ("events", ValveEvent)):
            items = tuple(getattr(self, name))
            for item in items:
                if not isinstance(item, kind):
                    raise InputError(None, f"FrameCommit.{name} of {kind.__name__}", type(item).__name__)
            object.__setattr__(self, name, items)
        updates = []
        for upd in self.status_updates:
            if len(upd) != 3:
                raise InputError(None, "FrameCommit.status_updates of (plant_id, kind, status)", repr(upd))
            pid, kind_, status = upd
            updates.append(
                (
                    _as_int("FrameCommit", "status_updates plant_id", pid),
                    str(kind_),
                    _choice("FrameCommit", "status_updates status", status, STATUS_UPDATES),
                )
            )
        object.__setattr__(self, "status_updates", tuple(updates))
        if self.checkpoint is not None and not isinstance(self.checkpoint, dict):
            raise InputError(None, "FrameCommit.checkpoint a dict or None", type(self.checkpoint).__name__)
        for event in self.events:
            if event.frame != self.frame:
                raise InputError(
                    None, f"valve events with the commit's frame {self.frame}",
                    f"{event.action} for plant {event.plant_id} in frame {event.frame}",
                )
        for claim in self.claims:
            if claim.run_id != self.run_id or claim.frame != self.frame:
                raise InputError(
                    None,
                    f"claims with the commit's run_id {self.run_id} and frame {self.frame}",
                    f"plant {claim.plant_id} with run_id {claim.run_id}, frame {claim.frame}",
                )
            if claim.status != "planned":
                raise InputError(
                    None,
                    "claims with status 'planned' (claim, commit, then spray)",
                    f"plant {claim.plant_id} with status {claim.status!r}",
                )


@dataclass(frozen=True)
class CommitResult:
    """What a commit did with its claims.

    Attributes:
        claimed: plant ids whose claim was recorded; only these may be treated.
        rejected: plant ids whose claim was refused because the plant already has a treatment of that
            kind in the field: by this run (same id), or by another run (a treated plant at that field
            position).
        dropped_events: valve events of this commit that were not recorded because their plant's claim in
            the same commit was refused; the app must not send them.
    """

    claimed: tuple[int, ...] = ()
    rejected: tuple[int, ...] = ()
    dropped_events: tuple[ValveEvent, ...] = ()


@dataclass(frozen=True)
class RunInfo:
    """A run: one pass of one process over a field.

    Attributes:
        run_id: ledger-wide id.
        field: field name; the exactly-once rule is per field.
        name: run name, unique within the field.
        resumed: True when :meth:`Ledger.open_run` found an existing run of that name.
        last_frame: the last committed frame, or None before the first commit.
        checkpoint: the checkpoint stored with ``last_frame`` (None when that commit carried none).
    """

    run_id: int
    field: str
    name: str
    resumed: bool
    last_frame: int | None
    checkpoint: dict[str, Any] | None


@dataclass(frozen=True)
class LedgerCheck:
    """Result of :meth:`Ledger.check`.

    Attributes:
        ok: True when no problem was found.
        problems: one line per problem found.
        counts: ``{"runs", "frames", "plants", "treatments", "planned", "sprayed", "failed",
            "valve_events", "run_events", "open_valves", "schema_version"}``.
    """

    ok: bool
    problems: tuple[str, ...] = ()
    counts: dict[str, int] = field(default_factory=dict)


@runtime_checkable
class Ledger(Protocol):
    """The durable record of plants and treatments; open one with :func:`rowsight.act.ledger.open_ledger`.

    One ledger object belongs to one thread. Several processes may write to the same ledger (and field)
    at once, each with its own run; each plant is still treated at most once per kind per field.
    """

    def open_run(
        self, name: str, field: str = "default", meta: dict[str, Any] | None = None, resume: bool = True,
        *, contiguous: bool = False,
    ) -> RunInfo:
        """Start a run, or resume the run of that name in that field.

        Args:
            name: run name, unique within the field.
            field: field name; plants and the exactly-once rule are per field.
            meta: JSON-serialisable description stored with a new run. On resume, the values of
                :data:`RUN_IDENTITY_KEYS` (``source``, ``tracker``) that both the stored and the given meta
                hold must be equal: a run name reused for another source is refused (InputError naming the
                run, both sources and how to start a new run), never resumed. Other keys are ignored.
            resume: False refuses (InputError) to reuse an existing name.
            contiguous: a new run's frames must then be numbered without gaps (``frame == last + 1``).

        Returns:
            The run, with ``last_frame`` and ``checkpoint`` of its last commit when resumed. Resuming a
            finished run reopens it. The ledger object remembers the run as the field's *current run*
            (the default ``run_id`` of :meth:`is_treated` and :meth:`treated_ids`).

        Raises:
            InputError: bad names, ``resume=False`` and the name exists, another source or tracker than
                the stored run's, or a resumed run whose checkpoint is damaged (not a JSON object).
        """
        ...

    def commit(self, c: FrameCommit) -> CommitResult:
        """Record one frame atomically (all of it or nothing); see :class:`FrameCommit`."""
        ...

    def finish_run(self, run_id: int) -> None:
        """Mark a run finished: it takes no more commits, and :meth:`check` then wants its valves closed."""
        ...

    def last_frame(self, run_id: int) -> int | None:
        """The run's last committed frame, None before its first commit."""
        ...

    def is_treated(self, field: str, plant_id: int, kind: str, run_id: int | None = None) -> bool:
        """Whether run *run_id*'s plant *plant_id* is treated with *kind* (any status: a claim counts).

        True when that run claimed it, or another run of the field treated a plant at its recorded
        position (the claim rule; see the module's *plant identity*). A plant the run has not recorded
        yet is False (its claim still decides). *run_id* defaults to the field's current run (the run
        this ledger object last opened in *field*); with none, *plant_id* is matched against every run's
        treatments by id alone (the schema-1 meaning; ids of two runs may name different plants).
        """
        ...

    def treated_ids(self, field: str, kind: str, run_id: int | None = None) -> set[int]:
        """Ids of run *run_id*'s plants that :meth:`is_treated` calls treated. *run_id* defaults as there;
        with no run, the ids of every run's treatments of *kind* in the field."""
        ...

    def treated_at(
        self, field: str, kind: str, x_field_m: float, y_field_m: float, radius_m: float,
        exclude_run_id: int | None = None,
    ) -> bool:
        """Whether a plant at this field position (canopy radius *radius_m*) is treated with *kind* by any
        run but *exclude_run_id*: the position half of the claim rule, for plants not yet recorded."""
        ...

    def treatments(self, field: str | None = None, run_id: int | None = None) -> list[Treatment]:
        """Treatments with their current status, in claim order, optionally filtered."""
        ...

    def valve_events(self, run_id: int) -> list[ValveEvent]:
        """The run's valve events in commit order."""
        ...

    def plants(self, field: str, run_id: int | None = None) -> list[PlantRecord]:
        """The field's plants (of one run when *run_id* is given), by run and id."""
        ...

    def record_event(self, kind: str, name: str, *, field: str = "default", run_id: int | None = None,
                     detail: str = "") -> RunEvent:
        """Record a control or an alarm (:mod:`rowsight.act.ledger.events`) in its own transaction.

        Args:
            kind, name: ``"control"`` (``stop``, ``start``, ``cart_moved``) or ``"alarm"`` (``row_lost``,
                ``driver_fault``, ``patch_done``).
            field: the field it concerns.
            run_id: the run it concerns (a run of *field*), or None for every run of the field.
            detail: short printable text (a reason; may be empty).

        Raises:
            InputError: an unknown kind or name, a bad detail, or a run not of *field*.
        """
        ...

    def events(self, field: str | None = None, run_id: int | None = None, since_id: int | None = None,
               kind: str | None = None) -> list[RunEvent]:
        """Run events in id (commit) order: of *field*; that apply to run *run_id* (its own and its field's
        field-wide ones); after event *since_id*; of *kind*."""
        ...

    def runs(self, field: str | None = None) -> list[RunInfo]:
        """All runs (``resumed=False``), by id, optionally of one field."""
        ...

    def check(self) -> LedgerCheck:
        """Check the ledger's own consistency; never raises for a damaged ledger, it reports.

        Checks: ``meta`` (app, schema version) and that every table and index exists (the unique index
        included); no plant treated twice per kind per field (by one run, or by two runs at one position);
        every run's meta is a JSON object; every treatment's plant, run (of the same field) and frame
        exist; frames increase in commit order within each run, without gaps in a
        contiguous run; each checkpoint belongs to its run's last committed frame and is valid JSON;
        valve events name plants their run claimed; a ``"sprayed"`` treatment has a valve-open event;
        per run and nozzle, no second open before the close, a close names the opened plant, and a
        finished run has every valve closed and no treatment left ``"planned"``. A damaged checkpoint is
        reported like any other problem; treatments stay readable and exportable.
        """
        ...

    def close(self) -> None:
        """Close the connection; committed frames are durable before :meth:`commit` returns."""
        ...

    def __enter__(self) -> Ledger: ...

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None: ...
