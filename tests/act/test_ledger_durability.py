"""Durability and concurrency with real processes: SIGKILL at random moments loses no committed frame and
leaves no partial one; concurrent writers to one field still treat each plant exactly once."""

from __future__ import annotations

import json
import random
import signal
import subprocess
import sys
import time

import pytest

from rowsight.act.ledger import ValveEvent, open_ledger

# Commits frames forever: frame f upserts plants 2f and 2f+1, claims 2f, and sprays the plant claimed in
# the previous frame (open + close + "sprayed"), with a checkpoint naming the frame.
KILLED_CHILD = r"""
import sys
from rowsight.act.ledger import FrameCommit, PlantRecord, Treatment, ValveEvent, open_ledger
led = open_ledger(sys.argv[1])
run = led.open_run("mid-row", field="f", contiguous=True)
f = 0 if run.last_frame is None else run.last_frame + 1
expected = None if run.last_frame is None else {"frame": run.last_frame, "next": f * 2, "pad": "x" * 800}
assert run.checkpoint == expected
print("ready", f, flush=True)
while True:
    t = 0.1 * f
    updates, events = (), ()
    if f > 0:
        updates = ((2 * f - 2, "spray", "sprayed"),)
        events = (ValveEvent(t, f, 0, 2 * f - 2, "open"), ValveEvent(t + 0.01, f, 0, 2 * f - 2, "close"))
    led.commit(FrameCommit(
        run.run_id, f, t, 0.05 * f, 0.0, 0.0,
        plants=tuple(PlantRecord(p, 0.3 * p, 0.75, 0.06, 1, f, f, t, t) for p in (2 * f, 2 * f + 1)),
        claims=(Treatment(2 * f, "spray", t, f, 1.5, 0, 0.05 * f, 0.0, 0.0, run.run_id),),
        status_updates=updates, events=events,
        checkpoint={"frame": f, "next": 2 * f + 2, "pad": "x" * 800},
    ))
    f += 1
"""

# Claims every plant 0..n-1 in its own random order, in batches of 8 per frame; prints what it got.
WRITER = r"""
import json, random, sys, time
from rowsight.act.ledger import FrameCommit, PlantRecord, Treatment, open_ledger
url, name, seed, n = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
ids = list(range(n))
random.Random(seed).shuffle(ids)
led = open_ledger(url)
run = led.open_run(name, field="shared")
print("ready", flush=True)
sys.stdin.readline()
claimed, rejected = [], []
for f in range(0, n, 8):
    batch = ids[f:f + 8]
    res = led.commit(FrameCommit(
        run.run_id, f, 0.1 * f, 0.0, 0.0, 0.0,
        plants=tuple(PlantRecord(p, 0.3 * p, 0.75, 0.06, 1, f, f, 0.1 * f, 0.1 * f) for p in batch),
        claims=tuple(Treatment(p, "spray", 0.1 * f, f, 1.5, 0, 0.0, 0.0, 0.0, run.run_id) for p in batch),
    ))
    claimed += res.claimed
    rejected += res.rejected
    time.sleep(0.003)  # let the other writer in between frames, as a camera's frame rate would
led.close()
print(json.dumps({"claimed": claimed, "rejected": rejected}), flush=True)
"""


def assert_complete_up_to_last_frame(url: str) -> int | None:
    """The ledger passes check() and holds every frame up to its last one, in full, and nothing after."""
    with open_ledger(url) as led:
        report = led.check()
        assert report.ok, report.problems
        run = led.open_run("mid-row", field="f", contiguous=True)
        last = run.last_frame
        if last is None:
            assert led.plants("f") == [] and led.treatments() == []
            return None
        assert run.checkpoint == {"frame": last, "next": 2 * last + 2, "pad": "x" * 800}
        assert [p.plant_id for p in led.plants("f")] == list(range(2 * last + 2))
        assert {t.plant_id: t.status for t in led.treatments(field="f")} == {
            **{2 * i: "sprayed" for i in range(last)}, 2 * last: "planned"}
        events = led.valve_events(run.run_id)
        assert len(events) == 2 * last
        if last > 0:
            assert events[-1] == ValveEvent(0.1 * last + 0.01, last, 0, 2 * last - 2, "close")
        return last


def test_sigkill_at_random_moments_loses_no_committed_frame(ledger_url: str) -> None:
    rng = random.Random(20240607)
    lasts: list[int] = []
    for attempt in range(4):
        child = subprocess.Popen([sys.executable, "-c", KILLED_CHILD, ledger_url],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            if attempt == 0:  # may land in start-up, schema creation or the first commits
                time.sleep(rng.uniform(0.0, 0.4))
            else:
                line = child.stdout.readline()
                assert line.startswith("ready"), child.stderr.read()
                time.sleep(rng.uniform(0.02, 0.3))
            child.send_signal(signal.SIGKILL)
            _, err = child.communicate(timeout=30)
        finally:
            if child.poll() is None:
                child.kill()
                child.wait()
        assert child.returncode == -signal.SIGKILL, err  # it was killed, it did not fail on its own
        last = assert_complete_up_to_last_frame(ledger_url)
        if last is not None:
            lasts.append(last)
    assert lasts and lasts[-1] > 0 and lasts == sorted(lasts)


def test_concurrent_writers_treat_each_plant_exactly_once(ledger_url: str) -> None:
    n = 120
    with open_ledger(ledger_url):  # create the schema first (concurrent creation has its own lock)
        pass
    writers = [
        subprocess.Popen([sys.executable, "-c", WRITER, ledger_url, f"writer-{i}", str(i), str(n)],
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for i in range(2)
    ]
    try:
        for w in writers:
            assert w.stdout.readline().startswith("ready"), w.stderr.read()
        for w in writers:  # start both at once
            w.stdin.write("go\n")
            w.stdin.flush()
        results = []
        for w in writers:
            out, err = w.communicate(timeout=60)
            assert w.returncode == 0, err
            results.append(json.loads(out.strip().splitlines()[-1]))
    finally:
        for w in writers:
            if w.poll() is None:
                w.kill()
                w.wait()
    claimed = [set(r["claimed"]) for r in results]
    assert claimed[0].isdisjoint(claimed[1])
    assert claimed[0] | claimed[1] == set(range(n))
    for r in results:
        assert sorted(r["claimed"] + r["rejected"]) == list(range(n))
    with open_ledger(ledger_url) as led:
        assert led.treated_ids("shared", "spray") == set(range(n))
        by_run = {run.name: run.run_id for run in led.runs("shared")}
        for i in range(2):
            assert {t.plant_id for t in led.treatments(run_id=by_run[f"writer-{i}"])} == claimed[i]
        report = led.check()
        assert report.ok, report.problems
        assert report.counts["treatments"] == n


@pytest.mark.parametrize("n_openers", [3])
def test_concurrent_first_opens_create_one_schema(ledger_url: str, n_openers: int) -> None:
    code = "import sys; from rowsight.act.ledger import open_ledger; open_ledger(sys.argv[1]).close()"
    procs = [subprocess.Popen([sys.executable, "-c", code, ledger_url], stderr=subprocess.PIPE, text=True)
             for _ in range(n_openers)]
    for p in procs:
        _, err = p.communicate(timeout=60)
        assert p.returncode == 0, err
    with open_ledger(ledger_url) as led:
        assert led.check().ok
