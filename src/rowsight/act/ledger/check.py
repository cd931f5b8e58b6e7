"""The ledger's own consistency check (:meth:`rowsight.act.ledger.base.Ledger.check`) for SQL backends.

Every query runs inside one read snapshot and its own guard, so a damaged ledger (a dropped table, a
foreign row) is reported line by line instead of raising.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from rowsight.act.ledger.base import LedgerCheck, LedgerError
from rowsight.act.ledger.events import EVENT_NAMES
from rowsight.act.ledger.schema import APP, INDEXES, SCHEMA_VERSION, TABLES

if TYPE_CHECKING:
    from rowsight.act.ledger.sql import SqlLedger

_MAX_LINES = 10  # problems listed per kind


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _loads(text: Any) -> Any:
    """Parsed JSON, or None when *text* is not JSON (or not text)."""
    try:
        return json.loads(text)
    except (TypeError, ValueError):
        return None


def check_ledger(led: SqlLedger) -> LedgerCheck:
    """Run :meth:`rowsight.act.ledger.base.Ledger.check` on a SQL ledger (see there for what it checks)."""
    problems: list[str] = []

    def q(sql: str, params: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
        try:
            with led._guard():
                return [tuple(r) for r in led._x(sql, params).fetchall()]
        except (led._db_error, LedgerError) as exc:
            problems.append(f"query failed ({_first_line(exc)}): {' '.join(sql.split()[:6])} …")
            return []

    def report(rows: list[Any], line: Callable[[Any], str]) -> None:
        problems.extend(line(r) for r in rows[:_MAX_LINES])
        if len(rows) > _MAX_LINES:
            problems.append(f"… and {len(rows) - _MAX_LINES} more like the last")

    with led._snapshot():
        counts = _check_meta(led, q, problems)
        report(q("SELECT field, run_id, plant_id, kind, COUNT(*) FROM treatments "
                 "GROUP BY field, run_id, plant_id, kind HAVING COUNT(*) > 1 ORDER BY field, run_id, plant_id, kind"),
               lambda r: f"plant {r[2]} of run {r[1]} in field {r[0]!r} has {r[4]} {r[3]!r} treatments "
                         "(at most 1 allowed)")
        tol = float(getattr(led, "same_plant_tolerance_m", 0.0))
        report(q("SELECT b.field, b.kind, b.run_id, b.plant_id, a.run_id, a.plant_id, "
                 "(pa.x_field_m - pb.x_field_m) * (pa.x_field_m - pb.x_field_m) "
                 "+ (pa.y_field_m - pb.y_field_m) * (pa.y_field_m - pb.y_field_m) "
                 "FROM treatments b JOIN plants pb ON pb.field = b.field AND pb.run_id = b.run_id "
                 "AND pb.plant_id = b.plant_id JOIN treatments a ON a.field = b.field AND a.kind = b.kind "
                 "AND a.run_id <> b.run_id AND a.treatment_id < b.treatment_id JOIN plants pa "
                 "ON pa.field = a.field AND pa.run_id = a.run_id AND pa.plant_id = a.plant_id "
                 "WHERE pa.x_field_m BETWEEN pb.x_field_m - pb.radius_m - ? AND pb.x_field_m + pb.radius_m + ? "
                 "AND (pa.x_field_m - pb.x_field_m) * (pa.x_field_m - pb.x_field_m) "
                 "+ (pa.y_field_m - pb.y_field_m) * (pa.y_field_m - pb.y_field_m) "
                 "<= (pb.radius_m + ?) * (pb.radius_m + ?) ORDER BY b.treatment_id", (tol, tol, tol, tol)),
               lambda r: f"plant {r[3]} of run {r[2]} in field {r[0]!r} is treated {r[1]!r} at "
                         f"{float(r[6]) ** 0.5:.3f} m from plant {r[5]} of run {r[4]}, treated before it: "
                         f"one plant treated twice (tolerance {tol} m)")
        report(q("SELECT t.field, t.plant_id, t.kind, t.run_id FROM treatments t LEFT JOIN plants p "
                 "ON p.field = t.field AND p.run_id = t.run_id AND p.plant_id = t.plant_id WHERE p.plant_id IS NULL"),
               lambda r: f"{r[2]!r} treatment of plant {r[1]} of run {r[3]} in field {r[0]!r}: "
                         "the plant is not in the ledger")
        for run_id, meta_json in q("SELECT run_id, meta_json FROM runs ORDER BY run_id"):
            if not isinstance(_loads(meta_json), dict):
                problems.append(f"run {run_id}: meta is not a JSON object (damaged)")
        report(q("SELECT t.plant_id, t.run_id, t.field FROM treatments t LEFT JOIN runs r ON r.run_id = t.run_id "
                 "WHERE r.run_id IS NULL OR r.field <> t.field"),
               lambda r: f"treatment of plant {r[0]} names run {r[1]}, which is not a run of field {r[2]!r}")
        report(q("SELECT t.plant_id, t.run_id, t.frame FROM treatments t LEFT JOIN frames f "
                 "ON f.run_id = t.run_id AND f.frame = t.frame WHERE f.frame IS NULL"),
               lambda r: f"treatment of plant {r[0]} names frame {r[2]} of run {r[1]}, which was never committed")
        report(q("SELECT run_id, frame, prev FROM (SELECT run_id, frame, LAG(frame) OVER "
                 "(PARTITION BY run_id ORDER BY frame_seq) AS prev FROM frames) s "
                 "WHERE prev IS NOT NULL AND frame <= prev ORDER BY run_id"),
               lambda r: f"run {r[0]}: frame {r[1]} committed after frame {r[2]} (frames must increase)")
        report(q("SELECT r.run_id, COUNT(f.frame), MIN(f.frame), MAX(f.frame) FROM runs r JOIN frames f "
                 "ON f.run_id = r.run_id WHERE r.contiguous = 1 GROUP BY r.run_id "
                 "HAVING MAX(f.frame) - MIN(f.frame) + 1 <> COUNT(f.frame) ORDER BY r.run_id"),
               lambda r: f"contiguous run {r[0]}: {r[1]} frames committed between {r[2]} and {r[3]} (gaps)")
        for run_id, frame, state, last in q(
            "SELECT c.run_id, c.frame, c.state_json, (SELECT MAX(f.frame) FROM frames f WHERE f.run_id = c.run_id) "
            "FROM checkpoints c ORDER BY c.run_id"
        ):
            if frame != last:
                problems.append(f"run {run_id}: checkpoint of frame {frame}, but last committed frame is {last}")
            if not isinstance(_loads(state), dict):
                problems.append(f"run {run_id}: checkpoint is damaged (not a JSON object): the run cannot be "
                                "resumed; its treatments are intact")
        report(q("SELECT e.run_id, e.plant_id, COUNT(*) FROM valve_events e WHERE NOT EXISTS "
                 "(SELECT 1 FROM treatments t WHERE t.run_id = e.run_id AND t.plant_id = e.plant_id) "
                 "GROUP BY e.run_id, e.plant_id ORDER BY e.run_id, e.plant_id"),
               lambda r: f"run {r[0]}: {r[2]} valve event(s) for plant {r[1]}, which this run never claimed")
        # A plant is sprayed by a pulse opened for it, or by one opened for a neighbour that ran over it
        # (merged pulses): either way some valve of the run opened at or before it was marked.
        report(q("SELECT t.run_id, t.plant_id, t.kind FROM treatments t WHERE t.status = 'sprayed' AND NOT EXISTS "
                 "(SELECT 1 FROM valve_events e WHERE e.run_id = t.run_id AND e.action = 'open' AND "
                 "(e.plant_id = t.plant_id OR e.frame <= t.status_frame)) ORDER BY t.run_id, t.plant_id"),
               lambda r: f"run {r[0]}: plant {r[1]} marked {r[2]!r} 'sprayed' without a valve-open event")
        report(q("SELECT r.run_id, r.name, COUNT(*) FROM treatments t JOIN runs r ON r.run_id = t.run_id "
                 "WHERE r.finished = 1 AND t.status = 'planned' GROUP BY r.run_id, r.name ORDER BY r.run_id"),
               lambda r: f"finished run {r[0]} ({r[1]!r}) left {r[2]} treatment(s) 'planned' (sprayed or not?)")
        report([r for r in q("SELECT event_id, kind, name FROM run_events ORDER BY event_id")
                if r[2] not in EVENT_NAMES.get(str(r[1]), ())],
               lambda r: f"run event {r[0]}: unknown {r[1]} {r[2]!r}")
        report(q("SELECT e.event_id, e.run_id, e.field FROM run_events e JOIN runs r ON r.run_id = e.run_id "
                 "WHERE r.field <> e.field ORDER BY e.event_id"),
               lambda r: f"run event {r[0]} names run {r[1]}, which is not a run of field {r[2]!r}")
        counts["open_valves"] = _check_valves(q, problems)
    return LedgerCheck(ok=not problems, problems=tuple(problems), counts=counts)

def _check_meta(led: SqlLedger, q: Callable[..., list[tuple[Any, ...]]], problems: list[str]) -> dict[str, int]:
    meta = {str(k): str(v) for k, v in q("SELECT key, value FROM meta")}
    if meta.get("app") != APP:
        problems.append(f"meta.app is {meta.get('app')!r}, expected {APP!r}")
    version = meta.get("schema_version")
    if version != str(SCHEMA_VERSION):
        problems.append(f"schema version {version!r}, expected {SCHEMA_VERSION}")
    try:
        with led._guard():
            objects = led._schema_objects()
    except led._db_error as exc:
        objects = set()
        problems.append(f"cannot list the schema: {_first_line(exc)}")
    missing = [n for n in (*TABLES, *INDEXES) if n not in objects]
    if missing:
        problems.append(f"schema objects missing: {', '.join(missing)}")
    counts: dict[str, int] = {"schema_version": int(version) if version and version.isdigit() else -1}
    for key, sql in (
        ("runs", "SELECT COUNT(*) FROM runs"),
        ("frames", "SELECT COUNT(*) FROM frames"),
        ("plants", "SELECT COUNT(*) FROM plants"),
        ("treatments", "SELECT COUNT(*) FROM treatments"),
        ("valve_events", "SELECT COUNT(*) FROM valve_events"),
        ("run_events", "SELECT COUNT(*) FROM run_events"),
    ):
        rows = q(sql)
        counts[key] = int(rows[0][0]) if rows else -1
    by_status = dict(q("SELECT status, COUNT(*) FROM treatments GROUP BY status"))
    for status in ("planned", "sprayed", "failed"):
        counts[status] = int(by_status.pop(status, 0))
    for status, n in by_status.items():
        problems.append(f"{n} treatment(s) with unknown status {status!r}")
    return counts

def _check_valves(q: Callable[..., list[tuple[Any, ...]]], problems: list[str]) -> int:
    """Pair opens with closes per run and nozzle; returns how many valves are left open."""
    rows = q("SELECT e.run_id, e.frame, e.nozzle, e.plant_id, e.action, r.finished FROM valve_events e "
             "JOIN runs r ON r.run_id = e.run_id ORDER BY e.run_id, e.event_id")
    open_now: dict[tuple[int, int], tuple[int, int]] = {}  # (run, nozzle) -> (plant, frame)
    finished: dict[int, int] = {}
    found: list[str] = []
    for run_id, frame, nozzle, plant_id, action, fin in rows:
        finished[run_id] = int(fin)
        key = (run_id, nozzle)
        if action == "open":
            if key in open_now:
                p, f = open_now[key]
                found.append(f"run {run_id} nozzle {nozzle}: opened for plant {plant_id} in frame {frame} "
                             f"while still open for plant {p} (frame {f})")
            open_now[key] = (plant_id, frame)
        elif key in open_now:
            p, _ = open_now.pop(key)
            if p != plant_id:
                found.append(f"run {run_id} nozzle {nozzle}: closed for plant {plant_id} in frame {frame} "
                             f"but was open for plant {p}")
    for (run_id, nozzle), (p, f) in sorted(open_now.items()):
        if finished.get(run_id):
            found.append(f"finished run {run_id}: nozzle {nozzle} opened for plant {p} in frame {f} never closed")
    problems.extend(found[:_MAX_LINES])
    if len(found) > _MAX_LINES:
        problems.append(f"… and {len(found) - _MAX_LINES} more valve problems")
    return len(open_now)
