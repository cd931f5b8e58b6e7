"""Run events (controls and alarms) in the ledger, over both backends; the 2 → 3 migration."""

from __future__ import annotations

import pytest

from rowsight.act.ledger import SCHEMA_VERSION, ControlWatch, open_ledger, spraying_stopped
from rowsight.act.ledger.events import RunEvent
from rowsight.cli.main import main
from rowsight.core.errors import InputError
from tests.act.conftest import raw_sql


def test_events_are_recorded_in_order_and_filtered(ledger_url: str) -> None:
    with open_ledger(ledger_url) as led:
        a = led.open_run("a", field="north").run_id
        b = led.open_run("b", field="north").run_id
        c = led.open_run("c", field="south").run_id
        led.record_event("control", "stop", field="north", detail="operator")
        led.record_event("alarm", "driver_fault", field="north", run_id=b, detail="relay 3 stuck")
        led.record_event("control", "start", field="south")
        led.record_event("alarm", "row_lost", field="south", run_id=c)
        got = led.events()
        assert [(e.event_id, e.kind, e.name, e.run_id) for e in got] == [
            (1, "control", "stop", None), (2, "alarm", "driver_fault", b), (3, "control", "start", None),
            (4, "alarm", "row_lost", c)]
        assert got[1].detail == "relay 3 stuck" and got[0].t_utc.endswith("+00:00")
        assert [e.event_id for e in led.events(field="north")] == [1, 2]
        assert [e.event_id for e in led.events(run_id=a)] == [1]  # its field's field-wide events, not b's own
        assert [e.event_id for e in led.events(run_id=c)] == [3, 4]
        assert [e.event_id for e in led.events(since_id=2)] == [3, 4]
        assert [e.event_id for e in led.events(kind="alarm")] == [2, 4]
        report = led.check()
        assert report.ok, report.problems
        assert report.counts["run_events"] == 4


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"kind": "note", "name": "stop"}, "event kind"),
    ({"kind": "control", "name": "row_lost"}, "control event, one of stop, start, cart_moved"),
    ({"kind": "alarm", "name": "stop"}, "alarm event"),
    ({"kind": "control", "name": "stop", "detail": "x" * 1001}, "at most 1000"),
    ({"kind": "control", "name": "stop", "detail": "a\x00b"}, "printable"),
    ({"kind": "control", "name": "stop", "field": ""}, "field name"),
    ({"kind": "control", "name": "stop", "run_id": 99}, "run of field 'default'"),
    ({"kind": "control", "name": "stop", "run_id": 1, "field": "other"}, "run of field 'other'"),
])
def test_bad_events_are_refused_and_leave_nothing(ledger_url: str, kwargs: dict, match: str) -> None:
    with open_ledger(ledger_url) as led:
        led.open_run("a")
        rest = {k: v for k, v in kwargs.items() if k not in ("kind", "name")}
        with pytest.raises(InputError, match=match):
            led.record_event(kwargs["kind"], kwargs["name"], **rest)
        assert led.events() == []


def _ev(i: int, name: str, run_id: int | None = None, kind: str = "control") -> RunEvent:
    return RunEvent(i, "f", kind, name, run_id, "t", "")


@pytest.mark.parametrize(("events", "run_id", "before", "stopped"), [
    ([], 1, False, False),
    ([], 1, True, True),
    ([_ev(1, "stop")], 1, False, True),
    ([_ev(1, "stop"), _ev(2, "start")], 1, False, False),
    ([_ev(1, "stop"), _ev(2, "cart_moved")], 1, False, True),
    ([_ev(1, "stop", run_id=2)], 1, False, False),  # another run's own stop
    ([_ev(1, "stop"), _ev(2, "start", run_id=1)], 1, False, False),
    ([_ev(1, "driver_fault", kind="alarm")], 1, False, False),
])
def test_the_last_stop_or_start_that_applies_decides(events, run_id, before, stopped) -> None:
    assert spraying_stopped(events, run_id, stopped=before) is stopped


def test_a_schema_2_ledger_is_migrated_to_3(ledger_url: str, capsys) -> None:
    with open_ledger(ledger_url) as led:
        led.open_run("a")
    raw_sql(ledger_url, "DROP TABLE run_events", "UPDATE meta SET value = '2' WHERE key = 'schema_version'")
    with pytest.raises(InputError, match="ledger migrate"):
        open_ledger(ledger_url, read_only=True)
    with pytest.raises(SystemExit) as done:  # typer's standalone mode exits 0
        main(["ledger", "migrate", "--ledger", ledger_url])
    assert done.value.code in (0, None)
    assert f"migrated schema version 2 → {SCHEMA_VERSION}: ok" in capsys.readouterr().out
    with open_ledger(ledger_url) as led:
        assert led.check().ok
        assert led.record_event("control", "stop").event_id == 1
        assert [r.name for r in led.runs()] == ["a"]


def test_check_reports_an_unknown_event_name(ledger_url: str) -> None:
    with open_ledger(ledger_url) as led:
        led.record_event("alarm", "row_lost")
        raw_sql(ledger_url, "UPDATE run_events SET name = 'gremlins'")
        report = led.check()
        assert not report.ok and "run event 1: unknown alarm 'gremlins'" in report.problems


def test_control_watch_follows_the_controls_that_apply(ledger_url: str) -> None:
    with open_ledger(ledger_url) as led:
        a = led.open_run("a", field="north").run_id
        b = led.open_run("b", field="north").run_id
        watch_a, watch_field = ControlWatch(led, "north", a), ControlWatch(led, "north")
        steps = [  # (control, its run, watch_a stopped, field-wide watch stopped)
            (("stop", b), False, False),        # another run's stop
            (("stop", None), True, True),       # field-wide
            (("start", a), False, True),        # this run only
            (("stop", a), True, True),
            (("start", None), False, False),
        ]
        before = False
        for (name, run_id), a_stopped, field_stopped in steps:
            led.record_event("control", name, field="north", run_id=run_id)
            led.record_event("alarm", "row_lost", field="north")  # alarms never change the state
            assert watch_a.poll() == (a_stopped != before)  # True exactly when this run's state changed
            watch_field.poll()
            assert (watch_a.stopped, watch_field.stopped) == (a_stopped, field_stopped), (name, run_id)
            assert not watch_a.poll()  # nothing new: no change
            before = a_stopped
        assert watch_a.last_id == led.events(kind="control")[-1].event_id
