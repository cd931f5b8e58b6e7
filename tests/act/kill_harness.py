"""Crash-and-resume harness: SIGKILL ``rowsight spray`` at random points and restart it each time.

Used by ``tests/act/test_spray_kill.py`` (30 kills, in CI) and ``bench/spray_faults.py`` (more). Each kill
waits until the run has committed a randomly chosen frame (read from the ledger, read-only), sleeps a random
few milliseconds more so the kill lands anywhere in a frame's work (detecting, tracking, mid-transaction,
sending valve commands), then sends SIGKILL. Frames are grouped into commits (a valve command always commits
first), so the random extra wait spans a commit group: a kill lands anywhere in a group, and the resumed
process redoes the group's frames. At the end the run is completed and compared with an uninterrupted run of
the same sequence.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rowsight.act.ledger import open_ledger
from rowsight.act.session import CommitGrouping
from rowsight.apps.spray import run_spray


@dataclass
class KillReport:
    kills: int
    kill_frames: list[int] = field(default_factory=list)
    double_sprayed: int = 0
    lost_treatments: list[int] = field(default_factory=list)
    extra_treatments: list[int] = field(default_factory=list)
    treatments_match: bool = False
    events_match: bool = False
    plants_match: bool = False
    check_ok: bool = False
    problems: tuple[str, ...] = ()
    seconds: float = 0.0
    frames: int = 0
    reference_commits: int = 0


def _last_frame(db: Path, run: str) -> int:
    if not db.exists():
        return -1
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.05)
        try:
            row = con.execute("SELECT MAX(f.frame) FROM frames f JOIN runs r ON r.run_id = f.run_id "
                              "WHERE r.name = ?", (run,)).fetchone()
        finally:
            con.close()
    except sqlite3.Error:
        return -1
    return -1 if row is None or row[0] is None else int(row[0])


def _spray_cmd(seq: Path, url: str, out: Path, run: str, commit_frames: int) -> list[str]:
    return [sys.executable, "-m", "rowsight", "spray", str(seq), "--ledger", url, "--out", str(out), "--run", run,
            "--commit-frames", str(commit_frames)]


def _commits(db: Path, run: str) -> int:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        row = con.execute("SELECT COUNT(*) FROM frames f JOIN runs r ON r.run_id = f.run_id WHERE r.name = ?",
                          (run,)).fetchone()
    finally:
        con.close()
    return int(row[0])


def _snapshot(url: str, run: str) -> tuple[list[tuple], list[tuple], dict[int, tuple[float, float]], bool, tuple]:
    with open_ledger(url) as led:
        info = led.open_run(run)
        tr = sorted((t.plant_id, t.kind, t.frame, round(t.t_s, 9), t.nozzle, t.status)
                    for t in led.treatments(run_id=info.run_id))
        ev = [(round(e.t_s, 9), e.frame, e.nozzle, e.plant_id, e.action) for e in led.valve_events(info.run_id)]
        plants = {p.plant_id: (round(p.x_field_m, 9), round(p.y_field_m, 9)) for p in led.plants("default")}
        rep = led.check()
    return tr, ev, plants, rep.ok, rep.problems


def kill_and_resume(seq: Path, work: Path, kills: int = 30, seed: int = 0, max_wait_s: float = 120.0,
                    commit_frames: int = 30, max_delay_s: float = 0.3) -> KillReport:
    """Kill a spray run *kills* times at random frames, finish it, and compare with an uninterrupted run.

    Args:
        commit_frames: ``--commit-frames`` of every run (frames per ledger commit at most).
        max_delay_s: The random wait after the target frame was committed is uniform in [0, max_delay_s].
    """
    t0 = time.perf_counter()
    work.mkdir(parents=True, exist_ok=True)
    ref_url = f"sqlite:///{work / 'reference.db'}"
    run_spray(seq, ref_url, work / "reference", run_name="bf", grouping=CommitGrouping(max_frames=commit_frames))
    db = work / "killed.db"
    url = f"sqlite:///{db}"
    n = int(next(line.split("=", 1)[1] for line in (seq / "seqinfo.ini").read_text().splitlines()
                 if line.lower().startswith("seqlength")))
    rng = np.random.default_rng(seed)
    targets = sorted(rng.choice(np.arange(1, n), size=min(kills, n - 1), replace=False).tolist())
    report = KillReport(kills=len(targets), frames=n, reference_commits=_commits(work / "reference.db", "bf"))
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    for target in targets:
        proc = subprocess.Popen(_spray_cmd(seq, url, work / "killed", "bf", commit_frames), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, env=env)
        deadline = time.monotonic() + max_wait_s
        while proc.poll() is None and _last_frame(db, "bf") < target and time.monotonic() < deadline:
            time.sleep(0.002)
        time.sleep(float(rng.uniform(0.0, max_delay_s)))
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        proc.wait()
        report.kill_frames.append(_last_frame(db, "bf"))
    done = subprocess.run(_spray_cmd(seq, url, work / "killed", "bf", commit_frames), capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"final resume failed: {done.stderr.strip().splitlines()[-1:]}")
    ref = _snapshot(ref_url, "bf")
    got = _snapshot(url, "bf")
    ref_ids = [t[0] for t in ref[0]]
    got_ids = [t[0] for t in got[0]]
    report.double_sprayed = len(got_ids) - len(set(got_ids))
    report.lost_treatments = sorted(set(ref_ids) - set(got_ids))
    report.extra_treatments = sorted(set(got_ids) - set(ref_ids))
    report.treatments_match = got[0] == ref[0]
    report.events_match = got[1] == ref[1]
    report.plants_match = got[2] == ref[2]
    report.check_ok, report.problems = got[3], got[4]
    report.seconds = time.perf_counter() - t0
    return report
