"""Fixtures and builders for the ledger tests: a throwaway PostgreSQL server (session-wide), a fresh
database per test, ``ledger_url`` parametrized over both backends, and raw-SQL access for tests that
damage a ledger on purpose."""

from __future__ import annotations

import os
import sqlite3
import uuid
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urlsplit, urlunsplit

import pytest

from rowsight.act.ledger import FrameCommit, PlantRecord, Treatment, ValveEvent
from tests.act.pg import PostgresUnavailable, ThrowawayPostgres, find_bindir

ENV_URL = "ROWSIGHT_TEST_POSTGRES_URL"
BACKENDS = ("sqlite", "postgres")


@pytest.fixture(scope="session")
def pg_server() -> Iterator[str]:
    """URL of an administrative database on a PostgreSQL server: ``$ROWSIGHT_TEST_POSTGRES_URL`` when
    set, else a throwaway server started here; skips the test when neither is possible."""
    pytest.importorskip("psycopg", reason='psycopg not installed (pip install "rowsight[postgres]")')
    url = os.environ.get(ENV_URL)
    if url:
        yield url
        return
    bindir = find_bindir()
    if bindir is None:
        pytest.skip("no PostgreSQL server binaries (initdb, pg_ctl) found; install Debian's postgresql")
    server = ThrowawayPostgres(bindir)
    try:
        url = server.start()
    except PostgresUnavailable as exc:
        pytest.skip(f"could not start a throwaway PostgreSQL server: {exc}")
    try:
        yield url
    finally:
        server.stop()


@pytest.fixture
def pg_url(pg_server: str) -> Iterator[str]:
    """URL of a fresh, empty database on the test server (dropped afterwards)."""
    import psycopg

    name = f"rowsight_test_{uuid.uuid4().hex[:12]}"
    try:
        with psycopg.connect(pg_server, autocommit=True) as admin:
            admin.execute(f'CREATE DATABASE "{name}"')
    except psycopg.Error as exc:
        pytest.skip(f"cannot create a test database on {ENV_URL} server: {str(exc).strip()}")
    parts = urlsplit(pg_server)
    yield urlunsplit(parts._replace(path=f"/{name}"))
    with psycopg.connect(pg_server, autocommit=True) as admin:
        admin.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def sqlite_url(path: Path) -> str:
    return f"sqlite:///{path.resolve()}"  # an absolute path gives the sqlite://// form


@pytest.fixture(params=BACKENDS)
def ledger_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """A URL where no ledger exists yet, for each backend."""
    if request.param == "sqlite":
        return sqlite_url(tmp_path / "ledger.db")
    return str(request.getfixturevalue("pg_url"))


def raw_sql(url: str, *statements: str, sqlite_only: tuple[str, ...] = (), postgres_only: tuple[str, ...] = ()) -> list:
    """Run statements on the ledger's database behind its back (foreign keys off for SQLite); returns
    the rows of the last statement that returned any."""
    rows: list = []
    if url.startswith("sqlite:"):
        conn = sqlite3.connect(urlsplit(url).path[1:], isolation_level=None)
        try:
            for stmt in (*sqlite_only, *statements):
                got = conn.execute(stmt).fetchall()
                rows = got or rows
        finally:
            conn.close()
        return rows
    import psycopg

    with psycopg.connect(url, autocommit=True) as conn:
        for stmt in (*postgres_only, *statements):
            cur = conn.execute(stmt)
            if cur.description is not None:
                rows = cur.fetchall() or rows
    return rows


# ---------------------------------------------------------------------- builders
def plant(pid: int, frame: int = 0, x: float | None = None) -> PlantRecord:
    """A plant at ``x = 0.3 * pid`` m on row y = 0.75 m, seen at *frame*."""
    return PlantRecord(pid, 0.3 * pid if x is None else x, 0.75, 0.06, 1, frame, frame, 0.1 * frame, 0.1 * frame)


def claim(run_id: int, pid: int, frame: int, kind: str = "spray", nozzle: int = 0) -> Treatment:
    return Treatment(pid, kind, 0.1 * frame, frame, 1.5, nozzle, 0.05 * frame, 0.0, 0.0, run_id)


def frame_commit(run_id: int, frame: int, **kw: object) -> FrameCommit:
    """A commit of *frame* with the robot at ``x = 0.05 * frame`` m."""
    return FrameCommit(run_id, frame, 0.1 * frame, 0.05 * frame, 0.0, 0.0, **kw)  # type: ignore[arg-type]


def valve(frame: int, pid: int, action: str, nozzle: int = 0) -> ValveEvent:
    return ValveEvent(0.1 * frame + (0.01 if action == "close" else 0.0), frame, nozzle, pid, action)


def spray(run_id: int, frame: int, pid: int, kind: str = "spray", nozzle: int = 0, **kw: object) -> FrameCommit:
    """A commit recording the valve opening and closing for *pid* and marking it sprayed."""
    updates = ((pid, kind, "sprayed"), *kw.pop("status_updates", ()))  # type: ignore[misc]
    return frame_commit(run_id, frame, status_updates=updates,
                        events=(valve(frame, pid, "open", nozzle), valve(frame, pid, "close", nozzle)), **kw)
