"""Atomic writes: a failed write names the user's file, leaves no temporary file and keeps the old content."""

from __future__ import annotations

import errno
import os

import pytest

from rowsight.core.errors import InputError, RowsightError
from rowsight.core.files import write_text_atomic


def test_writes_and_replaces(tmp_path):
    p = write_text_atomic(tmp_path / "sub" / "a.txt", "one\n")
    assert p.read_text() == "one\n"
    write_text_atomic(p, "two\n")
    assert p.read_text() == "two\n" and sorted(x.name for x in p.parent.iterdir()) == ["a.txt"]


def test_a_full_disk_names_the_file_keeps_the_old_content_and_leaves_no_tmp(tmp_path, monkeypatch):
    p = tmp_path / "tracks.txt"
    p.write_text("old\n")

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(RowsightError) as exc:
        write_text_atomic(p, "new\n", "the tracks")
    msg = str(exc.value)
    assert msg.startswith(f"{p}: cannot write the tracks (No space left on device)") and "\n" not in msg
    assert ".tmp" not in msg
    assert p.read_text() == "old\n" and sorted(x.name for x in tmp_path.iterdir()) == ["tracks.txt"]


def test_a_directory_or_a_file_as_folder_is_one_line(tmp_path):
    with pytest.raises(InputError, match="a directory"):
        write_text_atomic(tmp_path, "x")
    (tmp_path / "f").write_text("")
    with pytest.raises(RowsightError, match=r"f/out\.json: cannot write"):
        write_text_atomic(tmp_path / "f" / "out.json", "x")


@pytest.mark.parametrize("writer", ["mot", "json", "events"])
def test_every_app_writer_goes_through_it(tmp_path, monkeypatch, writer):
    import numpy as np

    from rowsight.act.ledger import ValveEvent
    from rowsight.apps.common import write_json
    from rowsight.apps.spray import _write_events_csv
    from rowsight.io.mot import MotRecords, write_mot

    monkeypatch.setattr(os, "fsync", lambda fd: (_ for _ in ()).throw(OSError(errno.ENOSPC, "No space left")))
    p = tmp_path / "out"
    with pytest.raises(RowsightError, match=r"out: cannot write"):
        if writer == "mot":
            write_mot(p, MotRecords(np.array([1]), np.array([1]), np.array([[0.0, 0, 5, 5]]), np.ones(1)),
                      kind="tracks")
        elif writer == "json":
            write_json(p, {"a": 1})
        else:
            _write_events_csv(p, [ValveEvent(0.0, 1, 0, 1, "open")])
    assert list(tmp_path.iterdir()) == []
