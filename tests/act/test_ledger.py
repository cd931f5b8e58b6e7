"""Ledger contract: the behaviour both backends share (exactly-once, atomic commits, resume, reads)."""

from __future__ import annotations

import math

import pytest

from rowsight.act.ledger import (
    SCHEMA_VERSION,
    FrameCommit,
    Ledger,
    PlantRecord,
    RunInfo,
    Treatment,
    ValveEvent,
    open_ledger,
)
from rowsight.core.errors import InputError
from tests.act.conftest import claim, frame_commit, plant, spray, valve


@pytest.fixture
def ledger(ledger_url: str):
    with open_ledger(ledger_url) as led:
        yield led


def test_is_a_ledger_and_creates_its_schema(ledger: Ledger) -> None:
    assert isinstance(ledger, Ledger)
    report = ledger.check()
    assert report.ok, report.problems
    assert report.counts["schema_version"] == SCHEMA_VERSION
    assert report.counts["runs"] == report.counts["treatments"] == 0


def test_exactly_once_per_kind_per_field(ledger: Ledger) -> None:
    a = ledger.open_run("pass-a", field="north")
    res = ledger.commit(frame_commit(a.run_id, 0, plants=(plant(1), plant(2)),
                                     claims=(claim(a.run_id, 1, 0), claim(a.run_id, 2, 0))))
    assert res.claimed == (1, 2) and res.rejected == ()
    # The same run, a frame later (robot reversed over the plant): rejected, not raised.
    res = ledger.commit(frame_commit(a.run_id, 1, claims=(claim(a.run_id, 1, 1),)))
    assert res.claimed == () and res.rejected == (1,)
    # Another run in the same field, over the same plant (its own tracker id 7, at plant 2's position):
    # rejected. Another kind: allowed.
    b = ledger.open_run("pass-b", field="north")
    res = ledger.commit(frame_commit(b.run_id, 0, plants=(plant(7, x=0.6),),
                                     claims=(claim(b.run_id, 7, 0), claim(b.run_id, 7, 0, "fertilize"))))
    assert res.claimed == (7,) and res.rejected == (7,)
    assert ledger.treated_ids("north", "spray", run_id=a.run_id) == {1, 2}
    assert ledger.treated_ids("north", "spray", run_id=b.run_id) == {7}  # treated by run a at its position
    assert ledger.treated_ids("north", "fertilize", run_id=b.run_id) == {7}
    assert ledger.treated_ids("north", "fertilize", run_id=a.run_id) == {2}
    # Another field has its own plants.
    c = ledger.open_run("pass-a", field="south")
    res = ledger.commit(frame_commit(c.run_id, 0, plants=(plant(1),), claims=(claim(c.run_id, 1, 0),)))
    assert res.claimed == (1,)
    assert ledger.is_treated("north", 1, "spray", run_id=a.run_id) and ledger.is_treated("south", 1, "spray")
    assert not ledger.is_treated("south", 1, "fertilize") and not ledger.is_treated("north", 3, "spray", a.run_id)
    assert ledger.is_treated("north", 7, "spray")  # the field's current run is b
    assert [(t.plant_id, t.kind, t.run_id) for t in ledger.treatments(field="north")] == [
        (1, "spray", a.run_id), (2, "spray", a.run_id), (7, "fertilize", b.run_id)]
    assert ledger.check().ok


def test_duplicate_claims_in_one_commit_keep_the_first(ledger: Ledger) -> None:
    r = ledger.open_run("r")
    first = claim(r.run_id, 5, 0, nozzle=1)
    res = ledger.commit(frame_commit(r.run_id, 0, plants=(plant(5),), claims=(first, claim(r.run_id, 5, 0, nozzle=2))))
    assert res.claimed == (5,) and res.rejected == (5,)
    assert ledger.treatments() == [first]


@pytest.mark.parametrize("fail_at", ["status_update", "checkpoint"])
def test_a_failed_commit_leaves_nothing_of_its_frame(ledger: Ledger, fail_at: str, monkeypatch) -> None:
    r = ledger.open_run("r", contiguous=True)
    ledger.commit(frame_commit(r.run_id, 0, plants=(plant(1),), claims=(claim(r.run_id, 1, 0),), checkpoint={"f": 0}))
    before = (ledger.plants("default"), ledger.treatments(), ledger.valve_events(r.run_id))
    big = frame_commit(
        r.run_id, 1, plants=(plant(1, frame=1, x=9.0), plant(2, 1)), claims=(claim(r.run_id, 2, 1),),
        status_updates=((1, "spray", "sprayed"),) if fail_at == "checkpoint" else ((7, "spray", "sprayed"),),
        events=(valve(1, 1, "open"),), checkpoint={"f": 1},
    )
    if fail_at == "checkpoint":  # an unexpected error at the last statement of the transaction
        real = ledger._x

        def failing(sql: str, params: tuple = ()):
            if sql.startswith("INSERT INTO checkpoints"):
                raise RuntimeError("disk on fire")
            return real(sql, params)
        monkeypatch.setattr(ledger, "_x", failing)
        with pytest.raises(RuntimeError):
            ledger.commit(big)
        monkeypatch.undo()
    else:  # a bad status update (no such treatment), after frame, plants, claims went in
        with pytest.raises(InputError, match="plant 7"):
            ledger.commit(big)
    assert (ledger.plants("default"), ledger.treatments(), ledger.valve_events(r.run_id)) == before
    assert ledger.last_frame(r.run_id) == 0
    assert ledger.open_run("r").checkpoint == {"f": 0}
    assert ledger.check().ok
    # The frame can be committed once fixed.
    ok = ledger.commit(frame_commit(r.run_id, 1, plants=(plant(2, 1),), claims=(claim(r.run_id, 2, 1),)))
    assert ok.claimed == (2,) and ledger.last_frame(r.run_id) == 1


def test_resume_returns_last_frame_and_its_checkpoint(ledger_url: str) -> None:
    with open_ledger(ledger_url) as led:
        r = led.open_run("row-7", field="f", meta={"operator": "ana"})
        assert r == RunInfo(r.run_id, "f", "row-7", False, None, None)
        for f in range(3):
            led.commit(frame_commit(r.run_id, f, plants=(plant(f, f),), checkpoint={"frame": f, "next_id": f + 1}))
    with open_ledger(ledger_url) as led:
        again = led.open_run("row-7", field="f")
        assert again == RunInfo(r.run_id, "f", "row-7", True, 2, {"frame": 2, "next_id": 3})
        assert led.last_frame(r.run_id) == 2
        other = led.open_run("row-7", field="g")  # the name is per field
        assert other.run_id != r.run_id and not other.resumed
        with pytest.raises(InputError, match="resume=False"):
            led.open_run("row-7", field="f", resume=False)
        # A commit without checkpoint clears it: a resume never restores state older than the ledger.
        led.commit(frame_commit(r.run_id, 3))
        assert led.open_run("row-7", field="f").checkpoint is None
        assert [x.name for x in led.runs()] == ["row-7", "row-7"]
        assert led.check().ok


def test_frames_must_increase_and_contiguous_runs_have_no_gaps(ledger: Ledger) -> None:
    r = ledger.open_run("r", contiguous=True)
    ledger.commit(frame_commit(r.run_id, 10))
    with pytest.raises(InputError, match="frame 10 after 10"):
        ledger.commit(frame_commit(r.run_id, 10))
    with pytest.raises(InputError, match="contiguous"):
        ledger.commit(frame_commit(r.run_id, 12))
    loose = ledger.open_run("loose")
    ledger.commit(frame_commit(loose.run_id, 0))
    ledger.commit(frame_commit(loose.run_id, 5))  # skipped frames are fine here
    with pytest.raises(InputError, match="increase"):
        ledger.commit(frame_commit(loose.run_id, 3))
    with pytest.raises(InputError, match="run_id 999"):
        ledger.commit(frame_commit(999, 0))
    assert ledger.check().ok


def test_valves_move_only_for_plants_this_run_claimed(ledger: Ledger) -> None:
    r = ledger.open_run("r")
    # an open in the same commit as a granted claim is recorded (the app sends it after the commit)
    res = ledger.commit(frame_commit(r.run_id, 0, plants=(plant(1), plant(2), plant(3)),
                                     claims=(claim(r.run_id, 1, 0), claim(r.run_id, 3, 0)),
                                     events=(valve(0, 3, "open"),)))
    assert res.claimed == (1, 3) and res.dropped_events == ()
    ledger.commit(frame_commit(r.run_id, 1, events=(valve(1, 3, "close"),),
                               status_updates=((3, "spray", "sprayed"),)))
    with pytest.raises(InputError, match="plant 2"):  # never claimed
        ledger.commit(frame_commit(r.run_id, 2, events=(valve(2, 2, "open"),)))
    ledger.commit(spray(r.run_id, 2, 1))
    assert ledger.valve_events(r.run_id)[-2:] == [valve(2, 1, "open"), valve(2, 1, "close")]
    assert sorted(t.status for t in ledger.treatments()) == ["sprayed", "sprayed"]
    # A claim refused in the same commit drops that plant's events (they must not be sent).
    other = ledger.open_run("other")
    res = ledger.commit(frame_commit(other.run_id, 0, plants=(plant(1),), claims=(claim(other.run_id, 1, 0),),
                                     events=(valve(0, 1, "open"),), status_updates=((1, "spray", "sprayed"),)))
    assert res.rejected == (1,) and res.dropped_events == (valve(0, 1, "open"),)
    assert ledger.valve_events(other.run_id) == []
    # Another run cannot move valves or statuses for this run's claim.
    with pytest.raises(InputError, match="this run claimed"):
        ledger.commit(frame_commit(other.run_id, 1, events=(valve(1, 1, "open"),)))
    with pytest.raises(InputError, match=f"no 'spray' treatment of plant 1 in run {other.run_id}"):
        ledger.commit(frame_commit(other.run_id, 1, status_updates=((1, "spray", "failed"),)))
    assert ledger.check().ok


def test_status_goes_from_planned_to_sprayed_or_failed_only(ledger: Ledger) -> None:
    r = ledger.open_run("r")
    ledger.commit(frame_commit(r.run_id, 0, plants=(plant(1), plant(2)),
                               claims=(claim(r.run_id, 1, 0), claim(r.run_id, 2, 0))))
    ledger.commit(spray(r.run_id, 1, 1, status_updates=((2, "spray", "failed"),)))
    ledger.commit(frame_commit(r.run_id, 2, status_updates=((1, "spray", "sprayed"),)))  # repeat: no-op
    with pytest.raises(InputError, match="'failed' -> 'planned'"):
        ledger.commit(frame_commit(r.run_id, 3, status_updates=((2, "spray", "planned"),)))
    with pytest.raises(InputError, match="'sprayed' -> 'failed'"):
        ledger.commit(frame_commit(r.run_id, 3, status_updates=((1, "spray", "failed"),)))
    assert {t.plant_id: t.status for t in ledger.treatments(run_id=r.run_id)} == {1: "sprayed", 2: "failed"}
    assert ledger.check().ok


def test_plant_upserts_keep_the_first_sighting(ledger: Ledger) -> None:
    r = ledger.open_run("r")
    ledger.commit(frame_commit(r.run_id, 0, plants=(plant(3, frame=0, x=1.0),)))
    ledger.commit(frame_commit(r.run_id, 4, plants=(PlantRecord(3, 1.02, 0.74, 0.07, 2, 4, 4, 0.4, 0.4),)))
    assert ledger.plants("default") == [PlantRecord(3, 1.02, 0.74, 0.07, 2, 0, 4, 0.0, 0.4)]
    assert ledger.plants("elsewhere") == []


def test_records_round_trip(ledger: Ledger) -> None:
    r = ledger.open_run("r")
    t = Treatment(4, "spray", 12.25, 0, 0.8, 3, 10.5, -0.25, math.pi / 3, r.run_id)
    ledger.commit(FrameCommit(r.run_id, 0, 12.25, 10.5, -0.25, math.pi / 3, plants=(plant(4),), claims=(t,)))
    ev = (ValveEvent(12.5, 1, 3, 4, "open"), ValveEvent(12.55, 1, 3, 4, "close"))
    ledger.commit(FrameCommit(r.run_id, 1, 12.5, 10.6, -0.25, 1.0, events=ev,
                              status_updates=((4, "spray", "sprayed"),)))
    assert ledger.treatments(run_id=r.run_id) == [Treatment(**{**t.__dict__, "status": "sprayed"})]
    assert ledger.valve_events(r.run_id) == list(ev)
    assert ledger.treatments(field="nope") == [] and ledger.treatments(run_id=r.run_id + 1) == []


def test_finished_runs_take_no_commits_and_resuming_reopens(ledger: Ledger) -> None:
    r = ledger.open_run("r")
    ledger.commit(frame_commit(r.run_id, 0))
    ledger.finish_run(r.run_id)
    with pytest.raises(InputError, match="finished"):
        ledger.commit(frame_commit(r.run_id, 1))
    assert ledger.open_run("r").resumed
    ledger.commit(frame_commit(r.run_id, 1))
    with pytest.raises(InputError, match="run_id 42"):
        ledger.finish_run(42)
    with pytest.raises(InputError, match="run_id 42"):
        ledger.last_frame(42)


def test_bad_commits_are_input_errors(ledger: Ledger) -> None:
    r = ledger.open_run("r")
    with pytest.raises(InputError, match="unknown in field"):  # claim for a plant nobody saw
        ledger.commit(frame_commit(r.run_id, 0, claims=(claim(r.run_id, 9, 0),)))
    with pytest.raises(InputError, match="JSON"):
        ledger.commit(frame_commit(r.run_id, 0, checkpoint={"x": object()}))
    with pytest.raises(InputError, match="JSON"):
        ledger.commit(frame_commit(r.run_id, 0, checkpoint={"x": math.nan}))
    with pytest.raises(InputError, match="non-empty run name"):
        ledger.open_run("")
    assert ledger.last_frame(r.run_id) is None


def test_closed_ledger_says_so(ledger_url: str) -> None:
    led = open_ledger(ledger_url)
    led.close()
    led.close()  # twice is fine
    from rowsight.core.errors import RowsightError

    with pytest.raises(RowsightError, match="closed"):
        led.open_run("r")


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: PlantRecord(1, math.nan, 0, 0.1, 0, 0, 0, 0, 0), "finite PlantRecord.x_field_m"),
        (lambda: PlantRecord(1.5, 0, 0, 0.1, 0, 0, 0, 0, 0), "integer PlantRecord.plant_id"),
        (lambda: PlantRecord(1, 0, 0, -0.1, 0, 0, 0, 0, 0), "radius_m >= 0"),
        (lambda: Treatment(1, "spray", 0, 0, 1, 0, 0, 0, 0, 1, status="done"), "status one of"),
        (lambda: Treatment(1, "", 0, 0, 1, 0, 0, 0, 0, 1), "kind"),
        (lambda: ValveEvent(0, 0, 0, 1, "toggle"), "action one of"),
        (lambda: FrameCommit(1, 0, 0, 0, 0, 0, claims=(claim(2, 1, 0),)), "run_id 1 and frame 0"),
        (lambda: FrameCommit(1, 0, 0, 0, 0, 0, claims=(claim(1, 1, 0).__class__(
            1, "spray", 0, 0, 1, 0, 0, 0, 0, 1, "sprayed"),)), "status 'planned'"),
        (lambda: FrameCommit(1, 0, 0, 0, 0, 0, events=(valve(1, 1, "open"),)), "commit's frame 0"),
        (lambda: FrameCommit(1, 0, 0, 0, 0, 0, status_updates=((1, "spray"),)), "plant_id, kind, status"),
        (lambda: FrameCommit(1, 0, 0, 0, 0, 0, plants=(claim(1, 1, 0),)), "PlantRecord"),
    ],
)
def test_records_validate_their_fields(make, match: str) -> None:
    with pytest.raises(InputError, match=match):
        make()


def test_numpy_ids_are_accepted() -> None:
    np = pytest.importorskip("numpy")
    p = PlantRecord(np.int64(3), np.float64(0.5), 0, 0.1, np.int32(1), 0, 0, 0, 0)
    assert type(p.plant_id) is int and p.plant_id == 3 and type(p.x_field_m) is float


@pytest.mark.parametrize("url", ["mysql://u@h/db", "ledger.db", "file:///tmp/ledger.db", ""])
def test_unknown_url_schemes_list_the_known_ones(url: str) -> None:
    with pytest.raises(InputError) as info:
        open_ledger(url)
    message = str(info.value)
    assert "postgresql, sqlite" in message and "sqlite:///relative/path.db" in message and "\n" not in message
