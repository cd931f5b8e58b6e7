"""The claim lifecycle (act/claims.py): open/resume with a versioned checkpoint, claim, result, crashed claims."""

from __future__ import annotations

from pathlib import Path

import pytest

from rowsight.act.claims import ClaimRun
from rowsight.act.ledger import PlantRecord, open_ledger
from rowsight.core.errors import InputError


def _run(db: Path, state: dict, version: int = 1, name: str = "r") -> ClaimRun:
    ledger = open_ledger(f"sqlite:///{db}")
    return ClaimRun(ledger, name, "f", "fertilize", checkpoint=lambda: {"version": version, **state},
                    version=version, clock=lambda: 1.0)


def _rec(pid: int, x: float = 0.0) -> PlantRecord:
    return PlantRecord(pid, x, 0.0, 0.05, 0, 0, 0, 0.0, 0.0)


def test_claim_result_and_a_crashed_claim_settled_once(tmp_path: Path):
    db = tmp_path / "l.db"
    a = _run(db, {"n": 1})
    assert a.open({"app": "t"}).resumed is False
    assert a.claim(_rec(1, 0.0), 2.0) and a.claim(_rec(2, 1.0), 2.0)
    a.result(1, True, True, [(1.0, "open"), (2.0, "close")])
    assert a.statuses() == {1: "sprayed", 2: "planned"}
    assert not a.claim(_rec(1, 0.0)), "the same plant is never claimed twice"
    a.ledger.close()
    b = _run(db, {"n": 2})
    opened = b.open({"app": "t"})
    assert opened.resumed and opened.checkpoint == {"version": 1, "n": 1}
    assert b.settle_crashed() == (2,)
    assert b.statuses() == {1: "sprayed", 2: "failed"}
    assert b.settle_crashed() == ()
    b.finish()
    assert b.ledger.check().ok


def test_another_run_cannot_claim_a_plant_at_the_same_field_position(tmp_path: Path):
    db = tmp_path / "l.db"
    a = _run(db, {}, name="first")
    a.open({"app": "t"})
    assert a.claim(_rec(1, 3.0))
    b = _run(db, {}, name="second")
    b.ledger = a.ledger
    b.open({"app": "t"})
    assert not b.claim(_rec(1, 3.02)), "a plant within the radius + tolerance is the same plant"
    assert b.claim(_rec(2, 4.0))


@pytest.mark.parametrize("stored", [2, None])
def test_a_checkpoint_of_another_version_is_refused(tmp_path: Path, stored):
    db = tmp_path / "l.db"
    a = _run(db, {}, version=stored if stored is not None else 1)
    a._checkpoint = (lambda: {"version": stored}) if stored is not None else (lambda: {"other": 1})
    a.open({"app": "t"})
    a.commit()
    a.ledger.close()
    with pytest.raises(InputError, match="checkpoint of version 1"):
        _run(db, {}, version=1).open({"app": "t"})
