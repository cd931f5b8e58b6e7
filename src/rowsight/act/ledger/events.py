"""Run events: the operator's controls and the robots' alarms, kept in the ledger (schema version 3).

The ledger is the state that several robots and the operator console share, so a console control is a
row here, not a message to one process: the console records ``("control", "stop")`` for a field (or one
run), and every treatment session of that field reads it at its next frame and opens no valve until a
later ``("control", "start")``. Robots record alarms the same way (``row_lost``, ``driver_fault``,
``patch_done``: the weeding patch is finished — the operator moves the cart and acknowledges with the
``cart_moved`` control).

An event with ``run_id=None`` is field-wide: it applies to every run of the field. Event ids grow as rows
are inserted (on PostgreSQL not strictly in commit order), so :class:`ControlWatch`, which decides whether a run
may treat, re-reads all of a field's controls at each poll rather than only those past the last id it saw.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rowsight.act.ledger.base import check_name, utc_now
from rowsight.core.errors import InputError

#: Event names by kind.
EVENT_NAMES: dict[str, tuple[str, ...]] = {
    "control": ("stop", "start", "cart_moved"),
    "alarm": ("row_lost", "driver_fault", "patch_done"),
}
#: Longest ``detail`` accepted (characters).
MAX_DETAIL_CHARS = 1000

_COLS = "event_id, field, kind, name, run_id, t_utc, detail"


@dataclass(frozen=True)
class RunEvent:
    """One control or alarm, as stored.

    Attributes:
        event_id: ledger-wide id, growing in commit order.
        field: the field it concerns.
        kind: ``"control"`` or ``"alarm"``.
        name: one of :data:`EVENT_NAMES` for the kind.
        run_id: the run it concerns, or None for every run of the field.
        t_utc: when it was recorded (ISO 8601, UTC, the writer's clock).
        detail: free text (a driver's reason, who pressed the button), may be empty.
    """

    event_id: int
    field: str
    kind: str
    name: str
    run_id: int | None
    t_utc: str
    detail: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"event_id": self.event_id, "field": self.field, "kind": self.kind, "name": self.name,
                "run_id": self.run_id, "t_utc": self.t_utc, "detail": self.detail}


def check_event(source: str | None, kind: Any, name: Any, detail: Any) -> None:
    """Refuse an unknown kind or name, or a detail that is not short printable text (InputError)."""
    if kind not in EVENT_NAMES:
        raise InputError(source, f"an event kind, one of {', '.join(EVENT_NAMES)}", repr(kind))
    if name not in EVENT_NAMES[kind]:
        raise InputError(source, f"a {kind} event, one of {', '.join(EVENT_NAMES[kind])}", repr(name))
    if not isinstance(detail, str) or len(detail) > MAX_DETAIL_CHARS or not detail.isprintable():
        raise InputError(source, f"an event detail of printable text, at most {MAX_DETAIL_CHARS} characters",
                         repr(detail)[:80])


def spraying_stopped(events: Iterable[RunEvent], run_id: int | None = None, *, stopped: bool = False) -> bool:
    """Whether the last ``stop``/``start`` control among *events* (in id order) that applies to *run_id*
    (its own or a field-wide one) is a stop; *stopped* is the state before them."""
    for e in events:
        if e.kind == "control" and e.name in ("stop", "start") and (e.run_id is None or e.run_id == run_id):
            stopped = e.name == "stop"
    return stopped


class ControlWatch:
    """Whether the console has stopped one run (or every run of its field), polled at each frame.

    Each :meth:`poll` reads the field's control events that apply to the run — all of them, not only those
    after the last id seen: on PostgreSQL an id is drawn when a row is inserted, not when it commits, so a
    stop committed late under a smaller id than one already read would be missed by an ``id >`` poll. Controls
    are an operator's button presses (a few per run), so the read stays small. The state is that of the last
    ``stop``/``start`` in id order (:func:`spraying_stopped`).

    Args:
        ledger: The ledger to read (anything with :meth:`~rowsight.act.ledger.base.Ledger.events`).
        field: The field whose controls apply.
        run_id: The run (its own controls and the field-wide ones); ``None``: field-wide ones only.
    """

    def __init__(self, ledger: Any, field: str, run_id: int | None = None) -> None:
        self.ledger, self.field, self.run_id = ledger, field, run_id
        #: Whether the last poll found the run stopped.
        self.stopped = False
        #: The id of the newest control event seen (0 before any).
        self.last_id = 0
        self._seen = 0

    def poll(self) -> bool:
        """Read the controls again; True when the stopped state changed with this poll."""
        controls = self.ledger.events(field=self.field, run_id=self.run_id, kind="control")
        if self.run_id is None:
            controls = [e for e in controls if e.run_id is None]
        if len(controls) == self._seen:
            return False
        self._seen = len(controls)
        self.last_id = max(e.event_id for e in controls) if controls else 0
        was, self.stopped = self.stopped, spraying_stopped(controls, self.run_id)
        return was != self.stopped


class EventsMixin:
    """:meth:`record_event` and :meth:`events` for :class:`rowsight.act.ledger.sql.SqlLedger`."""

    _source: str

    if TYPE_CHECKING:  # provided by SqlLedger
        def _x(self, sql: str, params: tuple[Any, ...] = ()) -> Any: ...
        def _writable(self) -> None: ...
        def _run_write(self, body: Callable[[], RunEvent]) -> RunEvent: ...
        def _insert(self, sql: str, params: tuple[Any, ...], returning: str) -> int | None: ...

    def record_event(self, kind: str, name: str, *, field: str = "default", run_id: int | None = None,
                     detail: str = "") -> RunEvent:
        """Record one control or alarm in its own transaction; see
        :meth:`rowsight.act.ledger.base.Ledger.record_event`."""
        check_event(self._source, kind, name, detail)
        check_name(self._source, "field name", field)
        self._writable()

        def body() -> RunEvent:
            if run_id is not None:
                row = self._x("SELECT field FROM runs WHERE run_id = ?", (int(run_id),)).fetchone()
                if row is None or str(row[0]) != field:
                    raise InputError(self._source, f"the id of a run of field {field!r}", f"run_id {run_id}")
            t = utc_now()
            new_id = self._insert("INSERT INTO run_events (field, kind, name, run_id, t_utc, detail) "
                                  "VALUES (?, ?, ?, ?, ?, ?)",
                                  (field, kind, name, None if run_id is None else int(run_id), t, detail),
                                  "event_id")
            assert new_id is not None
            return RunEvent(new_id, field, kind, name, None if run_id is None else int(run_id), t, detail)

        return self._run_write(body)

    def events(self, field: str | None = None, run_id: int | None = None, since_id: int | None = None,
               kind: str | None = None) -> list[RunEvent]:
        """See :meth:`rowsight.act.ledger.base.Ledger.events`."""
        where, params = [], []
        for clause, value in (("field = ?", field), ("kind = ?", kind)):
            if value is not None:
                where.append(clause)
                params.append(value)
        if run_id is not None:
            where.append("(run_id = ? OR (run_id IS NULL AND field = (SELECT r.field FROM runs r WHERE r.run_id = ?)))")
            params += [int(run_id), int(run_id)]
        if since_id is not None:
            where.append("event_id > ?")
            params.append(int(since_id))
        clause = f" WHERE {' AND '.join(where)}" if where else ""
        rows = self._x(f"SELECT {_COLS} FROM run_events{clause} ORDER BY event_id", tuple(params)).fetchall()
        return [RunEvent(int(r[0]), str(r[1]), str(r[2]), str(r[3]), None if r[4] is None else int(r[4]),
                         str(r[5]), str(r[6])) for r in rows]


__all__ = ["EVENT_NAMES", "ControlWatch", "EventsMixin", "RunEvent", "check_event", "spraying_stopped"]
