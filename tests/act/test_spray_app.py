"""The spray application end to end on simulated runs: floors, shared fields, resume, bad ledgers."""

import subprocess
import sys

import pytest

from rowsight.act.ledger import open_ledger
from rowsight.act.spray import default_boom
from rowsight.apps.spray import evaluate_baseline_run, evaluate_spray_run, run_spray
from rowsight.core.errors import InputError
from rowsight.eval.spray import read_valve_events_csv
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
    assert ev.valve_times == "actual"  # the simulated valves' own record, with the boom's latencies
    assert ev.eligible >= 10
    assert ev.covered_95_fraction >= 0.99
    assert ev.double_sprayed == 0 and ev.sprays_missing == 0
    intended = evaluate_spray_run(bf_sequence, tmp_path / "out" / "valve_events.csv", valve_times="intended")
    assert intended.valve_times == "intended" and intended.covered_95 == ev.covered_95
    # valves with the configured latency switch when planned, for the plants planned (the closes sent to
    # every valve at the end of the run land one close latency after their ground time)
    planned, actual = (sorted(read_valve_events_csv(tmp_path / "out" / name), key=lambda r: (r.nozzle, r.t_s))
                       for name in ("valve_events.csv", "valve_actual.csv"))
    assert [(r.nozzle, r.plant_id, r.action) for r in actual] == [(r.nozzle, r.plant_id, r.action) for r in planned]
    last = max(r.frame for r in planned)
    assert all(abs(a.t_s - b.t_s) < 2e-6 or b.frame == last for a, b in zip(actual, planned, strict=True))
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


@pytest.mark.slow
def test_a_valve_latency_the_planner_does_not_know_shows_in_the_evaluation(bf_sequence, tmp_path):
    boom = default_boom()
    late = {"open_latency_s": boom.valve_open_latency_s + 0.2, "close_latency_s": boom.valve_close_latency_s + 0.2,
            "jitter_s": 0.01, "seed": 3}
    run_spray(bf_sequence, f"sqlite:///{tmp_path / 'l.db'}", tmp_path / "out", driver_options=late)
    events = tmp_path / "out" / "valve_events.csv"
    actual = evaluate_spray_run(bf_sequence, events)
    intended = evaluate_spray_run(bf_sequence, events, valve_times="intended")
    assert actual.valve_times == "actual" and intended.valve_times == "intended"
    assert intended.covered_95_fraction >= 0.99  # what the planner meant
    assert actual.covered_95_fraction <= 0.5  # what landed, 9 cm late
    assert actual.mean_coverage < intended.mean_coverage - 0.05


@pytest.mark.slow
def test_a_resumed_run_has_no_partial_record_of_valve_times(bf_sequence, tmp_path):
    url, out = f"sqlite:///{tmp_path / 'l.db'}", tmp_path / "out"

    crashed_at: list[int] = []

    def crash(frame: int) -> None:  # the first commit at or after frame 60 (frames are grouped into commits)
        if frame >= 60:
            crashed_at.append(frame)
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_spray(bf_sequence, url, out, after_commit=crash)
    (out / "valve_actual.csv").write_text("left by an earlier run\n")
    res = run_spray(bf_sequence, url, out)
    assert res.resumed_from == crashed_at[0]
    assert not (out / "valve_actual.csv").exists()  # this invocation's driver saw only part of the run
    assert evaluate_spray_run(bf_sequence, out / "valve_events.csv").valve_times == "intended"
    with pytest.raises(InputError, match=r"valve_actual\.csv"):
        evaluate_spray_run(bf_sequence, out / "valve_events.csv", valve_times="actual")
