"""The ledger logic both SQL backends share: one write transaction per commit, reads, :meth:`check`.

A backend (``sqlite.py``, ``postgres.py``) supplies the connection and a few dialect hooks: how a write
transaction and a read snapshot begin, how an insert reports the id it made (or that the row existed),
the parameter style, which tables and indexes exist, and how concurrent claims of one field are
serialised (:meth:`SqlLedger._claim_lock`).

Claims follow the plant-identity rule of :mod:`rowsight.act.ledger.base`: refused when this run already
treats the plant id (the ``treatments_once`` index), or when another run of the field treated a plant whose
recorded position lies within the claimed plant's radius plus ``same_plant_tolerance_m``. The position
test runs inside the commit's transaction after :meth:`SqlLedger._claim_lock`, so two writers claiming one
plant at once cannot both pass it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from importlib import metadata
from types import TracebackType
from typing import Any, TypeVar

from rowsight.act.ledger.base import (
    RUN_IDENTITY_KEYS,
    SAME_PLANT_TOLERANCE_M,
    CommitResult,
    FrameCommit,
    LedgerCheck,
    LedgerError,
    PlantRecord,
    RunInfo,
    Treatment,
    ValveEvent,
    check_name,
    utc_now,
)
from rowsight.act.ledger.check import check_ledger
from rowsight.act.ledger.events import EventsMixin
from rowsight.act.ledger.schema import SCHEMA_VERSION, migration
from rowsight.core.errors import InputError

R = TypeVar("R")

_PLANT_COLS = (
    "plant_id, x_field_m, y_field_m, radius_m, class_id, first_frame, last_frame, first_t_s, last_t_s"
)
_TREATMENT_COLS = (
    "plant_id, kind, t_s, frame, dose_ml, nozzle, x_robot_field_m, y_robot_field_m, yaw_robot_rad, run_id, status"
)
_EVENT_COLS = "t_s, frame, nozzle, plant_id, action"


def rowsight_version() -> str:
    """The installed rowsight version (recorded in a new ledger's ``meta``)."""
    try:
        return metadata.version("rowsight")
    except metadata.PackageNotFoundError:
        return "unknown"


def dumps(obj: Any, what: str) -> str:
    """Canonical JSON (sorted keys, no NaN); a value JSON cannot hold is an :class:`InputError`."""
    try:
        return json.dumps(obj, sort_keys=True, allow_nan=False, separators=(",", ":"))
    except (TypeError, ValueError) as exc:
        raise InputError(None, f"a JSON-serialisable {what}", str(exc)) from None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def parse_checkpoint(state: Any) -> dict[str, Any] | None:
    """A stored checkpoint as a dict; None when it is damaged (not JSON, not an object, not text)."""
    try:
        out = json.loads(state)
    except (TypeError, ValueError):
        return None
    return out if isinstance(out, dict) else None


# The position half of the claim rule: a plant of another run (p), treated (t) with the kind, within
# distance d of (x, y). Parameters: field, kind, run to exclude, x - d, x + d, y - d, y + d, x, x, y, y, d * d.
_NEAR_TREATED = (
    "SELECT t.run_id, t.plant_id FROM treatments t JOIN plants p "
    "ON p.field = t.field AND p.run_id = t.run_id AND p.plant_id = t.plant_id "
    "WHERE t.field = ? AND t.kind = ? AND t.run_id <> ? "
    "AND p.x_field_m BETWEEN ? AND ? AND p.y_field_m BETWEEN ? AND ? "
    "AND (p.x_field_m - ?) * (p.x_field_m - ?) + (p.y_field_m - ?) * (p.y_field_m - ?) <= ? "
    "ORDER BY t.treatment_id LIMIT 1"
)


class SqlLedger(EventsMixin):
    """A :class:`~rowsight.act.ledger.base.Ledger` over a DB-API connection (subclassed per backend)."""

    _source: str
    _conn: Any
    #: Base class of the driver's errors (a failed query inside check()).
    _db_error: type[BaseException] = Exception
    #: The driver's integrity (constraint) error.
    _integrity_error: type[BaseException] = Exception
    #: Opened for reading only (``open_ledger(url, read_only=True)``): every write is refused.
    _read_only: bool = False
    #: Distance added to the claimed plant's radius in the plant-identity rule (metres).
    same_plant_tolerance_m: float = SAME_PLANT_TOLERANCE_M
    #: Schema version the ledger had when opened (before any migration).
    opened_schema_version: int = SCHEMA_VERSION

    def _init_common(self, *, read_only: bool, same_plant_tolerance_m: float) -> None:
        """Set what both backends share; call first in a backend's ``__init__``."""
        self._read_only = bool(read_only)
        tol = float(same_plant_tolerance_m)
        if not (tol >= 0.0 and tol < float("inf")):
            raise InputError(None, "a finite same_plant_tolerance_m >= 0 (metres)", repr(same_plant_tolerance_m))
        self.same_plant_tolerance_m = tol
        self._current: dict[str, int] = {}

    @property
    def read_only(self) -> bool:
        """True when opened for reading only."""
        return self._read_only

    def _writable(self) -> None:
        if self._read_only:
            raise LedgerError(f"{self._source}: the ledger was opened read-only; nothing can be recorded")

    # ------------------------------------------------------------------ dialect hooks
    def _sql(self, sql: str) -> str:
        return sql

    def _x(self, sql: str, params: tuple[Any, ...] = ()) -> Any:
        if self._conn is None:
            raise LedgerError(f"{self._source}: the ledger is closed")
        return self._conn.execute(self._sql(sql), params)

    def _write(self) -> AbstractContextManager[None]:
        """One write transaction: commits on success, rolls back on any exception."""
        raise NotImplementedError

    def _snapshot(self) -> AbstractContextManager[None]:
        """A read-only transaction that sees one consistent state."""
        raise NotImplementedError

    def _guard(self) -> AbstractContextManager[None]:
        """Wraps one query of check() so that its failure leaves the snapshot usable."""
        raise NotImplementedError

    def _insert(self, sql: str, params: tuple[Any, ...], returning: str) -> int | None:
        """Run an ``INSERT … ON CONFLICT DO NOTHING``; the new row's *returning* column, None if it existed."""
        raise NotImplementedError

    def _schema_objects(self) -> set[str]:
        """Names of the tables and indexes in the ledger's database (or schema)."""
        raise NotImplementedError

    def _claim_lock(self, field: str, kinds: list[str]) -> None:
        """Inside a write transaction: serialise claims of *kinds* in *field* with other writers' (no-op
        where a write transaction already excludes every other writer)."""

    def _dialect_types(self) -> dict[str, str]:
        """``pk``, ``int_type`` and ``real`` for :func:`rowsight.act.ledger.schema.ddl`."""
        raise NotImplementedError

    def _after_migration(self) -> None:
        """Inside the migration's transaction, after its statements (e.g. reset identity sequences)."""

    def _migrate(self, from_version: int) -> None:
        """Upgrade the ledger's schema in the current write transaction (see
        :func:`rowsight.act.ledger.schema.migration`)."""
        for stmt in migration(from_version, **self._dialect_types()):
            self._x(stmt)
        self._after_migration()
        self._x("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION),))
        self._x("INSERT INTO meta (key, value) VALUES (?, ?) ON CONFLICT (key) DO UPDATE SET value = excluded.value",
                (f"migrated_from_{from_version}_utc", utc_now()))

    def _run_write(self, body: Callable[[], R]) -> R:
        """Run *body* in one write transaction (a backend may retry it on a transient conflict)."""
        try:
            with self._write():
                return body()
        except self._integrity_error as exc:
            raise InputError(self._source, "a commit that keeps the ledger's constraints", _first_line(exc)) from None

    # ------------------------------------------------------------------ runs
    def open_run(
        self, name: str, field: str = "default", meta: dict[str, Any] | None = None, resume: bool = True,
        *, contiguous: bool = False,
    ) -> RunInfo:
        """See :meth:`rowsight.act.ledger.base.Ledger.open_run`."""
        check_name(self._source, "run name", name)
        check_name(self._source, "field name", field)
        if meta is not None and not isinstance(meta, dict):
            raise InputError(self._source, "run meta as a dict", type(meta).__name__)
        meta_json = dumps(meta or {}, "run meta")
        self._writable()

        def body() -> RunInfo:
            sql = "SELECT run_id, finished, meta_json FROM runs WHERE field = ? AND name = ?"
            row = self._x(sql, (field, name)).fetchone()
            if row is None:
                run_id = self._insert(
                    "INSERT INTO runs (field, name, meta_json, contiguous, finished, created_utc) "
                    "VALUES (?, ?, ?, ?, 0, ?) ON CONFLICT (field, name) DO NOTHING",
                    (field, name, meta_json, int(bool(contiguous)), utc_now()),
                    "run_id",
                )
                if run_id is not None:
                    return RunInfo(run_id, field, name, False, None, None)
                row = self._x(sql, (field, name)).fetchone()
            run_id, finished = int(row[0]), int(row[1])
            last = self._last(run_id)
            if not resume:
                raise InputError(
                    self._source, f"a new run name in field {field!r} (resume=False)",
                    f"existing run {name!r} (id {run_id}, last frame {last})",
                )
            self._same_run(name, field, row[2], meta or {})
            checkpoint = self._checkpoint_of(run_id, last, name)
            if finished:
                self._x("UPDATE runs SET finished = 0 WHERE run_id = ?", (run_id,))
            return RunInfo(run_id, field, name, True, last, checkpoint)

        info = self._run_write(body)
        self._current[field] = info.run_id
        return info

    def _same_run(self, name: str, field: str, stored_json: Any, given: dict[str, Any]) -> None:
        """Refuse to resume run *name* for another source (or tracker) than it was recorded from."""
        keys = [k for k in RUN_IDENTITY_KEYS if k in given]
        if not keys:
            return
        try:
            stored = json.loads(stored_json)
        except (TypeError, ValueError):
            stored = None
        if not isinstance(stored, dict):
            raise InputError(
                self._source, f"run {name!r} (field {field!r}) with readable meta to compare its {keys[0]} with",
                "damaged run meta; start a new run with another name (--run NAME)",
            )
        for key in keys:
            if key in stored and stored[key] != given[key]:
                raise InputError(
                    self._source,
                    f"{key} {stored[key]!r} to resume run {name!r} (field {field!r}), which was recorded from it",
                    f"{key} {given[key]!r}; to start a new run over it, pass another run name (--run NAME)",
                )

    def _last(self, run_id: int) -> int | None:
        last = self._x("SELECT MAX(frame) FROM frames WHERE run_id = ?", (run_id,)).fetchone()[0]
        return None if last is None else int(last)

    def _checkpoint_of(self, run_id: int, last: int | None, name: str) -> dict[str, Any] | None:
        """The checkpoint stored with frame *last*; InputError when it is damaged (a resume needs it)."""
        row = self._x("SELECT frame, state_json FROM checkpoints WHERE run_id = ?", (run_id,)).fetchone()
        if row is None or last is None or row[0] != last:
            return None
        checkpoint = parse_checkpoint(row[1])
        if checkpoint is None:
            raise InputError(
                self._source, f"a readable checkpoint to resume run {name!r} (id {run_id}) after frame {last}",
                "a damaged checkpoint (not a JSON object); start a new run with another name (--run NAME)",
            )
        return checkpoint

    def _last_and_checkpoint(self, run_id: int) -> tuple[int | None, dict[str, Any] | None]:
        """The run's last frame and its checkpoint (None when there is none or it is damaged)."""
        last = self._last(run_id)
        row = self._x("SELECT frame, state_json FROM checkpoints WHERE run_id = ?", (run_id,)).fetchone()
        checkpoint = parse_checkpoint(row[1]) if row is not None and last is not None and row[0] == last else None
        return last, checkpoint

    def finish_run(self, run_id: int) -> None:
        """See :meth:`rowsight.act.ledger.base.Ledger.finish_run`."""
        self._writable()

        def body() -> None:
            cur = self._x("UPDATE runs SET finished = 1 WHERE run_id = ?", (int(run_id),))
            if cur.rowcount != 1:
                raise InputError(self._source, "the id of a run in this ledger", f"run_id {run_id}")

        self._run_write(body)

    def _run_row(self, run_id: int) -> tuple[str, int, int]:
        row = self._x("SELECT field, finished, contiguous FROM runs WHERE run_id = ?", (int(run_id),)).fetchone()
        if row is None:
            raise InputError(self._source, "the id of a run in this ledger", f"run_id {run_id}")
        return str(row[0]), int(row[1]), int(row[2])

    # ------------------------------------------------------------------ commit
    def commit(self, c: FrameCommit) -> CommitResult:
        """See :meth:`rowsight.act.ledger.base.Ledger.commit`."""
        if not isinstance(c, FrameCommit):
            raise InputError(self._source, "a FrameCommit", type(c).__name__)
        self._writable()
        state_json = None if c.checkpoint is None else dumps(c.checkpoint, "FrameCommit.checkpoint")
        return self._run_write(lambda: self._commit_body(c, state_json))

    def _commit_body(self, c: FrameCommit, state_json: str | None) -> CommitResult:
        field, finished, contiguous = self._run_row(c.run_id)
        if finished:
            raise InputError(self._source, "a commit to an unfinished run", f"run {c.run_id} is finished")
        last = self._x("SELECT MAX(frame) FROM frames WHERE run_id = ?", (c.run_id,)).fetchone()[0]
        if last is not None and c.frame <= last:
            raise InputError(
                self._source, f"frame numbers that increase within run {c.run_id}", f"frame {c.frame} after {last}"
            )
        if last is not None and contiguous and c.frame != last + 1:
            raise InputError(
                self._source, f"contiguous frame numbers in run {c.run_id}", f"frame {c.frame} after {last}"
            )
        self._x(
            "INSERT INTO frames (run_id, frame, t_s, x_robot_field_m, y_robot_field_m, yaw_robot_rad, committed_utc) "
            "VALUES (?, ?, ?, ?, ?, ?, ?)",
            (c.run_id, c.frame, c.t_s, c.x_robot_field_m, c.y_robot_field_m, c.yaw_robot_rad, utc_now()),
        )
        # Upserts and claims go in (plant_id, kind) order, so concurrent writers lock rows in one order.
        for p in sorted(c.plants, key=lambda p: p.plant_id):
            self._x(
                f"INSERT INTO plants (field, run_id, {_PLANT_COLS}) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) "
                "ON CONFLICT (field, run_id, plant_id) DO UPDATE SET x_field_m = excluded.x_field_m, "
                "y_field_m = excluded.y_field_m, radius_m = excluded.radius_m, class_id = excluded.class_id, "
                "last_frame = excluded.last_frame, last_t_s = excluded.last_t_s",
                (field, c.run_id, p.plant_id, p.x_field_m, p.y_field_m, p.radius_m, p.class_id, p.first_frame,
                 p.last_frame, p.first_t_s, p.last_t_s),
            )
        ok = [False] * len(c.claims)
        if c.claims:
            self._claim_lock(field, sorted({t.kind for t in c.claims}))
        for i in sorted(range(len(c.claims)), key=lambda i: (c.claims[i].plant_id, c.claims[i].kind)):
            t = c.claims[i]
            where = self._x(
                "SELECT x_field_m, y_field_m, radius_m FROM plants WHERE field = ? AND run_id = ? AND plant_id = ?",
                (field, c.run_id, t.plant_id),
            ).fetchone()
            if where is None:
                raise InputError(
                    self._source, "claims for plants this run recorded (earlier, or in the same commit)",
                    f"plant {t.plant_id} unknown in field {field!r} for run {c.run_id}",
                )
            if self._near_treated(field, t.kind, float(where[0]), float(where[1]), float(where[2]),
                                  c.run_id) is not None:
                continue  # another run treated the plant at this position
            new_id = self._insert(
                "INSERT INTO treatments (field, plant_id, kind, run_id, frame, t_s, dose_ml, nozzle, "
                "x_robot_field_m, y_robot_field_m, yaw_robot_rad, status, status_frame) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 'planned', ?) "
                "ON CONFLICT (field, run_id, plant_id, kind) DO NOTHING",
                (field, t.plant_id, t.kind, c.run_id, c.frame, t.t_s, t.dose_ml, t.nozzle,
                 t.x_robot_field_m, t.y_robot_field_m, t.yaw_robot_rad, c.frame),
                "treatment_id",
            )
            ok[i] = new_id is not None
        granted = {t.plant_id for t, k in zip(c.claims, ok, strict=True) if k}
        refused = {t.plant_id for t, k in zip(c.claims, ok, strict=True) if not k} - granted
        # A valve may only move for a plant this run claimed: in an earlier commit, or granted in this one.
        # Events and status updates for a claim refused in this very commit (another writer treated the
        # plant first) are dropped and reported, never recorded: the app sends only what was committed.
        events = [e for e in c.events if e.plant_id not in refused]
        dropped = tuple(e for e in c.events if e.plant_id in refused)
        for pid in sorted({e.plant_id for e in events} - granted):
            if self._x(
                "SELECT 1 FROM treatments WHERE run_id = ? AND plant_id = ? AND frame < ? LIMIT 1",
                (c.run_id, pid, c.frame),
            ).fetchone() is None:
                raise InputError(
                    self._source,
                    "valve events for plants this run claimed (earlier, or granted in the same commit)",
                    f"plant {pid} in frame {c.frame}",
                )
        for pid, kind, status in c.status_updates:
            if pid in refused and kind == next((t.kind for t in c.claims if t.plant_id == pid), kind):
                continue
            row = self._x(
                "SELECT treatment_id, run_id, status FROM treatments "
                "WHERE field = ? AND run_id = ? AND plant_id = ? AND kind = ?",
                (field, c.run_id, pid, kind),
            ).fetchone()
            if row is None:
                raise InputError(self._source, f"status updates for treatments of run {c.run_id}",
                                 f"no {kind!r} treatment of plant {pid} in run {c.run_id}")
            if row[2] == status:
                continue
            if status == "released":
                if row[2] != "planned" or self._x(
                    "SELECT 1 FROM valve_events WHERE run_id = ? AND plant_id = ? LIMIT 1", (c.run_id, pid)
                ).fetchone() is not None or any(e.plant_id == pid for e in events):
                    raise InputError(self._source, "a release of a planned claim no valve was opened for",
                                     f"plant {pid} {kind!r} ({row[2]!r})")
                self._x("DELETE FROM treatments WHERE treatment_id = ?", (row[0],))
                continue
            if row[2] != "planned":
                raise InputError(
                    self._source, "a status change from 'planned'", f"plant {pid} {kind!r}: {row[2]!r} -> {status!r}"
                )
            self._x("UPDATE treatments SET status = ?, status_frame = ? WHERE treatment_id = ?",
                    (status, c.frame, row[0]))
        for seq, e in enumerate(events):
            self._x(
                "INSERT INTO valve_events (run_id, frame, seq, t_s, nozzle, plant_id, action) "
                "VALUES (?, ?, ?, ?, ?, ?, ?)",
                (c.run_id, c.frame, seq, e.t_s, e.nozzle, e.plant_id, e.action),
            )
        if state_json is None:
            self._x("DELETE FROM checkpoints WHERE run_id = ?", (c.run_id,))
        else:
            self._x(
                "INSERT INTO checkpoints (run_id, frame, state_json) VALUES (?, ?, ?) "
                "ON CONFLICT (run_id) DO UPDATE SET frame = excluded.frame, state_json = excluded.state_json",
                (c.run_id, c.frame, state_json),
            )
        return CommitResult(
            claimed=tuple(t.plant_id for t, k in zip(c.claims, ok, strict=True) if k),
            rejected=tuple(t.plant_id for t, k in zip(c.claims, ok, strict=True) if not k),
            dropped_events=dropped,
        )

    # ------------------------------------------------------------------ reads
    def last_frame(self, run_id: int) -> int | None:
        """See :meth:`rowsight.act.ledger.base.Ledger.last_frame`."""
        self._run_row(run_id)
        last = self._x("SELECT MAX(frame) FROM frames WHERE run_id = ?", (int(run_id),)).fetchone()[0]
        return None if last is None else int(last)

    def _near_treated(
        self, field: str, kind: str, x: float, y: float, radius_m: float, exclude_run_id: int | None
    ) -> tuple[int, int] | None:
        """(run_id, plant_id) of a treatment of *kind* by another run at this position, else None."""
        d = max(float(radius_m), 0.0) + self.same_plant_tolerance_m
        row = self._x(_NEAR_TREATED, (field, kind, -1 if exclude_run_id is None else int(exclude_run_id),
                                      x - d, x + d, y - d, y + d, x, x, y, y, d * d)).fetchone()
        return None if row is None else (int(row[0]), int(row[1]))

    def _run_for(self, field: str, run_id: int | None) -> int | None:
        """*run_id*, else the field's current run (last opened by this object), else None (any run)."""
        if run_id is not None:
            return int(run_id)
        return self._current.get(field) if hasattr(self, "_current") else None

    def is_treated(self, field: str, plant_id: int, kind: str, run_id: int | None = None) -> bool:
        """See :meth:`rowsight.act.ledger.base.Ledger.is_treated`."""
        rid = self._run_for(field, run_id)
        if rid is None:  # no run: the id of any run (ids of two runs may name different plants)
            return self._x("SELECT 1 FROM treatments WHERE field = ? AND plant_id = ? AND kind = ? LIMIT 1",
                           (field, int(plant_id), kind)).fetchone() is not None
        if self._x(
            "SELECT 1 FROM treatments WHERE field = ? AND run_id = ? AND plant_id = ? AND kind = ? LIMIT 1",
            (field, rid, int(plant_id), kind),
        ).fetchone() is not None:
            return True
        where = self._x(
            "SELECT x_field_m, y_field_m, radius_m FROM plants WHERE field = ? AND run_id = ? AND plant_id = ?",
            (field, rid, int(plant_id)),
        ).fetchone()
        if where is None:
            return False
        return self._near_treated(field, kind, float(where[0]), float(where[1]), float(where[2]), rid) is not None

    def treated_ids(self, field: str, kind: str, run_id: int | None = None) -> set[int]:
        """See :meth:`rowsight.act.ledger.base.Ledger.treated_ids`."""
        rid = self._run_for(field, run_id)
        if rid is None:  # no run: the ids of every run's treatments (ids of two runs may name different plants)
            rows = self._x("SELECT plant_id FROM treatments WHERE field = ? AND kind = ?", (field, kind)).fetchall()
            return {int(r[0]) for r in rows}
        own = self._x("SELECT plant_id FROM treatments WHERE field = ? AND run_id = ? AND kind = ?",
                      (field, rid, kind)).fetchall()
        tol = self.same_plant_tolerance_m
        others = self._x(
            "SELECT q.plant_id FROM plants q WHERE q.field = ? AND q.run_id = ? AND EXISTS ("
            "SELECT 1 FROM treatments t JOIN plants p "
            "ON p.field = t.field AND p.run_id = t.run_id AND p.plant_id = t.plant_id "
            "WHERE t.field = q.field AND t.kind = ? AND t.run_id <> q.run_id "
            "AND p.x_field_m BETWEEN q.x_field_m - q.radius_m - ? AND q.x_field_m + q.radius_m + ? "
            "AND p.y_field_m BETWEEN q.y_field_m - q.radius_m - ? AND q.y_field_m + q.radius_m + ? "
            "AND (p.x_field_m - q.x_field_m) * (p.x_field_m - q.x_field_m) "
            "+ (p.y_field_m - q.y_field_m) * (p.y_field_m - q.y_field_m) "
            "<= (q.radius_m + ?) * (q.radius_m + ?))",
            (field, rid, kind, tol, tol, tol, tol, tol, tol),
        ).fetchall()
        return {int(r[0]) for r in own} | {int(r[0]) for r in others}

    def treated_at(
        self, field: str, kind: str, x_field_m: float, y_field_m: float, radius_m: float,
        exclude_run_id: int | None = None,
    ) -> bool:
        """See :meth:`rowsight.act.ledger.base.Ledger.treated_at`."""
        return self._near_treated(field, kind, float(x_field_m), float(y_field_m), float(radius_m),
                                  exclude_run_id) is not None

    def treatments(self, field: str | None = None, run_id: int | None = None) -> list[Treatment]:
        """See :meth:`rowsight.act.ledger.base.Ledger.treatments`."""
        where, params = [], []
        if field is not None:
            where.append("field = ?")
            params.append(field)
        if run_id is not None:
            where.append("run_id = ?")
            params.append(int(run_id))
        clause = f" WHERE {' AND '.join(where)}" if where else ""
        rows = self._x(f"SELECT {_TREATMENT_COLS} FROM treatments{clause} ORDER BY treatment_id", tuple(params))
        return [Treatment(*r) for r in rows.fetchall()]

    def valve_events(self, run_id: int) -> list[ValveEvent]:
        """See :meth:`rowsight.act.ledger.base.Ledger.valve_events`."""
        rows = self._x(f"SELECT {_EVENT_COLS} FROM valve_events WHERE run_id = ? ORDER BY event_id", (int(run_id),))
        return [ValveEvent(*r) for r in rows.fetchall()]

    def plants(self, field: str, run_id: int | None = None) -> list[PlantRecord]:
        """See :meth:`rowsight.act.ledger.base.Ledger.plants`."""
        if run_id is None:
            rows = self._x(f"SELECT {_PLANT_COLS} FROM plants WHERE field = ? ORDER BY run_id, plant_id", (field,))
        else:
            rows = self._x(f"SELECT {_PLANT_COLS} FROM plants WHERE field = ? AND run_id = ? ORDER BY plant_id",
                           (field, int(run_id)))
        return [PlantRecord(*r) for r in rows.fetchall()]

    def runs(self, field: str | None = None) -> list[RunInfo]:
        """See :meth:`rowsight.act.ledger.base.Ledger.runs`."""
        sql = "SELECT run_id, field, name FROM runs"
        rows = (self._x(sql + " WHERE field = ? ORDER BY run_id", (field,)) if field is not None
                else self._x(sql + " ORDER BY run_id")).fetchall()
        out = []
        for run_id, fld, name in rows:
            last, checkpoint = self._last_and_checkpoint(int(run_id))
            out.append(RunInfo(int(run_id), str(fld), str(name), False, last, checkpoint))
        return out

    # ------------------------------------------------------------------ check
    def check(self) -> LedgerCheck:
        """See :meth:`rowsight.act.ledger.base.Ledger.check`."""
        return check_ledger(self)

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """See :meth:`rowsight.act.ledger.base.Ledger.close`."""
        conn, self._conn = self._conn, None
        if conn is not None:
            conn.close()

    def __enter__(self) -> SqlLedger:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._source!r})"


@contextmanager
def nothing() -> Iterator[None]:
    """A context manager that does nothing (a dialect hook that needs none)."""
    yield
