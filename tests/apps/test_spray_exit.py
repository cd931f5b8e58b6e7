"""Every exit path of the spray app leaves every valve closed (a fake relay board records the relays)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rowsight.act.ledger.sql import SqlLedger
from rowsight.apps.spray import SprayFrame, run_spray
from tests.apps.conftest import FakeRelayBoard


class Boom(Exception):
    """Stands for anything escaping mid-run (a bug in a sink, a ledger error)."""


def _spray(det_seq: Path, tmp_path: Path, board: FakeRelayBoard, **kw: object) -> None:
    run_spray(det_seq, f"sqlite:///{tmp_path / 'l.db'}", tmp_path / "out", driver=board,
              odometry=det_seq / "odometry.csv", **kw)  # type: ignore[arg-type]


def _while_open(board: FakeRelayBoard, exc: BaseException) -> object:
    def hook(*_: object) -> None:
        if board.open_valves:
            raise exc

    return hook


@pytest.mark.parametrize("path", ["sink", "ctrl-c in a callback", "ledger write error", "tracker crash"])
def test_anything_escaping_mid_pulse_closes_every_valve(det_seq, tmp_path, monkeypatch, path):
    board = FakeRelayBoard()
    kw: dict[str, object] = {}
    expected: type[BaseException] = Boom
    if path == "sink":
        kw["on_frame"] = _while_open(board, Boom("sink failed"))
    elif path == "ctrl-c in a callback":
        kw["after_commit"] = _while_open(board, KeyboardInterrupt())
        expected = KeyboardInterrupt
    elif path == "ledger write error":  # e.g. a full disk, on the first commit while a valve is open
        real = SqlLedger.commit

        def commit(self: SqlLedger, c: object) -> object:
            if board.open_valves:
                raise OSError(28, "No space left on device")
            return real(self, c)  # type: ignore[arg-type]

        monkeypatch.setattr(SqlLedger, "commit", commit)
        expected = OSError
    else:
        from rowsight.track.fieldmap.tracker import FieldMapTracker

        real_update = FieldMapTracker.update

        def update(self: FieldMapTracker, *a: object, **k: object) -> object:
            if board.open_valves:
                raise Boom("tracker failed")
            return real_update(self, *a, **k)  # type: ignore[arg-type]

        monkeypatch.setattr(FieldMapTracker, "update", update)
    with pytest.raises(expected):
        _spray(det_seq, tmp_path, board, **kw)
    assert board.ever_open, "the run must have opened a valve before the failure"
    assert board.open_valves == []
    assert board.closed


def test_a_finished_run_closes_every_valve_and_the_driver(det_seq, tmp_path):
    board = FakeRelayBoard()
    seen: list[SprayFrame] = []
    _spray(det_seq, tmp_path, board, on_frame=seen.append)
    assert board.ever_open and board.open_valves == [] and board.closed
    assert any(sf.open_nozzles for sf in seen)


def test_a_ledger_that_cannot_be_opened_still_releases_the_driver(det_seq, tmp_path):
    from rowsight.core.errors import RowsightError

    bad = tmp_path / "l.db"
    bad.write_bytes(b"not a database" * 100)
    board = FakeRelayBoard()
    with pytest.raises(RowsightError):
        _spray(det_seq, tmp_path, board)
    assert board.closed and not board.ever_open
