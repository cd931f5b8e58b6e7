"""The spray application end to end on simulated runs: floors, shared fields, resume, bad ledgers."""

import subprocess
import sys

import pytest

from rowsight.act.ledger import open_ledger
from rowsight.apps.spray import evaluate_baseline_run, evaluate_spray_run, run_spray
from rowsight.sim.topdown import TopDownSimulator, write_sequence


@pytest.fixture(scope="module")
def bf_sequence(tmp_path_factory):
    seq = tmp_path_factory.mktemp("bf") / "seq"
    write_sequence(TopDownSimulator().run("back-and-forth", seed=1), seq)
    return seq


@pytest.mark.slow
def test_back_and_forth_meets_the_spray_floors(bf_sequence, tmp_path):
    res = run_spray(bf_sequence, f"sqlite:///{tmp_path / 'l.db'}", tmp_path / "out")
    ev = evaluate_spray_run(bf_sequence, tmp_path / "out" / "valve_events.csv")
    assert ev.eligible >= 10
    assert ev.covered_95_fraction >= 0.99
    assert ev.double_sprayed == 0 and ev.sprays_missing == 0
    base = evaluate_baseline_run(bf_sequence)
    assert base.double_sprayed >= 10  # what tracking removes: the no-memory sprayer hits them again
    assert ev.chemical_ml < base.chemical_ml
    with open_ledger(f"sqlite:///{tmp_path / 'l.db'}") as led:
        assert led.check().ok
        assert len(led.treatments()) == res.claimed


@pytest.mark.slow
def test_a_second_run_over_the_same_field_treats_nothing_again(bf_sequence, tmp_path):
    url = f"sqlite:///{tmp_path / 'l.db'}"
    first = run_spray(bf_sequence, url, tmp_path / "a", run_name="morning")
    second = run_spray(bf_sequence, url, tmp_path / "b", run_name="afternoon")
    assert first.claimed > 0
    assert second.claimed == 0 and second.sprayed == 0


@pytest.mark.slow
def test_two_sprayers_on_one_postgres_field_treat_each_plant_once(bf_sequence, tmp_path, pg_url):
    ref = run_spray(bf_sequence, f"sqlite:///{tmp_path / 'ref.db'}", tmp_path / "ref")
    cmd = [sys.executable, "-m", "rowsight", "spray", str(bf_sequence), "--ledger", pg_url]
    procs = [subprocess.Popen([*cmd, "--out", str(tmp_path / name), "--run", name], stderr=subprocess.PIPE, text=True)
             for name in ("robot-a", "robot-b")]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    with open_ledger(pg_url) as led:
        treated = [t.plant_id for t in led.treatments(field="default")]
        assert led.check().ok
    assert len(treated) == len(set(treated)) == ref.claimed  # each plant once, by one of the two


def test_a_corrupted_ledger_file_is_refused_and_left_untouched(bf_sequence, tmp_path):
    bad = tmp_path / "ledger.db"
    bad.write_bytes(b"this is not a database" * 100)
    before = bad.read_bytes()
    out = subprocess.run([sys.executable, "-m", "rowsight", "spray", str(bf_sequence), "--ledger",
                          f"sqlite:///{bad}", "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and str(bad) in lines[0]
    assert bad.read_bytes() == before


@pytest.mark.slow
def test_a_driver_fault_stops_spraying_and_is_recorded(bf_sequence, tmp_path):
    url = f"sqlite:///{tmp_path / 'l.db'}"
    res = run_spray(bf_sequence, url, tmp_path / "out", driver_options={"fail_at": (4,)})
    assert res.faults, "the fault must be reported"
    with open_ledger(url) as led:
        info = led.open_run("seq")
        statuses = {t.status for t in led.treatments(run_id=info.run_id)}
        events = led.valve_events(info.run_id)
        assert led.check().ok
    assert "failed" in statuses or "sprayed" in statuses
    assert "planned" not in statuses  # every claim settled
    opens = [e for e in events if e.action == "open"]
    assert len(opens) <= 3  # the fifth command failed: nothing opened after it
