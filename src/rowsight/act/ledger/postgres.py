"""PostgreSQL ledger backend (``psycopg`` 3, the ``postgres`` extra, imported when first used).

Same schema and behaviour as the SQLite backend. Each commit is one transaction (READ COMMITTED); a
claim is ``INSERT … ON CONFLICT (field, plant_id, kind) DO NOTHING RETURNING``, so when two processes
claim the same plant at once, the second waits for the first and then gets nothing back: each plant is
claimed exactly once, whoever commits first. Writers take row locks in plant-id order (no deadlocks
between well-behaved writers); a transaction the server aborts anyway (deadlock, serialization failure)
is retried a few times. The ledger lives in the connection's current schema (``search_path``); a schema
with other tables, another application's ``meta`` or a newer schema version is refused and left as it was;
an older schema version is migrated in one transaction when opened for writing.

Claims of one field and kind are serialised by a transaction-scoped advisory lock, so that the
position half of the claim rule (another run's treated plant at this position) sees every claim
committed before it. A connection the server drops (restart, crash, network) ends in a one-line
:class:`~rowsight.act.ledger.base.LedgerError` naming the URL (password redacted); frames committed
before it are kept, and running the same command again resumes after them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar
from urllib.parse import urlsplit, urlunsplit

from rowsight.act.ledger.base import SAME_PLANT_TOLERANCE_M, LedgerError
from rowsight.act.ledger.schema import SCHEMA_VERSION, classify, ddl, meta_rows, schema_version
from rowsight.act.ledger.sql import SqlLedger, rowsight_version, utc_now
from rowsight.core.errors import InputError, RowsightError

R = TypeVar("R")

#: Advisory lock key held while creating the schema (two processes opening an empty database at once).
_SCHEMA_LOCK = 0x726F77736967  # "rowsig"
#: First key of the two-key advisory lock held by a commit with claims (the second: the field and kind's hash).
_CLAIM_LOCK = 0x726F7773  # "rows"
_RETRIES = 5


def import_psycopg() -> Any:
    """The ``psycopg`` module, or a :class:`RowsightError` naming the extra to install."""
    try:
        import psycopg
    except ImportError:
        raise RowsightError('PostgreSQL ledgers need psycopg 3: pip install "rowsight[postgres]"') from None
    return psycopg


def redact(url: str) -> str:
    """The URL with its password (if any) replaced by ``***``, for messages."""
    try:
        parts = urlsplit(url)
    except ValueError:
        return "<postgresql URL>"
    if parts.password is None:
        return url
    host = parts.netloc.rsplit("@", 1)[-1]
    return urlunsplit(parts._replace(netloc=f"{parts.username or ''}:***@{host}"))


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


class PostgresLedger(SqlLedger):
    """A ledger in one PostgreSQL database (its current schema).

    Args:
        url: ``postgresql://user[:password]@host:port/db`` (any libpq URL or conninfo).
        connect_timeout_s: how long to wait for the server before giving up.
        read_only: open for reading only: an empty database is refused (no schema is created), an older
            schema is not migrated, the session is ``default_transaction_read_only``, and every write
            raises :class:`~rowsight.act.ledger.base.LedgerError`.
        same_plant_tolerance_m: see :mod:`rowsight.act.ledger.base` (plant identity).
    """

    def __init__(
        self, url: str, *, connect_timeout_s: int = 10, read_only: bool = False,
        same_plant_tolerance_m: float = SAME_PLANT_TOLERANCE_M,
    ) -> None:
        pg = import_psycopg()
        self._pg = pg
        self._source = redact(url)
        self._init_common(read_only=read_only, same_plant_tolerance_m=same_plant_tolerance_m)
        self._db_error = pg.Error
        self._integrity_error = pg.errors.IntegrityError
        self._sql_cache: dict[str, str] = {}
        self._conn = None
        try:
            self._conn = pg.connect(
                url, autocommit=True, connect_timeout=connect_timeout_s, application_name="rowsight-ledger"
            )
        except pg.Error as exc:
            raise InputError(self._source, "a reachable PostgreSQL database", _first_line(exc)) from None
        try:
            if read_only:
                self._x("SET default_transaction_read_only = on")
            self._init_schema()
        except BaseException:
            self.close()
            raise

    @classmethod
    def from_url(cls, url: str, **options: Any) -> PostgresLedger:
        """Open ``postgresql://user@host:port/db`` (options: see the class)."""
        return cls(url, **options)

    def _lost(self) -> bool:
        conn = self._conn
        return conn is not None and bool(getattr(conn, "broken", False) or conn.closed)

    def _lost_error(self, exc: BaseException) -> LedgerError:
        return LedgerError(
            f"{self._source}: lost the connection to the ledger server ({_first_line(exc)}); frames committed "
            "before are kept: run the same command again to resume"
        )

    def _x(self, sql: str, params: tuple[Any, ...] = ()) -> Any:
        try:
            return super()._x(sql, params)
        except self._pg.Error as exc:
            if self._lost():
                raise self._lost_error(exc) from None
            raise

    def _dialect_types(self) -> dict[str, str]:
        return {"pk": "BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY", "int_type": "BIGINT",
                "real": "DOUBLE PRECISION"}

    def _after_migration(self) -> None:
        self._x("SELECT setval(pg_get_serial_sequence('treatments', 'treatment_id'), "
                "COALESCE(MAX(treatment_id), 0) + 1, false) FROM treatments")

    def _claim_lock(self, field: str, kinds: list[str]) -> None:
        for kind in kinds:  # sorted by the caller: every writer takes them in one order
            self._x("SELECT pg_advisory_xact_lock(?, hashtext(?))", (_CLAIM_LOCK, f"{field}\x1f{kind}"))

    def close(self) -> None:
        """See :meth:`rowsight.act.ledger.base.Ledger.close` (never raises for a lost connection)."""
        try:
            super().close()
        except self._pg.Error:
            self._conn = None

    def _tables_and_meta(self) -> tuple[list[str], dict[str, str] | None]:
        if self._x("SELECT current_schema()").fetchone()[0] is None:
            raise InputError(self._source, "a search_path naming a schema for the ledger", "none")
        tables = [r[0] for r in self._x(
            "SELECT c.relname FROM pg_class c JOIN pg_namespace n ON n.oid = c.relnamespace "
            "WHERE n.nspname = current_schema() AND c.relkind IN ('r', 'p', 'v', 'm', 'f') ORDER BY c.relname"
        ).fetchall()]
        if "meta" not in tables:
            return tables, None
        columns = {r[0] for r in self._x(
            "SELECT a.attname FROM pg_attribute a JOIN pg_class c ON c.oid = a.attrelid "
            "JOIN pg_namespace n ON n.oid = c.relnamespace "
            "WHERE n.nspname = current_schema() AND c.relname = 'meta' AND a.attnum > 0 AND NOT a.attisdropped"
        ).fetchall()}
        if not {"key", "value"} <= columns:
            return tables, None
        return tables, {str(k): str(v) for k, v in self._x("SELECT key, value FROM meta").fetchall()}

    def _init_schema(self) -> None:
        try:
            tables, meta = self._tables_and_meta()
        except self._pg.Error as exc:
            raise InputError(self._source, "a readable ledger database", _first_line(exc)) from None
        state = classify(self._source, tables, meta)
        if state == "ledger":
            return
        if self._read_only:
            if state == "new":
                raise InputError(self._source, "a database holding a rowsight ledger (check the URL; read-only "
                                 "commands create none)", "an empty database")
            raise InputError(
                self._source, f"ledger schema version {SCHEMA_VERSION} (run `rowsight ledger migrate --ledger URL` "
                "once to upgrade it)", f"schema version {schema_version(meta or {})}",
            )

        def create() -> None:
            self._x("SELECT pg_advisory_xact_lock(?)", (_SCHEMA_LOCK,))
            tables, meta = self._tables_and_meta()
            state = classify(self._source, tables, meta)
            if state == "new":
                for stmt in ddl(**self._dialect_types()):
                    self._x(stmt)
                for row in meta_rows(utc_now(), rowsight_version()):
                    self._x("INSERT INTO meta (key, value) VALUES (?, ?)", row)
            elif state == "old":
                version = schema_version(meta or {})
                assert version is not None
                self.opened_schema_version = version
                self._migrate(version)

        self._run_write(create)

    # ------------------------------------------------------------------ dialect hooks
    def _sql(self, sql: str) -> str:
        out = self._sql_cache.get(sql)
        if out is None:
            out = self._sql_cache[sql] = sql.replace("?", "%s")
        return out

    @contextmanager
    def _write(self) -> Iterator[None]:
        if self._conn is None:
            raise LedgerError(f"{self._source}: the ledger is closed")
        with self._conn.transaction():
            yield

    @contextmanager
    def _snapshot(self) -> Iterator[None]:
        if self._conn is None:
            raise LedgerError(f"{self._source}: the ledger is closed")
        with self._conn.transaction():
            self._x("SET TRANSACTION ISOLATION LEVEL REPEATABLE READ, READ ONLY")
            yield

    @contextmanager
    def _guard(self) -> Iterator[None]:
        with self._conn.transaction():  # a savepoint: a failed query does not spoil the snapshot
            yield

    def _insert(self, sql: str, params: tuple[Any, ...], returning: str) -> int | None:
        row = self._x(f"{sql} RETURNING {returning}", params).fetchone()
        return None if row is None else int(row[0])

    def _schema_objects(self) -> set[str]:
        return {r[0] for r in self._x(
            "SELECT c.relname FROM pg_class c JOIN pg_namespace n ON n.oid = c.relnamespace "
            "WHERE n.nspname = current_schema() AND c.relkind IN ('r', 'p', 'i', 'v', 'm')"
        ).fetchall()}

    def _run_write(self, body: Callable[[], R]) -> R:
        errors = self._pg.errors
        for attempt in range(_RETRIES):
            try:
                return super()._run_write(body)
            except LedgerError:
                raise
            except errors.TransactionRollback:  # deadlock or serialization failure: nothing was stored
                if attempt == _RETRIES - 1:
                    raise LedgerError(
                        f"{self._source}: ledger write aborted by the server {_RETRIES} times; nothing was stored"
                    ) from None
                time.sleep(0.01 * 2**attempt)
            except self._pg.Error as exc:
                if self._lost():
                    raise self._lost_error(exc) from None
                raise LedgerError(
                    f"{self._source}: ledger write failed ({_first_line(exc)}); it may not have been stored: "
                    "reopen the ledger and compare last_frame"
                ) from None
        raise AssertionError("unreachable")
