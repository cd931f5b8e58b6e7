"""``Ledger.check()`` finds inconsistencies injected behind the ledger's back (raw SQL), and never raises."""

from __future__ import annotations

import pytest

from rowsight.act.ledger import SCHEMA_VERSION, Ledger, open_ledger
from tests.act.conftest import claim, frame_commit, plant, raw_sql, spray, valve

_TREATMENT_ROW = (
    "INSERT INTO treatments (field, plant_id, kind, run_id, frame, t_s, dose_ml, nozzle, x_robot_field_m, "
    "y_robot_field_m, yaw_robot_rad, status, status_frame) VALUES "
    "('default', 1, 'spray', 1, 0, 0.0, 1.0, 0, 0.0, 0.0, 0.0, 'planned', 0)"
)

# name: (statements for both, sqlite-only first, postgres-only first, a problem line must contain)
DAMAGE = {
    "duplicate-treatment": (("DROP INDEX treatments_once", _TREATMENT_ROW), (), (),
                            "plant 1 of run 1 in field 'default' has 2 'spray' treatments"),
    "unique-index-dropped": (("DROP INDEX treatments_once",), (), (), "schema objects missing: treatments_once"),
    "treated-plant-missing": (("DELETE FROM plants WHERE plant_id = 2",), (),
                              ("ALTER TABLE treatments DROP CONSTRAINT treatments_plant_fk",),
                              "'spray' treatment of plant 2 of run 1 in field 'default': the plant is not in "
                              "the ledger"),
    "treatment-frame-missing": (("UPDATE treatments SET frame = 99 WHERE plant_id = 2",), (),
                                ("ALTER TABLE treatments DROP CONSTRAINT treatments_frame_fk",),
                                "names frame 99 of run 1, which was never committed"),
    "gap-in-contiguous-run": (("DELETE FROM frames WHERE frame = 2",), (), (),
                              "contiguous run 1: 4 frames committed between 0 and 4 (gaps)"),
    "frame-goes-back": (("INSERT INTO frames (run_id, frame, t_s, x_robot_field_m, y_robot_field_m, yaw_robot_rad, "
                         "committed_utc) VALUES (1, -5, 0.0, 0.0, 0.0, 0.0, 'x')",), (), (),
                        "run 1: frame -5 committed after frame 4 (frames must increase)"),
    "stale-checkpoint": (("UPDATE checkpoints SET frame = 3",), (), (),
                         "run 1: checkpoint of frame 3, but last committed frame is 4"),
    "event-for-unclaimed-plant": (("INSERT INTO valve_events (run_id, frame, seq, t_s, nozzle, plant_id, action) "
                                   "VALUES (1, 4, 0, 0.4, 1, 3, 'open')",), (), (),
                                  "run 1: 1 valve event(s) for plant 3, which this run never claimed"),
    "sprayed-without-open": (("UPDATE treatments SET status = 'sprayed' WHERE plant_id = 2",), (), (),
                             "run 1: plant 2 marked 'spray' 'sprayed' without a valve-open event"),
    "unknown-status": (("UPDATE treatments SET status = 'maybe' WHERE plant_id = 2",),
                       ("PRAGMA ignore_check_constraints = ON",),
                       ("ALTER TABLE treatments DROP CONSTRAINT treatments_status",),
                       "1 treatment(s) with unknown status 'maybe'"),
    "schema-version": (("UPDATE meta SET value = '7' WHERE key = 'schema_version'",), (), (),
                       f"schema version '7', expected {SCHEMA_VERSION}"),
    "table-dropped": (("DROP TABLE checkpoints",), (), (), "schema objects missing: checkpoints"),
}


def healthy(led: Ledger) -> int:
    """Run 1 (contiguous): frames 0..4, plants 1-3, plant 1 sprayed, plant 2 planned, checkpoint at 4."""
    r = led.open_run("r", contiguous=True).run_id
    led.commit(frame_commit(r, 0, plants=(plant(1), plant(2), plant(3)), claims=(claim(r, 1, 0), claim(r, 2, 0))))
    led.commit(spray(r, 1, 1))
    led.commit(frame_commit(r, 2))
    led.commit(frame_commit(r, 3))
    led.commit(frame_commit(r, 4, checkpoint={"frame": 4}))
    report = led.check()
    assert report.ok, report.problems
    return r


def test_counts_of_a_healthy_ledger(ledger_url: str) -> None:
    with open_ledger(ledger_url) as led:
        assert healthy(led) == 1
        assert led.check().counts == {"schema_version": SCHEMA_VERSION, "runs": 1, "frames": 5, "plants": 3,
                                      "treatments": 2, "planned": 1, "sprayed": 1, "failed": 0, "valve_events": 2,
                                      "run_events": 0, "open_valves": 0}


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_check_finds_injected_damage(ledger_url: str, damage: str) -> None:
    statements, sqlite_first, postgres_first, expected = DAMAGE[damage]
    with open_ledger(ledger_url) as led:
        healthy(led)
        raw_sql(ledger_url, *statements, sqlite_only=sqlite_first, postgres_only=postgres_first)
        report = led.check()
    assert not report.ok
    assert any(expected in line for line in report.problems), report.problems


def test_open_valve_is_fine_while_running_and_a_problem_once_finished(ledger_url: str) -> None:
    with open_ledger(ledger_url) as led:
        r = healthy(led)
        led.commit(frame_commit(r, 5, events=(valve(5, 2, "open", nozzle=1),)))
        report = led.check()
        assert report.ok and report.counts["open_valves"] == 1
        led.finish_run(r)
        problems = led.check().problems
    assert "finished run 1: nozzle 1 opened for plant 2 in frame 5 never closed" in problems
    assert "finished run 1 ('r') left 1 treatment(s) 'planned' (sprayed or not?)" in problems


def test_double_open_and_mismatched_close_are_reported(ledger_url: str) -> None:
    with open_ledger(ledger_url) as led:
        r = healthy(led)
        led.commit(frame_commit(r, 5, events=(valve(5, 2, "open"), valve(5, 1, "open"), valve(5, 2, "close"))))
        problems = led.check().problems
    assert any("opened for plant 1 in frame 5 while still open for plant 2" in p for p in problems), problems
    assert any("closed for plant 2 in frame 5 but was open for plant 1" in p for p in problems), problems
