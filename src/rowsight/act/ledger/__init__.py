"""The treatment ledger: the durable record of plants and treatments, and the only place that decides
"already treated" (at most once per plant, treatment kind and field).

Open one by URL::

    from rowsight.act.ledger import open_ledger, FrameCommit, Treatment

    with open_ledger("sqlite:///out/ledger.db") as ledger:       # or postgresql://user@host:5432/db
        run = ledger.open_run("row-07", field="north")           # resumes a run of that name
        result = ledger.commit(FrameCommit(run.run_id, frame, t_s, x, y, yaw, plants=..., claims=...))
        # command valves only for result.claimed; record the open + "sprayed" in a later commit

Read-only tools open it with ``open_ledger(url, read_only=True)``: nothing is created or changed, a
missing file is an error, and a read-only file or mount works.

See :mod:`rowsight.act.ledger.base` for the record types, the claim-before-spray ordering and how a plant
of one run is recognised as treated by another (field position).
"""

from __future__ import annotations

from collections.abc import Callable

from rowsight.act.ledger.base import (
    RUN_IDENTITY_KEYS,
    SAME_PLANT_TOLERANCE_M,
    TREATMENT_STATUSES,
    VALVE_ACTIONS,
    CommitResult,
    FrameCommit,
    Ledger,
    LedgerCheck,
    LedgerError,
    PlantRecord,
    RunInfo,
    Treatment,
    ValveEvent,
)
from rowsight.act.ledger.events import EVENT_NAMES, ControlWatch, RunEvent, spraying_stopped
from rowsight.act.ledger.export import ExportResult, export_report, export_treatments
from rowsight.act.ledger.postgres import PostgresLedger, redact
from rowsight.act.ledger.schema import SCHEMA_VERSION
from rowsight.act.ledger.sqlite import SqliteLedger
from rowsight.core.errors import InputError
from rowsight.core.registry import Registry

#: Ledger backends by URL scheme.
BACKENDS: Registry[Callable[..., Ledger]] = Registry("ledger URL scheme")
BACKENDS.register("sqlite")(SqliteLedger.from_url)
BACKENDS.register("postgresql")(PostgresLedger.from_url)
BACKENDS.register("postgres")(PostgresLedger.from_url)

URL_FORMS = "sqlite:///relative/path.db, sqlite:////absolute/path.db, postgresql://user@host:port/db"


def open_ledger(
    url: str, *, read_only: bool = False, same_plant_tolerance_m: float = SAME_PLANT_TOLERANCE_M
) -> Ledger:
    """Open (or create) the ledger at *url*.

    Args:
        url: ``sqlite:///relative/path.db``, ``sqlite:////absolute/path.db`` or
            ``postgresql://user[:password]@host:port/db`` (needs the ``postgres`` extra).
        read_only: open an existing ledger for reading only (``check``, export): a missing file or an
            empty database is an error, nothing is created, migrated or changed, and read-only files and
            mounts work. Writes then raise :class:`LedgerError`.
        same_plant_tolerance_m: the plant-identity rule's tolerance (metres; see
            :mod:`rowsight.act.ledger.base`): a treated plant of another run within the claimed plant's
            radius plus this distance is the same plant.

    Raises:
        InputError: an unknown scheme (the known ones are listed), or a database that is not a rowsight
            ledger, is damaged, or has a newer schema (it is left untouched); with *read_only*, also a
            missing file, an empty database or an older schema (migrate it first).
        RowsightError: psycopg is missing for a PostgreSQL URL.
    """
    if not isinstance(url, str):
        raise InputError(None, f"a ledger URL ({URL_FORMS})", type(url).__name__)
    scheme, sep, _ = url.partition("://")
    scheme = scheme.lower()
    if not sep or scheme not in BACKENDS:
        raise InputError(
            redact(url), f"a ledger URL with scheme one of {', '.join(BACKENDS.names())} ({URL_FORMS})",
            f"scheme {scheme!r}" if sep else "no scheme",
        )
    return BACKENDS.get(scheme)(url, read_only=read_only, same_plant_tolerance_m=same_plant_tolerance_m)


__all__ = [
    "BACKENDS",
    "EVENT_NAMES",
    "RUN_IDENTITY_KEYS",
    "SAME_PLANT_TOLERANCE_M",
    "SCHEMA_VERSION",
    "TREATMENT_STATUSES",
    "VALVE_ACTIONS",
    "CommitResult",
    "ControlWatch",
    "ExportResult",
    "FrameCommit",
    "Ledger",
    "LedgerCheck",
    "LedgerError",
    "PlantRecord",
    "PostgresLedger",
    "RunEvent",
    "RunInfo",
    "SqliteLedger",
    "Treatment",
    "ValveEvent",
    "export_report",
    "export_treatments",
    "open_ledger",
    "spraying_stopped",
]
