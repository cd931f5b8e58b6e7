"""Hostile inputs to the spray app get one line naming the file (and no valve moves)."""

from __future__ import annotations

import pytest

from rowsight.apps.spray import run_spray
from rowsight.core.errors import InputError
from tests.apps.conftest import FakeRelayBoard, detections_only


def test_odometry_time_going_backwards_names_the_file(sim_seq, tmp_path):
    bare = detections_only(sim_seq, tmp_path / "bare")
    lines = (bare / "odometry.csv").read_text().splitlines()
    header, rows = lines[0], lines[1:]
    cols = header.split(",")
    k = cols.index("t_s")
    cells = rows[10].split(",")
    cells[k] = "0.0"  # frame 11 stamped at t = 0
    rows[10] = ",".join(cells)
    (bare / "odometry.csv").write_text("\n".join([header, *rows]) + "\n")
    board = FakeRelayBoard()
    with pytest.raises(InputError, match=r"odometry\.csv") as err:
        run_spray(bare, f"sqlite:///{tmp_path / 'l.db'}", tmp_path / "o", odometry=bare / "odometry.csv",
                  driver=board)
    assert "\n" not in str(err.value)
    assert not board.ever_open  # refused before any valve moved
