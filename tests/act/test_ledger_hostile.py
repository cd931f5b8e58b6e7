"""Hostile inputs to the treatment ledger (issue 8): plant ids that collide across runs, a run name reused
for another source, the WAL, missing / read-only / damaged files, write errors, a server that goes away,
and files that are no ledger. Each gets one line (CLI exit 2) or a correct result."""

from __future__ import annotations

import errno
import math
import os
import shutil
import sqlite3
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from urllib.parse import urlsplit, urlunsplit

import pytest

from rowsight.act.ledger import (
    SAME_PLANT_TOLERANCE_M,
    SCHEMA_VERSION,
    LedgerError,
    PlantRecord,
    export_report,
    open_ledger,
)
from rowsight.core import files as files_mod
from rowsight.core.errors import InputError, RowsightError
from tests.act.conftest import claim, frame_commit, plant, raw_sql, spray, sqlite_url

RADIUS = 0.06  # the builders' plant radius


def cli(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    """Run ``rowsight ARGS`` in this process: (exit code, stdout, stderr)."""
    from rowsight.cli.main import main

    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


def at(pid: int, x: float, y: float = 0.75, r: float = RADIUS, frame: int = 0) -> PlantRecord:
    return PlantRecord(pid, x, y, r, 1, frame, frame, 0.1 * frame, 0.1 * frame)


# ============================================================== 1. plant ids collide across runs
def test_a_second_run_with_a_fresh_tracker_keeps_both_runs_plants_and_treats_its_own(ledger_url: str) -> None:
    """Run b's tracker counts from 1 again over other plants of the same field: nothing of run a is
    overwritten, b's plants are claimed and treated, and check says ok."""
    with open_ledger(ledger_url) as led:
        a = led.open_run("a", field="north").run_id
        led.commit(frame_commit(a, 0, plants=(at(1, 0.3), at(2, 0.6)), claims=(claim(a, 1, 0), claim(a, 2, 0))))
        led.commit(spray(a, 1, 1, status_updates=((2, "spray", "sprayed"),)))
        b = led.open_run("b", field="north").run_id
        assert led.treated_ids("north", "spray") == set()  # b's plants: none treated yet
        res = led.commit(frame_commit(b, 0, plants=(at(1, 5.3), at(2, 5.6)), claims=(claim(b, 1, 0), claim(b, 2, 0))))
        assert res.claimed == (1, 2) and res.rejected == ()
        led.commit(spray(b, 1, 1, status_updates=((2, "spray", "sprayed"),)))
        assert [(p.plant_id, p.x_field_m) for p in led.plants("north", run_id=a)] == [(1, 0.3), (2, 0.6)]
        assert [(p.plant_id, p.x_field_m) for p in led.plants("north", run_id=b)] == [(1, 5.3), (2, 5.6)]
        assert len(led.plants("north")) == 4
        assert led.treated_ids("north", "spray", run_id=a) == led.treated_ids("north", "spray", run_id=b) == {1, 2}
        report = led.check()
        assert report.ok, report.problems
        assert report.counts["plants"] == 4 and report.counts["treatments"] == 4 and report.counts["sprayed"] == 4


# (what the second claim differs in, dx from the treated plant in metres, kind, field, refused?)
_D = RADIUS + SAME_PLANT_TOLERANCE_M
IDENTITY = [
    ("same position", 0.0, "spray", "north", True),
    ("just inside radius + tolerance", _D - 1e-3, "spray", "north", True),
    ("just outside radius + tolerance", _D + 1e-3, "spray", "north", False),
    ("a neighbour one spacing away", 0.3, "spray", "north", False),
    ("another kind", 0.0, "fertilize", "north", False),
    ("another field", 0.0, "spray", "south", False),
]


@pytest.mark.parametrize("what, dx, kind, field, refused", IDENTITY, ids=[c[0] for c in IDENTITY])
def test_another_runs_claim_is_decided_by_field_position(
    ledger_url: str, what: str, dx: float, kind: str, field: str, refused: bool
) -> None:
    with open_ledger(ledger_url) as led:
        a = led.open_run("a", field="north").run_id
        led.commit(frame_commit(a, 0, plants=(at(4, 1.0),), claims=(claim(a, 4, 0),)))
        b = led.open_run("b", field=field).run_id
        c = claim(b, 9, 0, kind=kind)
        res = led.commit(frame_commit(b, 0, plants=(at(9, 1.0 + dx),), claims=(c,)))
        assert res.rejected == ((9,) if refused else ()) and res.claimed == (() if refused else (9,))
        assert led.is_treated(field, 9, kind)  # b is the field's current run: claimed, or treated by a
        assert led.is_treated(field, 9, kind, run_id=b) is True
        assert led.treated_at(field, kind, 1.0 + dx, 0.75, RADIUS, exclude_run_id=b) is refused
        # the same run's second claim of its own id is refused as before
        assert led.commit(frame_commit(b, 1, claims=(claim(b, 9, 1, kind=kind),))).rejected == (9,)
        report = led.check()
        assert report.ok, report.problems


def test_is_treated_asks_about_this_runs_plant_before_it_claims(ledger_url: str) -> None:
    """What the planner asks: a plant of this run, recorded but not claimed, at a treated position."""
    with open_ledger(ledger_url) as led:
        a = led.open_run("a").run_id
        led.commit(frame_commit(a, 0, plants=(at(1, 1.0),), claims=(claim(a, 1, 0),)))
        b = led.open_run("b").run_id
        led.commit(frame_commit(b, 0, plants=(at(1, 2.0), at(2, 1.01))))  # b's 1 is new, b's 2 is a's 1
        assert not led.is_treated("default", 1, "spray") and led.is_treated("default", 2, "spray")
        assert led.treated_ids("default", "spray") == {2}
        assert not led.is_treated("default", 3, "spray")  # never recorded by b: the claim decides
        assert led.is_treated("default", 1, "spray", run_id=a)


def test_the_tolerance_is_a_parameter(ledger_url: str) -> None:
    with open_ledger(ledger_url, same_plant_tolerance_m=0.5) as led:
        a = led.open_run("a").run_id
        led.commit(frame_commit(a, 0, plants=(at(1, 1.0),), claims=(claim(a, 1, 0),)))
        b = led.open_run("b").run_id
        assert led.commit(frame_commit(b, 0, plants=(at(1, 1.4),), claims=(claim(b, 1, 0),))).rejected == (1,)
    with pytest.raises(InputError, match="same_plant_tolerance_m"):
        open_ledger(ledger_url, same_plant_tolerance_m=math.nan)


def test_check_finds_one_plant_treated_by_two_runs(ledger_url: str) -> None:
    with open_ledger(ledger_url) as led:
        a = led.open_run("a").run_id
        led.commit(frame_commit(a, 0, plants=(at(1, 1.0),), claims=(claim(a, 1, 0),)))
        b = led.open_run("b").run_id
        led.commit(frame_commit(b, 0, plants=(at(1, 3.0),), claims=(claim(b, 1, 0),)))
        assert led.check().ok
        raw_sql(ledger_url, f"UPDATE plants SET x_field_m = 1.02 WHERE run_id = {b}")  # b's plant was a's
        report = led.check()
    assert not report.ok
    assert any(f"plant 1 of run {b} in field 'default' is treated 'spray' at 0.020 m from plant 1 of run {a}" in p
               for p in report.problems), report.problems


# ---------------------------------------------------------------- schema 1 → 2
_V1 = (
    "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)",
    "CREATE TABLE runs (run_id {pk}, field TEXT NOT NULL, name TEXT NOT NULL, meta_json TEXT NOT NULL, "
    "contiguous {int} NOT NULL, finished {int} NOT NULL DEFAULT 0, created_utc TEXT NOT NULL, "
    "CONSTRAINT runs_name UNIQUE (field, name))",
    "CREATE TABLE frames (frame_seq {pk}, run_id {int} NOT NULL REFERENCES runs (run_id), frame {int} NOT NULL, "
    "t_s {real} NOT NULL, x_robot_field_m {real} NOT NULL, y_robot_field_m {real} NOT NULL, "
    "yaw_robot_rad {real} NOT NULL, committed_utc TEXT NOT NULL, CONSTRAINT frames_once UNIQUE (run_id, frame))",
    "CREATE TABLE plants (field TEXT NOT NULL, plant_id {int} NOT NULL, x_field_m {real} NOT NULL, "
    "y_field_m {real} NOT NULL, radius_m {real} NOT NULL, class_id {int} NOT NULL, first_frame {int} NOT NULL, "
    "last_frame {int} NOT NULL, first_t_s {real} NOT NULL, last_t_s {real} NOT NULL, "
    "run_id {int} NOT NULL REFERENCES runs (run_id), PRIMARY KEY (field, plant_id))",
    "CREATE TABLE treatments (treatment_id {pk}, field TEXT NOT NULL, plant_id {int} NOT NULL, kind TEXT NOT NULL, "
    "run_id {int} NOT NULL, frame {int} NOT NULL, t_s {real} NOT NULL, dose_ml {real} NOT NULL, "
    "nozzle {int} NOT NULL, x_robot_field_m {real} NOT NULL, y_robot_field_m {real} NOT NULL, "
    "yaw_robot_rad {real} NOT NULL, status TEXT NOT NULL, status_frame {int} NOT NULL, "
    "FOREIGN KEY (field, plant_id) REFERENCES plants (field, plant_id), "
    "FOREIGN KEY (run_id, frame) REFERENCES frames (run_id, frame))",
    "CREATE UNIQUE INDEX treatments_once ON treatments (field, plant_id, kind)",
    "CREATE INDEX treatments_run ON treatments (run_id, plant_id)",
    "CREATE TABLE valve_events (event_id {pk}, run_id {int} NOT NULL, frame {int} NOT NULL, seq {int} NOT NULL, "
    "t_s {real} NOT NULL, nozzle {int} NOT NULL, plant_id {int} NOT NULL, action TEXT NOT NULL, "
    "FOREIGN KEY (run_id, frame) REFERENCES frames (run_id, frame), UNIQUE (run_id, frame, seq))",
    "CREATE TABLE checkpoints (run_id {int} PRIMARY KEY REFERENCES runs (run_id), frame {int} NOT NULL, "
    "state_json TEXT NOT NULL, FOREIGN KEY (run_id, frame) REFERENCES frames (run_id, frame))",
)
_V1_ROWS = (
    "INSERT INTO meta VALUES ('app', 'rowsight-ledger'), ('schema_version', '1'), ('created_utc', 'x')",
    "INSERT INTO runs (run_id, field, name, meta_json, contiguous, finished, created_utc) VALUES "
    "(1, 'north', 'morning', '{\"source\":\"/d/a\"}', 0, 0, 'x'), (2, 'north', 'afternoon', '{}', 0, 0, 'x')",
    "INSERT INTO frames (frame_seq, run_id, frame, t_s, x_robot_field_m, y_robot_field_m, yaw_robot_rad, "
    "committed_utc) VALUES (1, 1, 0, 0.0, 0, 0, 0, 'x'), (2, 1, 1, 0.1, 0, 0, 0, 'x'), (3, 2, 0, 0.0, 0, 0, 0, 'x')",
    # plant 1 was overwritten by run 2's tracker (the schema-1 bug); plant 2 is run 1's
    "INSERT INTO plants VALUES ('north', 1, 9.0, 0.75, 0.06, 1, 0, 0, 0.0, 0.0, 2), "
    "('north', 2, 0.6, 0.75, 0.06, 1, 0, 0, 0.0, 0.0, 1)",
    "INSERT INTO treatments (treatment_id, field, plant_id, kind, run_id, frame, t_s, dose_ml, nozzle, "
    "x_robot_field_m, y_robot_field_m, yaw_robot_rad, status, status_frame) VALUES "
    "(1, 'north', 1, 'spray', 1, 0, 0.0, 1.5, 0, 0, 0, 0, 'sprayed', 1), "
    "(2, 'north', 2, 'spray', 1, 0, 0.0, 1.5, 0, 0, 0, 0, 'planned', 0)",
    "INSERT INTO valve_events (event_id, run_id, frame, seq, t_s, nozzle, plant_id, action) VALUES "
    "(1, 1, 1, 0, 0.1, 0, 1, 'open'), (2, 1, 1, 1, 0.11, 0, 1, 'close')",
    "INSERT INTO checkpoints VALUES (1, 1, '{\"f\":1}')",
)


def make_v1(url: str) -> None:
    if url.startswith("sqlite:"):
        types = {"pk": "INTEGER PRIMARY KEY AUTOINCREMENT", "int": "INTEGER", "real": "REAL"}
    else:
        types = {"pk": "BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY", "int": "BIGINT",
                 "real": "DOUBLE PRECISION"}
    # explicit ids leave PostgreSQL's identity sequences behind: move them on as a real ledger's would be
    sequences = () if url.startswith("sqlite:") else tuple(
        f"SELECT setval(pg_get_serial_sequence('{t}', '{c}'), 10)"
        for t, c in (("runs", "run_id"), ("frames", "frame_seq"), ("treatments", "treatment_id"),
                     ("valve_events", "event_id")))
    raw_sql(url, *(s.format(**types) for s in _V1), *_V1_ROWS, *sequences)


def test_a_schema_1_ledger_is_migrated_when_opened_for_writing(ledger_url: str, capsys) -> None:
    make_v1(ledger_url)
    with pytest.raises(InputError, match="rowsight ledger migrate") as info:
        open_ledger(ledger_url, read_only=True)
    assert "schema version 1" in str(info.value) and "\n" not in str(info.value)
    code, out, _ = cli(capsys, "ledger", "migrate", "--ledger", ledger_url)
    assert code == 0 and f"migrated schema version 1 → {SCHEMA_VERSION}: ok" in out, out
    with open_ledger(ledger_url, read_only=True) as led:
        report = led.check()
        assert report.ok, report.problems
        assert report.counts["schema_version"] == SCHEMA_VERSION
        assert [(t.plant_id, t.run_id, t.status) for t in led.treatments()] == [(1, 1, "sprayed"), (2, 1, "planned")]
        assert [(p.plant_id, p.x_field_m) for p in led.plants("north", run_id=1)] == [(1, 9.0), (2, 0.6)]
        assert [(p.plant_id, p.x_field_m) for p in led.plants("north", run_id=2)] == [(1, 9.0)]
    with open_ledger(ledger_url) as led:  # it takes commits, new ids after the migrated ones
        run = led.open_run("afternoon", field="north")
        assert run.resumed and run.last_frame == 0
        led.commit(frame_commit(run.run_id, 1, plants=(at(5, 3.0),), claims=(claim(run.run_id, 5, 1),)))
        assert [t.plant_id for t in led.treatments()] == [1, 2, 5]
        assert led.check().ok
    code, out, _ = cli(capsys, "ledger", "migrate", "--ledger", ledger_url)
    assert code == 0 and "nothing to migrate" in out


# ============================================================== 2. a run name reused for another source
RESUMES = [
    # (stored meta, given meta, refused, in the message)
    ({"source": "/data/a/seq1"}, {"source": "/data/b/seq1"}, True, "'/data/a/seq1'"),
    ({"source": "/data/a/seq1", "tracker": "fieldmap"}, {"source": "/data/a/seq1", "tracker": "sort"}, True,
     "tracker 'fieldmap'"),
    ({"source": "/data/a/seq1"}, {"source": "/data/a/seq1"}, False, ""),
    ({"source": "/data/a/seq1"}, {}, False, ""),  # nothing to compare: resumed
    ({}, {"source": "/data/a/seq1"}, False, ""),  # a run recorded without a source
    ({"source": "/a", "operator": "ana"}, {"source": "/a", "operator": "bo"}, False, ""),  # not identity
]


@pytest.mark.parametrize("stored, given, refused, fragment", RESUMES)
def test_resuming_compares_the_stored_source(ledger_url: str, stored, given, refused: bool, fragment: str) -> None:
    with open_ledger(ledger_url) as led:
        r = led.open_run("seq1", field="north", meta=stored).run_id
        led.commit(frame_commit(r, 201))
    with open_ledger(ledger_url) as led:
        if not refused:
            info = led.open_run("seq1", field="north", meta=given)
            assert info.resumed and info.last_frame == 201
            return
        with pytest.raises(InputError) as exc:
            led.open_run("seq1", field="north", meta=given)
    message = str(exc.value)
    assert "\n" not in message and "run 'seq1'" in message and fragment in message and "--run" in message
    assert repr(next(v for k, v in given.items() if stored.get(k) != v)) in message


def test_resuming_a_run_with_damaged_meta_or_checkpoint_is_refused(ledger_url: str) -> None:
    with open_ledger(ledger_url) as led:
        r = led.open_run("r", meta={"source": "s"}).run_id
        led.commit(frame_commit(r, 0, checkpoint={"f": 0}))
    raw_sql(ledger_url, "UPDATE checkpoints SET state_json = '{\"f\": 0'")
    with open_ledger(ledger_url) as led, pytest.raises(InputError, match="damaged checkpoint"):
        led.open_run("r", meta={"source": "s"})
    raw_sql(ledger_url, "UPDATE runs SET meta_json = 'garbage'")
    with open_ledger(ledger_url) as led:
        with pytest.raises(InputError, match="damaged run meta"):
            led.open_run("r", meta={"source": "s"})
        assert any("meta is not a JSON object" in p for p in led.check().problems)


# ============================================================== 3. the WAL is checkpointed
def test_the_main_file_holds_the_run_without_its_wal(tmp_path: Path) -> None:
    """105 frames with a 30 KB checkpoint each: during the run the main file keeps up (passive checkpoints);
    after close the main file alone holds every frame."""
    path = tmp_path / "l.db"
    led = open_ledger(sqlite_url(path))
    r = led.open_run("r").run_id
    for f in range(105):
        led.commit(frame_commit(r, f, plants=(plant(f, f),), claims=(claim(r, f, f),), checkpoint={"pad": "x" * 30000}))
    wal = Path(f"{path}-wal")
    # lose the -wal mid-run (as if the disk lost it): the main file alone has nearly everything
    lost = tmp_path / "lost"
    lost.mkdir()
    shutil.copy(path, lost / "l.db")
    with open_ledger(sqlite_url(lost / "l.db"), read_only=True) as copy:
        assert copy.last_frame(r) >= 105 - 32 - 1
        assert len(copy.treatments()) >= 105 - 32
    assert wal.stat().st_size < 4 * 2**20
    led.close()
    assert not wal.exists() or wal.stat().st_size == 0
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(path, alone / "l.db")  # the main file only
    with open_ledger(sqlite_url(alone / "l.db"), read_only=True) as copy:
        assert copy.last_frame(r) == 104 and len(copy.treatments()) == 105
        assert copy.check().ok


# ============================================================== 4. read-only commands never create a ledger
@pytest.mark.parametrize("command", ["export", "check", "migrate"])
def test_read_only_commands_refuse_a_missing_file_and_create_none(tmp_path: Path, capsys, command: str) -> None:
    missing = tmp_path / "ledgr.db"
    extra = ("--out", tmp_path / "t.csv") if command == "export" else ()
    code, _, err = cli(capsys, "ledger", command, "--ledger", sqlite_url(missing), *extra)
    line = one_line_error(err)
    assert code == 2 and str(missing) in line and "no such file" in line
    assert sorted(os.listdir(tmp_path)) == []


def test_read_only_refuses_an_empty_postgres_database(pg_url: str) -> None:
    with pytest.raises(InputError, match="an empty database"):
        open_ledger(pg_url, read_only=True)
    assert raw_sql(pg_url, "SELECT COUNT(*) FROM pg_tables WHERE schemaname = 'public'") == [(0,)]


def test_a_read_only_ledger_refuses_writes(ledger_url: str) -> None:
    open_ledger(ledger_url).close()
    with open_ledger(ledger_url, read_only=True) as led:
        assert led.check().ok
        with pytest.raises(LedgerError, match="read-only"):
            led.open_run("r")
        with pytest.raises(LedgerError, match="read-only"):
            led.commit(frame_commit(1, 0))


# ============================================================== 5. read-only files and folders
@contextmanager
def frozen(*paths: Path) -> Iterator[None]:
    """Make *paths* unwritable for this process: ``chattr +i`` as root (permission bits do not bind root),
    else ``chmod a-w``."""
    if os.geteuid() == 0:
        chattr = shutil.which("chattr")
        if chattr is None or subprocess.run([chattr, "+i", *map(str, paths)], capture_output=True).returncode:
            pytest.skip("running as root, and chattr +i is not available here: cannot make a file read-only")
        try:
            yield
        finally:
            subprocess.run([chattr, "-i", *map(str, paths)], capture_output=True)
        return
    modes = {p: p.stat().st_mode for p in paths}
    for p in paths:
        p.chmod(0o555 if p.is_dir() else 0o444)
    try:
        yield
    finally:
        for p, mode in modes.items():
            p.chmod(mode)


@pytest.mark.parametrize("what", ["file", "file and folder"])
def test_check_and_export_work_on_a_read_only_ledger(tmp_path: Path, capsys, what: str) -> None:
    folder = tmp_path / "mount"
    folder.mkdir()
    path = folder / "l.db"
    with open_ledger(sqlite_url(path)) as led:
        r = led.open_run("r").run_id
        led.commit(frame_commit(r, 0, plants=(plant(1),), claims=(claim(r, 1, 0),)))
        led.commit(spray(r, 1, 1))
    before = path.read_bytes()
    targets = (path, folder) if what == "file and folder" else (path,)
    with frozen(*targets):
        code, out, err = cli(capsys, "ledger", "check", "--ledger", sqlite_url(path))
        assert code == 0 and out.startswith("ok: ") and not err, err
        code, out, err = cli(capsys, "ledger", "export", "--ledger", sqlite_url(path), "--out", tmp_path / "t.csv")
        assert code == 0 and "1 treatments" in out, err
        with pytest.raises(InputError, match="writable SQLite ledger") as info:  # what `spray` gets
            open_ledger(sqlite_url(path))
        assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)
    assert path.read_bytes() == before


def test_a_read_only_folder_with_a_wal_the_main_file_lacks_is_refused(tmp_path: Path) -> None:
    folder = tmp_path / "mount"
    folder.mkdir()
    path = folder / "l.db"
    writer = open_ledger(sqlite_url(path))  # left open, as a killed writer leaves it: frames in the -wal
    r = writer.open_run("r").run_id
    writer.commit(frame_commit(r, 0, plants=(plant(1),), claims=(claim(r, 1, 0),)))
    copy = tmp_path / "copy"
    copy.mkdir()
    for suffix in ("", "-wal"):
        shutil.copy(f"{path}{suffix}", copy / f"l.db{suffix}")
    writer.close()
    with frozen(copy / "l.db", copy / "l.db-wal", copy):
        try:
            with open_ledger(sqlite_url(copy / "l.db"), read_only=True) as led:  # SQLite managed: reads the WAL
                assert len(led.treatments()) == 1
        except InputError as exc:  # or it could not: refused, never a silent empty ledger
            assert "-wal holds commits" in str(exc) and "\n" not in str(exc)


def test_the_immutable_fallback_reads_the_main_file(tmp_path: Path, monkeypatch) -> None:
    """Where SQLite cannot open a WAL ledger ``mode=ro`` (no write access to its -shm: a read-only mount),
    the ledger reads the main file immutable — allowed because no -wal holds frames it lacks."""
    from rowsight.act.ledger import sqlite as sqlite_mod

    path = tmp_path / "l.db"
    with open_ledger(sqlite_url(path)) as led:
        r = led.open_run("r").run_id
        led.commit(frame_commit(r, 0, plants=(plant(1),), claims=(claim(r, 1, 0),)))
    real = sqlite3.connect
    opened: list[str] = []

    def connect(database: str, *args, **kw):
        opened.append(str(database))
        if "mode=ro" in str(database) and "immutable=1" not in str(database):
            raise sqlite3.OperationalError("unable to open database file")
        return real(database, *args, **kw)

    monkeypatch.setattr(sqlite_mod.sqlite3, "connect", connect)
    with open_ledger(sqlite_url(path), read_only=True) as led:
        assert len(led.treatments()) == 1 and led.check().ok
    assert any("immutable=1" in u for u in opened[-1:])
    assert sorted(os.listdir(tmp_path)) == ["l.db"]


def test_a_write_pragma_failure_is_one_line(tmp_path: Path, monkeypatch) -> None:
    """``PRAGMA journal_mode=WAL`` on a read-only file (what a read-only mount does to ``spray``)."""
    from rowsight.act.ledger import sqlite as sqlite_mod

    path = tmp_path / "l.db"
    open_ledger(sqlite_url(path)).close()
    real = sqlite3.connect

    class ReadOnly:
        def __init__(self, conn: sqlite3.Connection) -> None:
            object.__setattr__(self, "_c", conn)

        def execute(self, sql: str, *args):
            if sql.startswith("PRAGMA journal_mode"):
                raise sqlite3.OperationalError("attempt to write a readonly database")
            return self._c.execute(sql, *args)

        def __getattr__(self, name: str):
            return getattr(self._c, name)

        def __setattr__(self, name: str, value) -> None:
            setattr(self._c, name, value)

    monkeypatch.setattr(sqlite_mod.sqlite3, "connect", lambda *a, **k: ReadOnly(real(*a, **k)))
    with pytest.raises(InputError, match="attempt to write a readonly database") as info:
        open_ledger(sqlite_url(path))
    assert str(info.value).startswith(str(path)) and "ledger check|export" in str(info.value)


# ============================================================== 6. a corrupt checkpoint
@pytest.mark.parametrize("blob", ["'{\"tracker\": [1, 2'", "'[1, 2, 3]'", "X'FFFE00C3'"])
def test_a_corrupt_checkpoint_is_a_warning_and_the_treatments_export(
    tmp_path: Path, capsys, blob: str
) -> None:
    path = tmp_path / "l.db"
    url = sqlite_url(path)
    with open_ledger(url) as led:
        r = led.open_run("r").run_id
        led.commit(frame_commit(r, 0, plants=(plant(1), plant(2)), claims=(claim(r, 1, 0), claim(r, 2, 0))))
        led.commit(spray(r, 1, 1, checkpoint={"tracker": [1, 2]}))
    raw_sql(url, f"UPDATE checkpoints SET state_json = {blob}")
    with open_ledger(url, read_only=True) as led:
        res = export_report(led, tmp_path / "t.csv")
        assert res.treatments == 2 and any("checkpoint" in w for w in res.warnings)
        assert led.runs()[0].checkpoint is None
    code, out, err = cli(capsys, "ledger", "export", "--ledger", url, "--out", tmp_path / "t.geojson", "--format",
                         "geojson")
    assert code == 0 and "2 treatments" in out and "1 ledger problem" in out
    assert err.startswith("warning: run 1: checkpoint is damaged") and len(err.strip().splitlines()) == 1
    code, out, _ = cli(capsys, "ledger", "check", "--ledger", url)
    assert code == 1 and "problem: run 1: checkpoint is damaged" in out


# ============================================================== 7. write errors name the user's file
_FDOPEN = os.fdopen


class _FullDisk:
    """A text file whose writes fail with ENOSPC."""

    def __init__(self, fd: int, *args, **kw) -> None:
        self._f = _FDOPEN(fd, *args, **kw)

    def write(self, text: str) -> int:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def __enter__(self) -> _FullDisk:
        return self

    def __exit__(self, *exc: object) -> None:
        self._f.close()


def _full_replace(src: str, dst: str) -> None:
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), src, None, dst)


@pytest.mark.parametrize("where", ["write", "fsync", "replace"])
def test_a_full_disk_names_the_export_and_leaves_no_temporary(tmp_path: Path, monkeypatch, capsys, where) -> None:
    url = sqlite_url(tmp_path / "l.db")
    with open_ledger(url) as led:
        r = led.open_run("r").run_id
        led.commit(frame_commit(r, 0, plants=(plant(1),), claims=(claim(r, 1, 0),)))
    out_dir = tmp_path / "exports"
    out_dir.mkdir()
    out = out_dir / "t.csv"
    if where == "write":
        monkeypatch.setattr(files_mod.os, "fdopen", _FullDisk)
    elif where == "fsync":
        monkeypatch.setattr(files_mod.os, "fsync", lambda fd: _full_replace("x", "y"))
    else:
        monkeypatch.setattr(files_mod.os, "replace", _full_replace)
    code, _, err = cli(capsys, "ledger", "export", "--ledger", url, "--out", out)
    line = one_line_error(err)
    assert code == 2 and f"{out}: " in line and "No space left on device" in line and ".tmp" not in line
    assert os.listdir(out_dir) == []


def test_export_to_a_directory_is_one_line(tmp_path: Path, capsys) -> None:
    url = sqlite_url(tmp_path / "l.db")
    open_ledger(url).close()
    code, _, err = cli(capsys, "ledger", "export", "--ledger", url, "--out", tmp_path)
    line = one_line_error(err)
    assert code == 2 and f"{tmp_path}: expected a file to write the export to, got a directory" in line
    assert not any(n.endswith(".tmp") for n in os.listdir(tmp_path))


def test_a_failed_sqlite_write_names_the_ledger(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "l.db"
    with open_ledger(sqlite_url(path)) as led:
        r = led.open_run("r").run_id
        real = led._x  # type: ignore[attr-defined]

        def full(sql: str, params: tuple = ()):
            if sql.startswith("INSERT INTO frames"):
                raise sqlite3.OperationalError("database or disk is full")
            return real(sql, params)

        monkeypatch.setattr(led, "_x", full)
        with pytest.raises(LedgerError) as info:
            led.commit(frame_commit(r, 0))
        monkeypatch.undo()
        assert str(info.value) == f"{path}: ledger write failed (database or disk is full); nothing of it was stored"
        assert led.last_frame(r) is None


def _with_password(url: str) -> tuple[str, str]:
    parts = urlsplit(url)
    if parts.password:
        return url, parts.password
    host = parts.netloc.rsplit("@", 1)[-1]
    return urlunsplit(parts._replace(netloc=f"{parts.username}:s3cret-pw@{host}")), "s3cret-pw"


def test_a_postgres_connection_lost_mid_run_is_one_line_and_resumes(pg_url: str) -> None:
    url, password = _with_password(pg_url)
    led = open_ledger(url)
    try:
        r = led.open_run("r", meta={"source": "s"}).run_id
        led.commit(frame_commit(r, 0, plants=(plant(1),), claims=(claim(r, 1, 0),)))
        raw_sql(pg_url, "SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE application_name = "
                        "'rowsight-ledger' AND datname = current_database() AND pid <> pg_backend_pid()")
        for op in (lambda: led.commit(frame_commit(r, 1)), led.treatments,
                   lambda: led.is_treated("default", 1, "spray"), lambda: led.last_frame(r)):
            with pytest.raises(LedgerError) as info:
                op()
            message = str(info.value)
            assert password not in message and ":***@" in message and "\n" not in message
            assert "run the same command again to resume" in message
    finally:
        led.close()
    with open_ledger(pg_url) as again:
        info = again.open_run("r", meta={"source": "s"})
        assert info.resumed and info.last_frame == 0 and again.check().ok


# ============================================================== 8. other hostile inputs
def _fifo(p: Path) -> None:
    os.mkfifo(p)


def _under_a_file(p: Path) -> None:
    p.parent.write_text("a file, not a folder")


PATHS = {
    # name: (make the path (or its parent) hostile, the ledger path relative to tmp, command, fragment)
    "non-ledger sqlite": (lambda p: sqlite3.connect(p).execute("CREATE TABLE orders (id INT)").connection.commit(),
                          "l.db", "other tables: orders"),
    "newer schema": (None, "l.db", "schema version 99"),
    "directory": (lambda p: p.mkdir(), "l.db", "a directory"),
    "fifo": (_fifo, "l.db", "not a regular file"),
    "empty file": (lambda p: p.write_bytes(b""), "l.db", "an empty file"),
    "text file": (lambda p: p.write_text("plant_id,kind\n1,spray\n" * 20), "l.db", "not an SQLite database"),
    "parent is a file": (_under_a_file, "f/l.db", "no such file"),
}


@pytest.mark.parametrize("command", ["check", "export", "write"])
@pytest.mark.parametrize("case", sorted(PATHS))
def test_hostile_ledger_paths_are_one_line(tmp_path: Path, capsys, case: str, command: str) -> None:
    """``ledger check|export`` on the CLI (exit 2, one line); ``write``: opening it as ``spray`` does."""
    make, rel, fragment = PATHS[case]
    path = tmp_path / rel
    if case == "newer schema":
        open_ledger(sqlite_url(path)).close()
        raw_sql(sqlite_url(path), "UPDATE meta SET value = '99' WHERE key = 'schema_version'")
    else:
        make(path)
    if command == "write":
        if case == "empty file":
            pytest.skip("an empty file is a new ledger for a writer")
        with pytest.raises(InputError) as info:
            open_ledger(sqlite_url(path))
        line = str(info.value)
        assert "\n" not in line and str(path) in line
        assert (fragment if case != "parent is a file" else "writable SQLite ledger") in line, line
        return
    extra = ("--out", tmp_path / "t.csv") if command == "export" else ()
    code, _, err = cli(capsys, "ledger", command, "--ledger", sqlite_url(path), *extra)
    line = one_line_error(err)
    assert code == 2 and fragment in line, line
    assert not (tmp_path / "t.csv").exists()


@pytest.mark.parametrize("url", ["mysql://u@h/db", "ledger.db", "file:///tmp/l.db", "sqlite:///x.db?mode=rw"])
def test_unknown_or_malformed_urls_are_one_line_on_the_cli(capsys, url: str) -> None:
    code, _, err = cli(capsys, "ledger", "check", "--ledger", url)
    assert code == 2 and "sqlite:///" in one_line_error(err)


@pytest.mark.parametrize("name, fragment", [
    ("", "non-empty run name"), ("row\x00seven", "control characters"), ("r\n7", "control characters"),
    ("x" * 201, "at most 200 characters"),
])
def test_hostile_run_names_are_input_errors(ledger_url: str, name: str, fragment: str) -> None:
    with open_ledger(ledger_url) as led, pytest.raises(InputError, match=fragment):
        led.open_run(name)


@pytest.mark.parametrize("make, fragment", [
    (lambda: PlantRecord(2**63, 0, 0, 0.1, 0, 0, 0, 0, 0), "64-bit integer PlantRecord.plant_id"),
    (lambda: frame_commit(1, -(2**63) - 1), "64-bit integer FrameCommit.frame"),
    (lambda: claim(1, 1, 0, kind="spray\x00"), "control characters"),
])
def test_out_of_range_records_are_input_errors(make, fragment: str) -> None:
    with pytest.raises(InputError, match=fragment):
        make()


def test_a_non_dict_meta_is_an_input_error(ledger_url: str) -> None:
    with open_ledger(ledger_url) as led, pytest.raises(InputError, match="run meta as a dict"):
        led.open_run("r", meta=["source", "x"])  # type: ignore[arg-type]


def test_export_on_a_read_only_ledger_with_export_errors_raises_rowsight_errors(tmp_path: Path) -> None:
    """export_report refuses a directory before touching the ledger, and never leaves temporaries."""
    url = sqlite_url(tmp_path / "l.db")
    open_ledger(url).close()
    with open_ledger(url, read_only=True) as led, pytest.raises(RowsightError, match="a directory"):
        export_report(led, tmp_path)
