"""SQLite ledger backend (stdlib :mod:`sqlite3`).

Durability: WAL journal, ``synchronous=FULL`` (every commit is fsynced to the WAL before
:meth:`commit` returns, so it survives a SIGKILL and a power cut), foreign keys on, and one
``BEGIN IMMEDIATE … COMMIT`` per frame, so a killed process leaves either all of a frame or none of it.
Several processes may share one file: ``BEGIN IMMEDIATE`` serialises writers (each waits up to
``busy_timeout_s`` for the lock) and the unique index keeps each plant treated once per kind.

An existing file is first inspected read-only (``mode=ro&immutable=1``, which creates no ``-wal``/``-shm``
files either). A file that is not SQLite, is damaged, belongs to another application or has a newer
schema is refused with an :class:`~rowsight.core.errors.InputError` and left byte-for-byte as it was.
A missing file (and its folder) is created; so is the schema in an empty file.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from typing import Any, TypeVar
from urllib.parse import unquote, urlsplit

from rowsight.act.ledger.schema import classify, ddl, meta_rows
from rowsight.act.ledger.sql import SqlLedger, nothing, rowsight_version, utc_now
from rowsight.core.errors import InputError, RowsightError

R = TypeVar("R")

SQLITE_MAGIC = b"SQLite format 3\x00"
URL_FORMS = "sqlite:///relative/path.db or sqlite:////absolute/path.db"


def path_from_url(url: str) -> Path:
    """The file of an ``sqlite:///relative/path.db`` or ``sqlite:////absolute/path.db`` URL."""
    parts = urlsplit(url)
    if parts.scheme.lower() != "sqlite" or parts.netloc or parts.query or parts.fragment or len(parts.path) < 2:
        raise InputError(url, f"a ledger URL like {URL_FORMS}", "another form")
    return Path(unquote(parts.path[1:]))


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _tables_and_meta(conn: sqlite3.Connection) -> tuple[list[str], dict[str, str] | None]:
    """Table names and the ``meta`` mapping (None when there is no key/value ``meta`` table).

    Raises:
        sqlite3.DatabaseError: the file cannot be read (damaged).
    """
    tables = [r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")]
    if "meta" not in tables:
        return tables, None
    columns = {r[1] for r in conn.execute("PRAGMA table_info(meta)")}
    if not {"key", "value"} <= columns:
        return tables, None
    return tables, {str(k): str(v) for k, v in conn.execute("SELECT key, value FROM meta")}


def _integrity(conn: sqlite3.Connection) -> str | None:
    """None when ``PRAGMA quick_check`` passes, else its first complaint."""
    rows = [r[0] for r in conn.execute("PRAGMA quick_check")]
    return None if rows == ["ok"] else (rows[0] if rows else "no answer")


def _inspect(path: Path, *, immutable: bool) -> str:
    uri = f"{path.resolve().as_uri()}?mode=ro" + ("&immutable=1" if immutable else "")
    conn = sqlite3.connect(uri, uri=True)
    try:
        tables, meta = _tables_and_meta(conn)
        state = classify(str(path), tables, meta)
        if state == "ledger":
            problem = _integrity(conn)
            if problem is not None:
                raise sqlite3.DatabaseError(problem)
        return state
    finally:
        conn.close()


def probe(path: Path) -> str:
    """Inspect an existing file without changing it: ``"new"`` (empty) or ``"ledger"``.

    Raises:
        InputError: not an SQLite file, damaged, foreign (tables listed), or a newer schema version.
    """
    if path.is_dir():
        raise InputError(path, "an SQLite ledger file", "a directory")
    try:
        with path.open("rb") as f:
            head = f.read(100)
    except OSError as exc:
        raise InputError(path, "a readable ledger file", exc.strerror or str(exc)) from None
    if not head:
        return "new"
    if len(head) < 100 or not head.startswith(SQLITE_MAGIC):
        raise InputError(
            path, "an SQLite rowsight ledger", "a file that is not an SQLite database (file is not a database)"
        )
    try:
        return _inspect(path, immutable=True)
    except sqlite3.DatabaseError as exc:
        problem = _first_line(exc)
    # A -wal file means the main file alone may be behind (a writer is open or was killed): look again
    # through the WAL before calling the file damaged.
    if Path(f"{path}-wal").exists():
        try:
            return _inspect(path, immutable=False)
        except sqlite3.DatabaseError as exc:
            problem = _first_line(exc)
    raise InputError(path, "a readable SQLite rowsight ledger", f"a damaged SQLite file ({problem})")


class SqliteLedger(SqlLedger):
    """A ledger in one SQLite file.

    Args:
        path: the ledger file; created (with its folder) when missing.
        busy_timeout_s: how long a write waits for another process holding the file's write lock. Raising
            it tolerates longer stalls of a concurrent writer; lowering it reports them sooner.
    """

    _db_error = sqlite3.Error
    _integrity_error = sqlite3.IntegrityError

    def __init__(self, path: str | Path, *, busy_timeout_s: float = 30.0) -> None:
        self.path = Path(path)
        self._source = str(self.path)
        self._conn: sqlite3.Connection | None = None
        state = probe(self.path) if self.path.exists() else "new"
        try:
            if state == "new":
                self.path.parent.mkdir(parents=True, exist_ok=True)
            conn = sqlite3.connect(str(self.path), timeout=busy_timeout_s, isolation_level=None)
        except (OSError, sqlite3.Error) as exc:
            raise InputError(self.path, "a writable SQLite ledger file", _first_line(exc)) from None
        self._conn = conn
        try:
            mode = str(conn.execute("PRAGMA journal_mode=WAL").fetchone()[0]).lower()
            if mode != "wal":
                raise InputError(self.path, "a file system where SQLite can use a WAL journal", f"journal mode {mode}")
            conn.execute("PRAGMA synchronous=FULL")
            conn.execute("PRAGMA foreign_keys=ON")
            self._run_write(lambda: self._ensure_schema(state))
        except BaseException:
            self.close()
            raise

    @classmethod
    def from_url(cls, url: str) -> SqliteLedger:
        """Open ``sqlite:///relative/path.db`` or ``sqlite:////absolute/path.db``."""
        return cls(path_from_url(url))

    def _ensure_schema(self, probed: str) -> None:
        assert self._conn is not None
        tables, meta = _tables_and_meta(self._conn)
        state = classify(self._source, tables, meta)
        if state == "new":
            for stmt in ddl(pk="INTEGER PRIMARY KEY AUTOINCREMENT", int_type="INTEGER", real="REAL"):
                self._conn.execute(stmt)
            self._conn.executemany(
                "INSERT INTO meta (key, value) VALUES (?, ?)", meta_rows(utc_now(), rowsight_version())
            )
        elif probed == "new":  # another process created it meanwhile: check what it wrote
            problem = _integrity(self._conn)
            if problem is not None:
                raise InputError(self.path, "a readable SQLite rowsight ledger", f"a damaged SQLite file ({problem})")

    # ------------------------------------------------------------------ dialect hooks
    @contextmanager
    def _write(self) -> Iterator[None]:
        conn = self._conn
        if conn is None:
            raise RowsightError(f"{self._source}: the ledger is closed")
        conn.execute("BEGIN IMMEDIATE")
        try:
            yield
            conn.execute("COMMIT")
        except BaseException:
            if conn.in_transaction:
                conn.execute("ROLLBACK")
            raise

    @contextmanager
    def _snapshot(self) -> Iterator[None]:
        conn = self._conn
        if conn is None:
            raise RowsightError(f"{self._source}: the ledger is closed")
        conn.execute("BEGIN")
        try:
            yield
        finally:
            if conn.in_transaction:
                conn.execute("COMMIT")

    def _guard(self) -> AbstractContextManager[None]:
        return nothing()

    def _insert(self, sql: str, params: tuple[Any, ...], returning: str) -> int | None:
        cur = self._x(sql, params)
        return int(cur.lastrowid) if cur.rowcount == 1 and cur.lastrowid is not None else None

    def _schema_objects(self) -> set[str]:
        return {r[0] for r in self._x("SELECT name FROM sqlite_master WHERE type IN ('table', 'index')")}

    def _run_write(self, body: Callable[[], R]) -> R:
        try:
            return super()._run_write(body)
        except sqlite3.Error as exc:
            raise RowsightError(
                f"{self._source}: ledger write failed ({_first_line(exc)}); nothing of it was stored"
            ) from None
