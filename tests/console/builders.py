"""A small ledger for the console tests, filled through the real Ledger API, and a raw snapshot of it."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from rowsight.act.ledger import FrameCommit, PlantRecord, Treatment, ValveEvent, open_ledger

#: plant id → the status the builder leaves it with (run "morning", field "north").
STATUSES = {1: "sprayed", 2: "planned", 3: "failed", 4: "untreated", 5: "untreated"}


def _plant(pid: int) -> PlantRecord:
    return PlantRecord(pid, 0.4 * pid, 0.75 if pid % 2 else 1.5, 0.05, 1, 0, 0, 0.0, 0.0)


def _claim(run_id: int, pid: int) -> Treatment:
    return Treatment(pid, "spray", 0.0, 0, 1.5, 0, 0.0, 0.0, 0.0, run_id)


def make_ledger(folder: Path, *, alarms: tuple[str, ...] = ("row_lost",)) -> str:
    """A SQLite ledger with run 1 ("morning", field "north") holding the plants of :data:`STATUSES`, and
    *alarms* recorded for the run; returns its URL."""
    url = f"sqlite:///{(folder / 'ledger.db').resolve()}"
    with open_ledger(url) as led:
        run = led.open_run("morning", field="north").run_id
        led.commit(FrameCommit(run, 0, 0.0, 0.0, 0.0, 0.0, plants=tuple(_plant(p) for p in STATUSES),
                               claims=(_claim(run, 1), _claim(run, 2), _claim(run, 3))))
        led.commit(FrameCommit(run, 1, 0.1, 0.05, 0.0, 0.0,
                               events=(ValveEvent(0.1, 1, 0, 1, "open"), ValveEvent(0.11, 1, 0, 1, "close")),
                               status_updates=((1, "spray", "sprayed"), (3, "spray", "failed"))))
        for name in alarms:
            led.record_event("alarm", name, field="north", run_id=run, detail=f"{name} in the test")
    return url


def snapshot(url: str) -> list[str]:
    """Every row of every table (SQL dump) of a SQLite ledger: equal snapshots mean nothing changed."""
    conn = sqlite3.connect(url.removeprefix("sqlite:///"))
    try:
        return list(conn.iterdump())
    finally:
        conn.close()
