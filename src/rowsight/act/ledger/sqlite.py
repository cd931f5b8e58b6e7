"""SQLite ledger backend (stdlib :mod:`sqlite3`).

Durability: WAL journal, ``synchronous=FULL`` (every commit is fsynced to the WAL before
:meth:`commit` returns, so it survives a SIGKILL and a power cut), foreign keys on, and one
``BEGIN IMMEDIATE … COMMIT`` per frame, so a killed process leaves either all of a frame or none of it.
Several processes may share one file: ``BEGIN IMMEDIATE`` serialises writers (each waits up to
``busy_timeout_s`` for the lock) and the unique index keeps each plant treated once per kind.

The WAL is checkpointed into the main file while a run goes on (a passive checkpoint every
``checkpoint_every`` commits, and SQLite's own once the WAL passes ``wal_autocheckpoint_pages``) and fully on
:meth:`close` (``TRUNCATE``): the main file alone holds every frame committed up to the last checkpoint,
and all of them after a clean close. Checkpoints never weaken a commit's durability (that is the WAL's
fsync, before :meth:`commit` returns).

An existing file is first inspected read-only (``mode=ro&immutable=1``, which creates no ``-wal``/``-shm``
files either). A file that is not SQLite, is damaged, belongs to another application or has a newer
schema is refused with an :class:`~rowsight.core.errors.InputError` and left byte-for-byte as it was; so
is anything that is not a regular file (a directory, a FIFO, a device). A ledger of an older schema is
migrated (:func:`rowsight.act.ledger.schema.migration`) in one transaction when opened for writing.
A missing file (and its folder) is created; so is the schema in an empty file.

Opened with ``read_only=True`` (``rowsight ledger check|export``), nothing is created or changed: a
missing or empty file is refused, the file is opened ``mode=ro`` (works on a read-only file or mount),
and when SQLite cannot open it so (no write access to the ``-shm`` file) it is read ``immutable`` — allowed
only when no ``-wal`` holds frames the main file lacks.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from typing import Any, TypeVar
from urllib.parse import unquote, urlsplit

from rowsight.act.ledger.base import SAME_PLANT_TOLERANCE_M, CommitResult, FrameCommit, LedgerError
from rowsight.act.ledger.schema import SCHEMA_VERSION, classify, ddl, meta_rows, schema_version
from rowsight.act.ledger.sql import SqlLedger, nothing, rowsight_version, utc_now
from rowsight.core.errors import InputError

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


def _text(raw: bytes) -> str | bytes:
    """SQLite TEXT as str; bytes that are not UTF-8 (a damaged value) stay bytes instead of raising."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw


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
    if not path.is_file():
        raise InputError(path, "an SQLite ledger file", "not a regular file (a FIFO, socket or device)")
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
        path: the ledger file; created (with its folder) when missing, unless *read_only*.
        busy_timeout_s: how long a write waits for another process holding the file's write lock. Raising
            it tolerates longer stalls of a concurrent writer; lowering it reports them sooner.
        read_only: open for reading only: refuse a missing or empty file, change nothing (no ``-wal``
            when the file has none, no schema, no migration); every write raises
            :class:`~rowsight.act.ledger.base.LedgerError`.
        same_plant_tolerance_m: see :mod:`rowsight.act.ledger.base` (plant identity).
        checkpoint_every: commits between passive WAL checkpoints (>= 1). Fewer means a smaller WAL and
            more recent frames in the main file, at one more fsync of the main file each time.
        wal_autocheckpoint_pages: SQLite's own passive checkpoint once the WAL holds this many pages.
    """

    _db_error = sqlite3.Error
    _integrity_error = sqlite3.IntegrityError

    def __init__(
        self, path: str | Path, *, busy_timeout_s: float = 30.0, read_only: bool = False,
        same_plant_tolerance_m: float = SAME_PLANT_TOLERANCE_M, checkpoint_every: int = 32,
        wal_autocheckpoint_pages: int = 256,
    ) -> None:
        self.path = Path(path)
        self._source = str(self.path)
        self._conn: sqlite3.Connection | None = None
        self._init_common(read_only=read_only, same_plant_tolerance_m=same_plant_tolerance_m)
        if int(checkpoint_every) < 1 or int(wal_autocheckpoint_pages) < 1:
            raise InputError(self._source, "checkpoint_every and wal_autocheckpoint_pages >= 1",
                             f"{checkpoint_every}, {wal_autocheckpoint_pages}")
        self._checkpoint_every = int(checkpoint_every)
        self._commits = 0
        if read_only:
            self._open_read_only(busy_timeout_s)
            return
        state = probe(self.path) if self.path.exists() or self.path.is_symlink() else "new"
        try:
            if state == "new":
                self.path.parent.mkdir(parents=True, exist_ok=True)
            conn = sqlite3.connect(str(self.path), timeout=busy_timeout_s, isolation_level=None)
        except (OSError, sqlite3.Error) as exc:
            raise InputError(self.path, "a writable SQLite ledger file", _first_line(exc)) from None
        conn.text_factory = _text
        self._conn = conn
        try:
            try:
                mode = str(conn.execute("PRAGMA journal_mode=WAL").fetchone()[0]).lower()
            except sqlite3.Error as exc:
                raise InputError(
                    self.path, "a writable SQLite ledger file and folder (read-only ledgers open only for "
                    "`rowsight ledger check|export`)", _first_line(exc),
                ) from None
            if mode != "wal":
                raise InputError(self.path, "a file system where SQLite can use a WAL journal", f"journal mode {mode}")
            conn.execute("PRAGMA synchronous=FULL")
            conn.execute("PRAGMA foreign_keys=ON")
            conn.execute(f"PRAGMA wal_autocheckpoint={int(wal_autocheckpoint_pages)}")
            self._run_write(lambda: self._ensure_schema(state))
        except BaseException:
            self.close()
            raise

    def _open_read_only(self, busy_timeout_s: float) -> None:
        if not self.path.exists():
            raise InputError(self.path, "an existing ledger file (check the path; read-only commands create none)",
                             "no such file")
        wal = Path(f"{self.path}-wal")
        wal_bytes = wal.stat().st_size if wal.is_file() else 0
        if not self.path.is_file() or self.path.stat().st_size > 0:
            probe(self.path)  # refuses directories, FIFOs, foreign, damaged and newer files
        elif wal_bytes == 0:  # a new ledger keeps everything in its -wal until the first checkpoint
            raise InputError(self.path, "a rowsight ledger", "an empty file")
        base = f"{self.path.resolve().as_uri()}?mode=ro"
        conn = None
        try:
            conn = sqlite3.connect(base, uri=True, timeout=busy_timeout_s, isolation_level=None)
            conn.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
        except sqlite3.Error:  # no write access to the -shm: read the main file as it is
            if conn is not None:
                conn.close()
            if wal_bytes > 0:
                raise InputError(
                    self.path, "a ledger SQLite can read here: its -wal holds commits the main file lacks, and "
                    "read-only access cannot include them", "a read-only folder; copy the .db and its -wal to "
                    "a writable folder",
                ) from None
            try:
                conn = sqlite3.connect(base + "&immutable=1", uri=True, isolation_level=None)
            except sqlite3.Error as exc:
                raise InputError(self.path, "a readable SQLite ledger file", _first_line(exc)) from None
        conn.text_factory = _text
        self._conn = conn
        try:
            conn.execute("PRAGMA query_only=ON")
            tables, meta = _tables_and_meta(conn)
            state = classify(self._source, tables, meta)
            if state == "old":
                version = schema_version(meta or {})
                raise InputError(
                    self.path, f"ledger schema version {SCHEMA_VERSION} (run `rowsight ledger migrate --ledger URL` "
                    "once to upgrade it)", f"schema version {version}",
                )
        except sqlite3.Error as exc:
            self.close()
            raise InputError(self.path, "a readable SQLite rowsight ledger", _first_line(exc)) from None
        except BaseException:
            self.close()
            raise

    @classmethod
    def from_url(cls, url: str, **options: Any) -> SqliteLedger:
        """Open ``sqlite:///relative/path.db`` or ``sqlite:////absolute/path.db`` (options: see the class)."""
        return cls(path_from_url(url), **options)

    def _ensure_schema(self, probed: str) -> None:
        assert self._conn is not None
        tables, meta = _tables_and_meta(self._conn)
        state = classify(self._source, tables, meta)
        if state == "new":
            for stmt in ddl(**self._dialect_types()):
                self._conn.execute(stmt)
            self._conn.executemany(
                "INSERT INTO meta (key, value) VALUES (?, ?)", meta_rows(utc_now(), rowsight_version())
            )
            return
        if probed == "new":  # another process created it meanwhile: check what it wrote
            problem = _integrity(self._conn)
            if problem is not None:
                raise InputError(self.path, "a readable SQLite rowsight ledger", f"a damaged SQLite file ({problem})")
        # SQLite silently opens a file it may not write read-only (and BEGIN IMMEDIATE passes in WAL mode):
        # try a write, undone at once, so that a read-only file is refused here rather than at the first frame.
        self._conn.execute("SAVEPOINT write_probe")
        try:
            self._conn.execute("UPDATE meta SET value = value WHERE key = 'app'")
        except sqlite3.OperationalError as exc:
            raise InputError(
                self.path, "a writable SQLite ledger file and folder (read-only ledgers open only for "
                "`rowsight ledger check|export`)", _first_line(exc),
            ) from None
        finally:
            self._conn.execute("ROLLBACK TO write_probe")
            self._conn.execute("RELEASE write_probe")
        if state == "old":
            version = schema_version(meta or {})
            assert version is not None
            self.opened_schema_version = version
            self._migrate(version)

    def _dialect_types(self) -> dict[str, str]:
        return {"pk": "INTEGER PRIMARY KEY AUTOINCREMENT", "int_type": "INTEGER", "real": "REAL"}

    def commit(self, c: FrameCommit) -> CommitResult:
        """See :meth:`rowsight.act.ledger.base.Ledger.commit`; every ``checkpoint_every`` commits, a passive
        WAL checkpoint copies the committed frames into the main file."""
        result = super().commit(c)
        self._commits += 1
        if self._commits % self._checkpoint_every == 0:
            self.checkpoint_wal("PASSIVE")
        return result

    def checkpoint_wal(self, mode: str = "PASSIVE") -> bool:
        """Copy the WAL's committed frames into the main file (``PASSIVE``: without waiting for readers;
        ``TRUNCATE``: all of them, then empty the WAL). True when every frame was copied. Never raises for
        a busy file: the frames stay safe in the WAL."""
        if mode not in ("PASSIVE", "FULL", "RESTART", "TRUNCATE"):
            raise InputError(self._source, "a WAL checkpoint mode PASSIVE, FULL, RESTART or TRUNCATE", repr(mode))
        if self._conn is None or self._read_only:
            return False
        try:
            busy, log, done = self._conn.execute(f"PRAGMA wal_checkpoint({mode})").fetchone()
        except sqlite3.Error:
            return False
        return int(busy) == 0 and int(log) == int(done)

    def close(self) -> None:
        """Checkpoint the WAL into the main file (``TRUNCATE``), then close; see
        :meth:`rowsight.act.ledger.base.Ledger.close`."""
        if self._conn is not None and not self._read_only and not self._conn.in_transaction:
            try:  # TRUNCATE waits for other connections' readers: briefly (the last one to close checkpoints)
                self._conn.execute("PRAGMA busy_timeout = 200")
            except sqlite3.Error:
                pass
            self.checkpoint_wal("TRUNCATE")
        super().close()

    # ------------------------------------------------------------------ dialect hooks
    @contextmanager
    def _write(self) -> Iterator[None]:
        conn = self._conn
        if conn is None:
            raise LedgerError(f"{self._source}: the ledger is closed")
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
            raise LedgerError(f"{self._source}: the ledger is closed")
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
            raise LedgerError(
                f"{self._source}: ledger write failed ({_first_line(exc)}); nothing of it was stored"
            ) from None
