"""The ledger schema (shared by the SQLite and PostgreSQL backends) and the "is this ours?" check.

Schema version 1::

    meta(key PK, value)                         app = 'rowsight-ledger', schema_version, created_utc, …
    runs(run_id PK, field, name, meta_json, contiguous 0/1, finished 0/1, created_utc)
                                                UNIQUE (field, name)
    frames(frame_seq PK, run_id → runs, frame, t_s, x_robot_field_m, y_robot_field_m, yaw_robot_rad,
           committed_utc)                       UNIQUE (run_id, frame); frame_seq grows in commit order
    plants(field, plant_id, x_field_m, y_field_m, radius_m, class_id, first_frame, last_frame,
           first_t_s, last_t_s, run_id → runs) PK (field, plant_id)
    treatments(treatment_id PK, field, plant_id, kind, run_id, frame, t_s, dose_ml, nozzle,
               x_robot_field_m, y_robot_field_m, yaw_robot_rad, status, status_frame)
                                                (field, plant_id) → plants, (run_id, frame) → frames,
                                                UNIQUE INDEX treatments_once (field, plant_id, kind)
    valve_events(event_id PK, run_id, frame, seq, t_s, nozzle, plant_id, action)
                                                (run_id, frame) → frames, UNIQUE (run_id, frame, seq)
    checkpoints(run_id PK → runs, frame, state_json)   (run_id, frame) → frames; latest only

``treatments_once`` is the exactly-once rule: a plant is treated at most once per kind per field.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from rowsight.core.errors import InputError

APP = "rowsight-ledger"
SCHEMA_VERSION = 1

TABLES: tuple[str, ...] = ("meta", "runs", "frames", "plants", "treatments", "valve_events", "checkpoints")
INDEXES: tuple[str, ...] = ("treatments_once", "treatments_run")

_DDL: tuple[str, ...] = (
    """CREATE TABLE meta (
        key TEXT PRIMARY KEY,
        value TEXT NOT NULL
    )""",
    """CREATE TABLE runs (
        run_id {pk},
        field TEXT NOT NULL,
        name TEXT NOT NULL,
        meta_json TEXT NOT NULL,
        contiguous {int} NOT NULL CHECK (contiguous IN (0, 1)),
        finished {int} NOT NULL DEFAULT 0 CHECK (finished IN (0, 1)),
        created_utc TEXT NOT NULL,
        CONSTRAINT runs_name UNIQUE (field, name)
    )""",
    """CREATE TABLE frames (
        frame_seq {pk},
        run_id {int} NOT NULL CONSTRAINT frames_run_fk REFERENCES runs (run_id),
        frame {int} NOT NULL,
        t_s {real} NOT NULL,
        x_robot_field_m {real} NOT NULL,
        y_robot_field_m {real} NOT NULL,
        yaw_robot_rad {real} NOT NULL,
        committed_utc TEXT NOT NULL,
        CONSTRAINT frames_once UNIQUE (run_id, frame)
    )""",
    """CREATE TABLE plants (
        field TEXT NOT NULL,
        plant_id {int} NOT NULL,
        x_field_m {real} NOT NULL,
        y_field_m {real} NOT NULL,
        radius_m {real} NOT NULL,
        class_id {int} NOT NULL,
        first_frame {int} NOT NULL,
        last_frame {int} NOT NULL,
        first_t_s {real} NOT NULL,
        last_t_s {real} NOT NULL,
        run_id {int} NOT NULL CONSTRAINT plants_run_fk REFERENCES runs (run_id),
        PRIMARY KEY (field, plant_id)
    )""",
    """CREATE TABLE treatments (
        treatment_id {pk},
        field TEXT NOT NULL,
        plant_id {int} NOT NULL,
        kind TEXT NOT NULL,
        run_id {int} NOT NULL,
        frame {int} NOT NULL,
        t_s {real} NOT NULL,
        dose_ml {real} NOT NULL,
        nozzle {int} NOT NULL,
        x_robot_field_m {real} NOT NULL,
        y_robot_field_m {real} NOT NULL,
        yaw_robot_rad {real} NOT NULL,
        status TEXT NOT NULL CONSTRAINT treatments_status CHECK (status IN ('planned', 'sprayed', 'failed')),
        status_frame {int} NOT NULL,
        CONSTRAINT treatments_plant_fk FOREIGN KEY (field, plant_id) REFERENCES plants (field, plant_id),
        CONSTRAINT treatments_frame_fk FOREIGN KEY (run_id, frame) REFERENCES frames (run_id, frame)
    )""",
    "CREATE UNIQUE INDEX treatments_once ON treatments (field, plant_id, kind)",
    "CREATE INDEX treatments_run ON treatments (run_id, plant_id)",
    """CREATE TABLE valve_events (
        event_id {pk},
        run_id {int} NOT NULL,
        frame {int} NOT NULL,
        seq {int} NOT NULL,
        t_s {real} NOT NULL,
        nozzle {int} NOT NULL,
        plant_id {int} NOT NULL,
        action TEXT NOT NULL CONSTRAINT valve_events_action CHECK (action IN ('open', 'close')),
        CONSTRAINT valve_events_frame_fk FOREIGN KEY (run_id, frame) REFERENCES frames (run_id, frame),
        CONSTRAINT valve_events_once UNIQUE (run_id, frame, seq)
    )""",
    """CREATE TABLE checkpoints (
        run_id {int} PRIMARY KEY CONSTRAINT checkpoints_run_fk REFERENCES runs (run_id),
        frame {int} NOT NULL,
        state_json TEXT NOT NULL,
        CONSTRAINT checkpoints_frame_fk FOREIGN KEY (run_id, frame) REFERENCES frames (run_id, frame)
    )""",
)


def ddl(*, pk: str, int_type: str, real: str) -> list[str]:
    """The CREATE statements in one SQL dialect.

    Args:
        pk: the auto-incrementing integer primary key column type.
        int_type: the 64-bit integer type.
        real: the double-precision type.
    """
    return [s.format(pk=pk, int=int_type, real=real) for s in _DDL]


def meta_rows(created_utc: str, rowsight_version: str) -> list[tuple[str, str]]:
    """The ``meta`` rows of a new ledger."""
    return [
        ("app", APP),
        ("schema_version", str(SCHEMA_VERSION)),
        ("created_utc", created_utc),
        ("created_by", f"rowsight {rowsight_version}"),
    ]


def _listing(names: Iterable[str], limit: int = 5) -> str:
    names = sorted(names)
    shown = ", ".join(names[:limit])
    return shown + (f", … ({len(names)} tables)" if len(names) > limit else "")


def classify(source: str, tables: Iterable[str], meta: Mapping[str, str] | None) -> str:
    """Decide whether an existing database is empty (``"new"``) or a rowsight ledger (``"ledger"``).

    Args:
        source: the file or URL, for messages.
        tables: names of the tables in it (SQLite's internal ``sqlite_*`` tables are ignored).
        meta: its ``meta`` table as a mapping, or None when there is none or it cannot be read.

    Raises:
        InputError: a foreign database (tables but no rowsight ``meta``), another application's ``meta``,
            a schema version newer than this rowsight knows, or a ledger with tables missing.
    """
    user = [t for t in tables if not t.startswith("sqlite_")]
    if not user:
        return "new"
    if meta is None:
        raise InputError(
            source, f"a rowsight ledger (a 'meta' table with app = '{APP}') or an empty database",
            f"a database with other tables: {_listing(user)}",
        )
    app = meta.get("app")
    if app != APP:
        raise InputError(
            source, f"a rowsight ledger (meta.app = '{APP}')", f"meta.app = {app!r}; tables: {_listing(user)}"
        )
    raw = meta.get("schema_version")
    try:
        version = int(raw) if raw is not None else None
    except ValueError:
        version = None
    if version is None or version < 1:
        raise InputError(source, "a rowsight ledger with an integer schema_version >= 1", repr(raw))
    if version > SCHEMA_VERSION:
        raise InputError(
            source, f"ledger schema version <= {SCHEMA_VERSION} (upgrade rowsight to open it)",
            f"schema version {version}",
        )
    missing = [t for t in TABLES if t not in user]
    if missing:
        raise InputError(source, "a complete rowsight ledger", f"missing tables: {', '.join(missing)}")
    return "ledger"
