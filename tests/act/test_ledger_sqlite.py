"""SQLite backend: URLs, pragmas, and refusing (untouched) files that are not rowsight ledgers."""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path

import pytest

from rowsight.act.ledger import SqliteLedger, open_ledger
from rowsight.core.errors import InputError
from tests.act.conftest import claim, frame_commit, plant, sqlite_url


def make_ledger(path: Path, frames: int = 40) -> None:
    with open_ledger(sqlite_url(path)) as led:
        r = led.open_run("r")
        for f in range(frames):
            led.commit(frame_commit(r.run_id, f, plants=tuple(plant(10 * f + i, f) for i in range(10)),
                                    claims=(claim(r.run_id, 10 * f, f),), checkpoint={"pad": "x" * 500}))


def foreign_db(path: Path, wal: bool = False) -> None:
    conn = sqlite3.connect(path)
    if wal:
        conn.execute("PRAGMA journal_mode=WAL")
    conn.executescript("CREATE TABLE customers (id INTEGER, name TEXT); CREATE TABLE orders (id INTEGER);"
                       "INSERT INTO customers VALUES (1, 'ana');")
    conn.commit()
    conn.close()


def other_app_meta(path: Path) -> None:
    conn = sqlite3.connect(path)
    conn.executescript("CREATE TABLE meta (key TEXT, value TEXT); INSERT INTO meta VALUES ('app', 'beetcount');")
    conn.commit()
    conn.close()


def newer_schema(path: Path) -> None:
    make_ledger(path, frames=2)
    conn = sqlite3.connect(path)
    conn.execute("UPDATE meta SET value = '9' WHERE key = 'schema_version'")
    conn.commit()
    conn.close()


def truncated(fraction: float):
    def make(path: Path) -> None:
        make_ledger(path)
        size = path.stat().st_size
        with path.open("r+b") as f:
            f.truncate(int(size * fraction) if fraction > 0.05 else 4096)
    return make


CASES = {
    "random-bytes": (lambda p: p.write_bytes(os.urandom(8192)), "not an SQLite database"),
    "sqlite-header-then-garbage": (lambda p: p.write_bytes(b"SQLite format 3\x00" + os.urandom(8176)), "damaged"),
    "text-file": (lambda p: p.write_text("plant_id,kind\n1,spray\n" * 50), "not an SQLite database"),
    "truncated-ledger-half": (truncated(0.5), "damaged"),
    "truncated-ledger-first-page": (truncated(0.0), "damaged"),
    "foreign-sqlite": (foreign_db, "other tables: customers, orders"),
    "foreign-sqlite-wal": (lambda p: foreign_db(p, wal=True), "other tables: customers, orders"),
    "other-app-meta": (other_app_meta, "meta.app = 'beetcount'"),
    "newer-schema": (newer_schema, "schema version 9"),
    "directory": (lambda p: p.mkdir(), "a directory"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_refuses_files_that_are_not_its_ledgers_and_leaves_them_untouched(tmp_path: Path, case: str) -> None:
    make, match = CASES[case]
    path = tmp_path / "ledger.db"
    make(path)
    listing = sorted(os.listdir(tmp_path))
    before = (path.read_bytes(), path.stat().st_mtime_ns) if path.is_file() else None
    with pytest.raises(InputError) as info:
        open_ledger(sqlite_url(path))
    message = str(info.value)
    assert match in message
    assert str(path) in message and "\n" not in message
    assert sorted(os.listdir(tmp_path)) == listing  # no -wal/-shm or tables left behind
    if before is not None:
        assert (path.read_bytes(), path.stat().st_mtime_ns) == before


def test_missing_file_and_folder_are_created_relative_urls_are_from_cwd(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    with open_ledger("sqlite:///out/sub/ledger.db") as led:
        assert isinstance(led, SqliteLedger) and led.check().ok
    assert (tmp_path / "out" / "sub" / "ledger.db").is_file()
    with open_ledger(f"sqlite:///{tmp_path}/out/sub/ledger.db") as led:  # the sqlite:////abs form
        assert led.check().ok and led.check().counts["runs"] == 0


def test_empty_file_becomes_a_ledger(tmp_path: Path) -> None:
    path = tmp_path / "empty.db"
    path.touch()
    with open_ledger(sqlite_url(path)) as led:
        assert led.check().ok


def test_durability_pragmas(tmp_path: Path) -> None:
    with open_ledger(sqlite_url(tmp_path / "l.db")) as led:
        conn = led._conn
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert conn.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
        assert conn.execute("PRAGMA foreign_keys").fetchone()[0] == 1


def test_reopens_after_an_unclean_shutdown_with_a_wal(tmp_path: Path) -> None:
    """A connection left open (as a killed process leaves it) keeps the data in the -wal file."""
    path = tmp_path / "l.db"
    writer = open_ledger(sqlite_url(path))
    r = writer.open_run("r")
    writer.commit(frame_commit(r.run_id, 0, plants=(plant(1),), claims=(claim(r.run_id, 1, 0),)))
    assert Path(f"{path}-wal").exists()
    with open_ledger(sqlite_url(path)) as reader:
        assert reader.treated_ids("default", "spray") == {1} and reader.check().ok
    writer.close()


@pytest.mark.parametrize("url", ["sqlite://host/ledger.db", "sqlite:///", "sqlite:///x.db?mode=ro"])
def test_bad_sqlite_urls(url: str) -> None:
    with pytest.raises(InputError, match=r"sqlite:///relative/path\.db"):
        open_ledger(url)
