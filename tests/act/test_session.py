"""The treatment session: grouped commits survive interruptions anywhere in a group; typed checkpoints."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest

from rowsight.act.ledger import open_ledger
from rowsight.act.session import CHECKPOINT_VERSION, Checkpoint, CommitGrouping, SessionState
from rowsight.apps.spray import run_spray
from rowsight.core.errors import InputError
from tests.apps.conftest import FRAMES, detections_only, sim_seq  # noqa: F401  (fixture)


class Interrupted(Exception):
    """Stands for a kill: nothing after it is committed."""


@pytest.fixture(scope="module")
def bare(sim_seq: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:  # noqa: F811
    return detections_only(sim_seq, tmp_path_factory.mktemp("session") / "bare")


def _snapshot(url: str) -> tuple[list[tuple], list[tuple], dict[int, tuple[float, float]], bool]:
    with open_ledger(url) as led:
        info = led.open_run("r")
        tr = sorted((t.plant_id, t.frame, round(t.t_s, 9), t.nozzle, t.status)
                    for t in led.treatments(run_id=info.run_id))
        ev = [(round(e.t_s, 9), e.frame, e.nozzle, e.plant_id, e.action) for e in led.valve_events(info.run_id)]
        plants = {p.plant_id: (round(p.x_field_m, 9), round(p.y_field_m, 9)) for p in led.plants("default")}
        ok = led.check().ok
    return tr, ev, plants, ok


def _spray(bare: Path, url: str, out: Path, grouping: CommitGrouping, **kw: object):
    return run_spray(bare, url, out, run_name="r", odometry=bare / "odometry.csv", grouping=grouping, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("grouping", [CommitGrouping(), CommitGrouping(max_frames=7, max_delay_s=10.0),
                                      CommitGrouping(max_frames=1)], ids=["default", "7-frames", "every-frame"])
def test_interrupted_anywhere_in_a_group_the_resumed_run_is_the_uninterrupted_run(bare, tmp_path, grouping):
    ref_url = f"sqlite:///{tmp_path / 'ref.db'}"
    ref = _spray(bare, ref_url, tmp_path / "ref", grouping)
    assert ref.claimed > 0 and ref.sprayed > 0
    if grouping.max_frames > 1:
        assert ref.commits < FRAMES / 2  # grouped
    url = f"sqlite:///{tmp_path / 'run.db'}"
    stops = [3, 11, 24, 26, 27, 40, 51, 58]  # inside groups, on commits, around valve opens (25, 27, 50, 52)
    for stop in stops:
        def interrupt(sf: object, stop: int = stop) -> None:
            if sf.frame == stop:  # type: ignore[attr-defined]
                raise Interrupted(stop)

        with pytest.raises(Interrupted):
            _spray(bare, url, tmp_path / "run", grouping, on_frame=interrupt)
        with open_ledger(url) as led:  # nothing of the interrupted group's later frames is committed
            assert (led.last_frame(led.open_run("r").run_id) or 0) <= stop
    _spray(bare, url, tmp_path / "run", grouping)
    got, want = _snapshot(url), _snapshot(ref_url)
    assert got[3] and want[3]
    assert got[0] == want[0]  # treatments: same plants, claim frames, nozzles, statuses
    assert got[1] == want[1]  # valve events
    assert got[2] == want[2]  # field positions


def test_every_valve_event_is_committed_with_or_after_its_claim(bare, tmp_path):
    url = f"sqlite:///{tmp_path / 'l.db'}"
    _spray(bare, url, tmp_path / "o", CommitGrouping(max_frames=30, max_delay_s=10.0))
    with open_ledger(url) as led:
        run_id = led.open_run("r").run_id
        claim_frame = {t.plant_id: t.frame for t in led.treatments(run_id=run_id)}
        opens = [e for e in led.valve_events(run_id) if e.action == "open"]
    assert opens and all(claim_frame[e.plant_id] <= e.frame for e in opens)


@pytest.mark.parametrize("version", [1, CHECKPOINT_VERSION + 1, None])
def test_a_run_with_a_checkpoint_of_another_version_is_refused_in_one_line(bare, tmp_path, version):
    url = f"sqlite:///{tmp_path / 'l.db'}"

    def stop(f: int) -> None:
        if f >= 20:
            raise Interrupted

    with pytest.raises(Interrupted):
        _spray(bare, url, tmp_path / "o", CommitGrouping(), after_commit=stop)
    con = sqlite3.connect(tmp_path / "l.db")
    state = json.loads(con.execute("SELECT state_json FROM checkpoints").fetchone()[0])
    state["version"] = version
    con.execute("UPDATE checkpoints SET state_json = ?", (json.dumps(state),))
    con.commit()
    con.close()
    with pytest.raises(InputError, match="checkpoint of version") as err:
        _spray(bare, url, tmp_path / "o", CommitGrouping())
    assert "\n" not in str(err.value)


def test_the_checkpoint_round_trips_and_a_damaged_one_is_one_line():
    st = SessionState(first_seen={3: (1, 0.0)}, open={2: 3}, settled=[1], prime_boxes=[[0.0, 1.0, 2.0, 3.0]],
                      last_commit_t_s=0.5)
    ck = Checkpoint({"t": 1}, {"p": 2}, st)
    back = Checkpoint.from_dict(json.loads(json.dumps(ck.to_dict())), "l.db", "r")
    assert back == ck
    with pytest.raises(InputError, match="damaged"):
        Checkpoint.from_dict({"version": CHECKPOINT_VERSION, "tracker": {}, "planner": {}, "session": {}}, "l", "r")
    with pytest.raises(InputError, match="resumable checkpoint"):
        Checkpoint.from_dict(None, "l.db", "r")


@pytest.mark.parametrize("kw", [{"max_frames": 0}, {"max_frames": 1.5}, {"max_delay_s": -1.0},
                                {"max_delay_s": float("nan")}])
def test_bad_grouping_bounds_are_refused(kw):
    with pytest.raises(InputError):
        CommitGrouping(**kw)
