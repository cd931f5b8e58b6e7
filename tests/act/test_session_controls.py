"""The spray run obeys the console's controls in the ledger: after ``stop`` no valve opens (an open one is
closed, committed) until ``start``; plants passing meanwhile are reported untreated; a driver fault is an
alarm the console shows."""

from __future__ import annotations

from pathlib import Path

import pytest

from rowsight.act.ledger import open_ledger
from rowsight.apps.spray import run_spray
from tests.apps.conftest import detections_only, sim_seq  # noqa: F401  (fixture)


@pytest.fixture(scope="module")
def bare(sim_seq: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:  # noqa: F811
    return detections_only(sim_seq, tmp_path_factory.mktemp("controls") / "bare")


def _spray(bare: Path, url: str, out: Path, controls: dict[int, tuple[str, bool]] | None = None, **kw):
    """Spray *bare*; after frame *f* of *controls* the "console" records ``(name, for this run only)``."""
    def console(sf: object) -> None:
        name, own = (controls or {}).get(sf.frame, (None, False))  # type: ignore[attr-defined]
        if name is not None:
            with open_ledger(url) as other:  # another connection, as the console's
                run_id = other.runs("default")[-1].run_id if own else None
                other.record_event("control", name, run_id=run_id, detail="test console")

    return run_spray(bare, url, out, run_name="r", odometry=bare / "odometry.csv", on_frame=console, **kw)


def _opens(url: str) -> tuple[list[tuple[int, int]], list[tuple[int, int, str]], bool]:
    with open_ledger(url, read_only=True) as led:
        run = led.runs()[-1].run_id
        ev = led.valve_events(run)
        sprayed = sorted(t.plant_id for t in led.treatments(run_id=run) if t.status == "sprayed")
        return ([(e.frame, e.plant_id) for e in ev if e.action == "open"],
                [(e.frame, e.nozzle, e.action) for e in ev], led.check().ok), sprayed  # type: ignore[return-value]


@pytest.fixture(scope="module")
def reference(bare: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[list[tuple[int, int]], list[int]]:
    tmp = tmp_path_factory.mktemp("ref")
    url = f"sqlite:///{tmp / 'ref.db'}"
    res = _spray(bare, url, tmp / "out")
    (opens, _, ok), sprayed = _opens(url)
    assert ok and res.untreated_while_stopped == []
    assert [f for f, _ in opens][:2] == [25, 27] and len(opens) >= 4  # valves open near frames 25, 27, 50, 52
    return opens, sprayed


@pytest.mark.parametrize("own", [False, True], ids=["field-wide", "this-run"])
def test_after_stop_no_valve_opens_until_start(bare, tmp_path, reference, own: bool) -> None:
    url = f"sqlite:///{tmp_path / 'l.db'}"
    res = _spray(bare, url, tmp_path / "out", {20: ("stop", own), 45: ("start", own)})
    (opens, _, ok), sprayed = _opens(url)
    assert ok
    assert opens and all(not 21 <= f <= 45 for f, _ in opens)
    ref_opens, _ = reference
    skipped = sorted({p for f, p in ref_opens if 21 <= f <= 45})
    assert skipped and not set(skipped) & set(sprayed)
    assert set(skipped) <= set(res.untreated_while_stopped)  # reported, not silent
    assert not set(res.untreated_while_stopped) & set(sprayed)
    assert "left untreated while the console had spraying stopped" in res.summary()
    assert [p for f, p in ref_opens if f > 45] == [p for f, p in opens if f > 45]  # sprays again after start


def test_a_stop_while_a_valve_is_open_closes_it_at_once(bare, tmp_path) -> None:
    url = f"sqlite:///{tmp_path / 'l.db'}"
    _spray(bare, url, tmp_path / "out", {25: ("stop", False)})
    (opens, events, ok), _ = _opens(url)
    assert ok  # every valve closed, every claim settled
    assert [f for f, _ in opens] == [25]
    closes = [(f, n) for f, n, a in events if a == "close"]
    assert closes and closes[0][0] == 26  # the next frame, committed with it


def test_a_stop_for_another_run_or_field_changes_nothing(bare, tmp_path, reference) -> None:
    url = f"sqlite:///{tmp_path / 'l.db'}"
    with open_ledger(url) as led:
        other = led.open_run("other").run_id
        led.record_event("control", "stop", run_id=other)
        led.record_event("control", "stop", field="elsewhere")
    _spray(bare, url, tmp_path / "out")
    (opens, _, ok), _ = _opens(url)
    assert ok and opens == reference[0]


def test_a_run_starting_in_a_stopped_field_sprays_nothing_and_says_so(bare, tmp_path) -> None:
    url = f"sqlite:///{tmp_path / 'l.db'}"
    with open_ledger(url) as led:
        led.record_event("control", "stop")
    res = _spray(bare, url, tmp_path / "out")
    (opens, _, ok), _ = _opens(url)
    assert ok and opens == [] and res.claimed == 0
    assert len(res.untreated_while_stopped) >= 4


def test_a_driver_fault_records_an_alarm(bare, tmp_path) -> None:
    url = f"sqlite:///{tmp_path / 'l.db'}"
    res = _spray(bare, url, tmp_path / "out", driver_options={"fail_at": (0,)})
    assert res.faults
    with open_ledger(url, read_only=True) as led:
        alarms = led.events(kind="alarm")
        run = led.runs()[-1].run_id
    assert [(e.name, e.run_id) for e in alarms] == [("driver_fault", run)]
    assert alarms[0].detail


def test_a_finished_weeding_patch_records_patch_done_a_safe_stop_does_not(tmp_path) -> None:
    from rowsight.act.weeding import PATCH_DONE, GantryConfig, SimulatedGantry, WeedingCycle, plan_picks
    from tests.act.test_weeding_builders import FakeWrist, fake_capture, free_weeds_layout

    plants = free_weeds_layout(3)
    plan = plan_picks(plants)
    with open_ledger(f"sqlite:///{tmp_path / 'l.db'}") as led:
        def cycle(drv: SimulatedGantry) -> WeedingCycle:
            return WeedingCycle(led, "r", "patch-1", plan, drv, FakeWrist(), fake_capture, GantryConfig(),
                                plants=plants)

        res = cycle(SimulatedGantry(fail_at=(20,))).run()
        assert res.stopped and led.events(kind="alarm") == []
        assert cycle(SimulatedGantry(start_xyz=res.path[-1, 1:4])).run().message == PATCH_DONE
        done = led.events(kind="alarm")
        assert [(e.name, e.field, e.run_id, e.detail) for e in done] == [("patch_done", "patch-1", 1, PATCH_DONE)]
        assert led.check().ok
