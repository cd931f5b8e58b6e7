"""The ledger schema (shared by the SQLite and PostgreSQL backends), its migration, and the "is this ours?"
check.

Schema version 3::

    meta(key PK, value)                         app = 'rowsight-ledger', schema_version, created_utc, …
    runs(run_id PK, field, name, meta_json, contiguous 0/1, finished 0/1, created_utc)
                                                UNIQUE (field, name)
    frames(frame_seq PK, run_id → runs, frame, t_s, x_robot_field_m, y_robot_field_m, yaw_robot_rad,
           committed_utc)                       UNIQUE (run_id, frame); frame_seq grows in commit order
    plants(field, run_id → runs, plant_id, x_field_m, y_field_m, radius_m, class_id, first_frame,
           last_frame, first_t_s, last_t_s)     PK (field, run_id, plant_id); INDEX plants_xy (field, x_field_m)
    treatments(treatment_id PK, field, plant_id, kind, run_id, frame, t_s, dose_ml, nozzle,
               x_robot_field_m, y_robot_field_m, yaw_robot_rad, status, status_frame)
                                                (field, run_id, plant_id) → plants, (run_id, frame) → frames,
                                                UNIQUE INDEX treatments_once (field, run_id, plant_id, kind)
    valve_events(event_id PK, run_id, frame, seq, t_s, nozzle, plant_id, action)
                                                (run_id, frame) → frames, UNIQUE (run_id, frame, seq)
    checkpoints(run_id PK → runs, frame, state_json)   (run_id, frame) → frames; latest only
    run_events(event_id PK, field, kind, name, run_id → runs (NULL: the whole field), t_utc, detail)
                                                INDEX run_events_field (field, event_id); the console's
                                                controls and the robots' alarms (:mod:`rowsight.act.ledger.events`)

A plant id is the id one run's tracker gave it: plants and treatments are namespaced by run, so two runs
whose trackers both count from 1 never overwrite each other. ``treatments_once`` keeps one run from
treating its own plant twice; whether a plant of one run is a plant another run already treated is
decided by field position when the claim is committed (see :mod:`rowsight.act.ledger.sql`).

Version 1 keyed plants on ``(field, plant_id)`` and treatments on ``(field, plant_id, kind)``, so a second
run's tracker ids overwrote the first run's plants. :func:`migration` rebuilds those two tables: every
treatment keeps the plant row of its own run (the position stored in version 1 is copied when another run
had overwritten it — that position may be the other run's). Version 2 → 3 adds ``run_events``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from rowsight.core.errors import InputError

APP = "rowsight-ledger"
SCHEMA_VERSION = 3
#: Oldest schema version :func:`migration` can upgrade.
OLDEST_MIGRATABLE = 1

TABLES: tuple[str, ...] = ("meta", "runs", "frames", "plants", "treatments", "valve_events", "checkpoints",
                           "run_events")
INDEXES: tuple[str, ...] = ("treatments_once", "treatments_run", "plants_xy", "run_events_field")
#: Tables added by each schema version after the first (a ledger of an older version lacks them).
ADDED_TABLES: dict[int, tuple[str, ...]] = {3: ("run_events",)}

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
        run_id {int} NOT NULL CONSTRAINT plants_run_fk REFERENCES runs (run_id),
        plant_id {int} NOT NULL,
        x_field_m {real} NOT NULL,
        y_field_m {real} NOT NULL,
        radius_m {real} NOT NULL,
        class_id {int} NOT NULL,
        first_frame {int} NOT NULL,
        last_frame {int} NOT NULL,
        first_t_s {real} NOT NULL,
        last_t_s {real} NOT NULL,
        PRIMARY KEY (field, run_id, plant_id)
    )""",
    "CREATE INDEX plants_xy ON plants (field, x_field_m)",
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
        CONSTRAINT treatments_plant_fk FOREIGN KEY (field, run_id, plant_id)
            REFERENCES plants (field, run_id, plant_id),
        CONSTRAINT treatments_frame_fk FOREIGN KEY (run_id, frame) REFERENCES frames (run_id, frame)
    )""",
    "CREATE UNIQUE INDEX treatments_once ON treatments (field, run_id, plant_id, kind)",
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
    """CREATE TABLE run_events (
        event_id {pk},
        field TEXT NOT NULL,
        kind TEXT NOT NULL CONSTRAINT run_events_kind CHECK (kind IN ('control', 'alarm')),
        name TEXT NOT NULL,
        run_id {int} CONSTRAINT run_events_run_fk REFERENCES runs (run_id),
        t_utc TEXT NOT NULL,
        detail TEXT NOT NULL
    )""",
    "CREATE INDEX run_events_field ON run_events (field, event_id)",
)


def ddl(*, pk: str, int_type: str, real: str) -> list[str]:
    """The CREATE statements in one SQL dialect.

    Args:
        pk: the auto-incrementing integer primary key column type.
        int_type: the 64-bit integer type.
        real: the double-precision type.
    """
    return [s.format(pk=pk, int=int_type, real=real) for s in _DDL]


_COPY_PLANT = ("x_field_m, y_field_m, radius_m, class_id, first_frame, last_frame, first_t_s, last_t_s")
_COPY_TREATMENT = ("treatment_id, field, plant_id, kind, run_id, frame, t_s, dose_ml, nozzle, x_robot_field_m, "
                   "y_robot_field_m, yaw_robot_rad, status, status_frame")


def migration(from_version: int, *, pk: str, int_type: str, real: str) -> list[str]:
    """The statements that upgrade a ledger of *from_version* to :data:`SCHEMA_VERSION`, in one dialect.

    Run them in one write transaction, then set ``meta.schema_version``. Version 2 → 3 creates
    ``run_events`` (and its index); version 1 → 2 (and on to 3) rebuilds
    ``plants`` (now keyed per run) and ``treatments`` (its foreign key and unique index name the run): each
    version-1 plant row becomes the row of the run that last wrote it, and a treatment of another run gets
    a copy of that row (the only position version 1 kept). Treatment ids, and so the claim order, are kept.

    Args:
        from_version: the ledger's schema version (>= :data:`OLDEST_MIGRATABLE`).
        pk, int_type, real: the dialect's types, as for :func:`ddl`.

    Raises:
        InputError: a version this rowsight cannot upgrade.
    """
    if from_version == SCHEMA_VERSION:
        return []
    if from_version not in (1, 2):
        raise InputError(None, f"a ledger schema version from {OLDEST_MIGRATABLE} to {SCHEMA_VERSION}",
                         f"schema version {from_version}")
    statements = ddl(pk=pk, int_type=int_type, real=real)
    to_3 = [s for s in statements if "run_events" in s]
    if from_version == 2:
        return to_3
    new = [s for s in statements
           if " plants " in s or " plants_xy " in s or " treatments " in s or "ON treatments " in s]
    return [
        "CREATE TABLE plants_v1 AS SELECT * FROM plants",
        "CREATE TABLE treatments_v1 AS SELECT * FROM treatments",
        "DROP TABLE treatments",
        "DROP TABLE plants",
        *new,
        f"INSERT INTO plants (field, run_id, plant_id, {_COPY_PLANT}) "
        f"SELECT field, run_id, plant_id, {_COPY_PLANT} FROM plants_v1",
        f"INSERT INTO plants (field, run_id, plant_id, {_COPY_PLANT}) "
        f"SELECT DISTINCT t.field, t.run_id, t.plant_id, "
        + ", ".join(f"p.{c.strip()}" for c in _COPY_PLANT.split(","))
        + " FROM treatments_v1 t JOIN plants_v1 p ON p.field = t.field AND p.plant_id = t.plant_id "
        "WHERE p.run_id <> t.run_id",
        f"INSERT INTO treatments ({_COPY_TREATMENT}) SELECT {_COPY_TREATMENT} FROM treatments_v1 "
        "ORDER BY treatment_id",
        "DROP TABLE plants_v1",
        "DROP TABLE treatments_v1",
        *to_3,
    ]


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
    """Decide whether an existing database is empty (``"new"``), a rowsight ledger (``"ledger"``) or a
    ledger of an older schema version that :func:`migration` upgrades (``"old"``).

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
    version = schema_version(meta)
    if version is None or version < OLDEST_MIGRATABLE:
        raise InputError(source, f"a rowsight ledger with an integer schema_version >= {OLDEST_MIGRATABLE}",
                         repr(meta.get("schema_version")))
    if version > SCHEMA_VERSION:
        raise InputError(
            source, f"ledger schema version <= {SCHEMA_VERSION} (upgrade rowsight to open it)",
            f"schema version {version}",
        )
    added_later = {t for v, names in ADDED_TABLES.items() if v > version for t in names}
    missing = [t for t in TABLES if t not in user and t not in added_later]
    if missing:
        raise InputError(source, "a complete rowsight ledger", f"missing tables: {', '.join(missing)}")
    return "ledger" if version == SCHEMA_VERSION else "old"


def schema_version(meta: Mapping[str, str]) -> int | None:
    """The ``meta.schema_version`` as an integer, None when missing or not an integer."""
    raw = meta.get("schema_version")
    try:
        return int(raw) if raw is not None else None
    except ValueError:
        return None
