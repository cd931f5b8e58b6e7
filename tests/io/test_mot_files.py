"""MOTChallenge files: seqinfo.ini, gt/det/tracker text files."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.io.mot import (
    MotRecords,
    SeqInfo,
    format_mot_rows,
    read_mot,
    read_seqinfo,
    write_mot,
    write_seqinfo,
)
from tests.conftest import shared_data


def records(n: int = 6, *, seed: int = 0) -> MotRecords:
    rng = np.random.default_rng(seed)
    frame = np.repeat(np.arange(1, n // 2 + 1), 2)
    ids = np.tile([1, 2], n // 2)
    xy = rng.uniform(0, 500, (n, 2)).round(2)
    wh = rng.uniform(5, 80, (n, 2)).round(2)
    return MotRecords(
        frame=frame,
        ids=ids,
        xyxy=np.column_stack([xy, xy + wh]),
        scores=rng.uniform(0.1, 1.0, n).round(4),
        classes=np.ones(n, dtype=np.int64),
        visibility=rng.uniform(0, 1, n).round(2),
    )


def test_tracks_round_trip(tmp_path: Path) -> None:
    rec = records()
    write_mot(tmp_path / "out" / "seq.txt", rec, "tracks")
    back = read_mot(tmp_path / "out" / "seq.txt")
    np.testing.assert_array_equal(back.frame, rec.frame)
    np.testing.assert_array_equal(back.ids, rec.ids)
    np.testing.assert_allclose(back.xyxy, rec.xyxy, atol=0.011)
    np.testing.assert_allclose(back.scores, rec.scores, atol=1e-4)
    assert (back.classes == -1).all()  # tracker files use -1 there
    np.testing.assert_allclose(back.visibility, rec.visibility, atol=1e-3)  # the visible fraction, 9th column


def test_tracks_without_visibility_write_minus_one(tmp_path: Path) -> None:
    r = records()
    rec = MotRecords(r.frame, r.ids, r.xyxy, r.scores)
    write_mot(tmp_path / "t.txt", rec, "tracks")
    assert all(line.endswith(",-1,-1,-1") for line in (tmp_path / "t.txt").read_text().splitlines())
    assert (read_mot(tmp_path / "t.txt").visibility == -1).all()


def test_gt_round_trip_keeps_flag_class_and_visibility(tmp_path: Path) -> None:
    rec = records()
    flags, classes = np.array([1, 0, 1, 1, 0, 1.0]), np.array([1, 2, 1, 1, 7, 1])
    rec = MotRecords(rec.frame, rec.ids, rec.xyxy, flags, classes, rec.visibility)
    write_mot(tmp_path / "gt.txt", rec, "gt")
    back = read_mot(tmp_path / "gt.txt")
    np.testing.assert_array_equal(back.ids, rec.ids)
    np.testing.assert_allclose(back.xyxy, rec.xyxy, atol=0.011)
    np.testing.assert_array_equal(back.scores, rec.scores)  # the "consider" flag survives (0 rows stay 0)
    np.testing.assert_array_equal(back.classes, rec.classes)
    np.testing.assert_allclose(back.visibility, rec.visibility, atol=1e-3)


def test_det_round_trip_writes_id_minus_one(tmp_path: Path) -> None:
    rec = records()
    write_mot(tmp_path / "det.txt", rec, "det")
    back = read_mot(tmp_path / "det.txt")
    assert (back.ids == -1).all() and len(back) == len(rec)  # id -1 rows are never "duplicates"
    np.testing.assert_allclose(back.xyxy, rec.xyxy, atol=0.011)
    np.testing.assert_allclose(back.scores, rec.scores, atol=1e-4)


def test_rows_are_written_sorted_by_frame_then_id(tmp_path: Path) -> None:
    rec = records().select(np.array([5, 4, 3, 2, 1, 0]))
    lines = format_mot_rows(rec).splitlines()
    keys = [tuple(int(v) for v in line.split(",")[:2]) for line in lines]
    assert keys == sorted(keys)


def test_unknown_kind_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="'tracks', 'det', 'gt'"):
        write_mot(tmp_path / "x.txt", records(), "groundtruth")
    assert not (tmp_path / "x.txt").exists()


def test_empty_and_comment_only_files_read_as_no_rows(tmp_path: Path) -> None:
    (tmp_path / "a.txt").write_text("\n# nothing\n")
    assert len(read_mot(tmp_path / "a.txt")) == 0
    assert format_mot_rows(MotRecords.empty()) == ""


def test_whitespace_separated_rows_are_accepted(tmp_path: Path) -> None:
    (tmp_path / "a.txt").write_text("1 3 10 20 30 40 1 1 1\n2\t3\t11\t21\t30\t40\n")
    rec = read_mot(tmp_path / "a.txt")
    assert rec.frame.tolist() == [1, 2] and rec.ids.tolist() == [3, 3]
    np.testing.assert_allclose(rec.xyxy[0], [10, 20, 40, 60])
    assert rec.scores[1] == -1  # absent columns read as -1


def test_duplicate_frame_id_rows_warn_and_keep_the_first(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    (tmp_path / "gt.txt").write_text(
        "40,14,10,10,5,5,1,1,1\n41,14,11,11,5,5,1,1,1\n41,15,50,50,5,5,1,1,1\n41,14,99,99,5,5,1,1,1\n"
    )
    with caplog.at_level(logging.WARNING):
        rec = read_mot(tmp_path / "gt.txt")
    assert len(rec) == 3
    kept = rec.xyxy[(rec.frame == 41) & (rec.ids == 14)]
    np.testing.assert_allclose(kept, [[11, 11, 16, 16]])
    msgs = [r.getMessage() for r in caplog.records]
    assert any("1 repeated (frame, id) row(s)" in m and "frame 41 id 14" in m for m in msgs)
    assert len(read_mot(tmp_path / "gt.txt", drop_duplicates=False)) == 4


@pytest.mark.parametrize(
    ("line", "fragment"),
    [
        ("1,2,3,4,5", "at least 6 comma-separated values"),
        ("1,2,3,4,five,6", "a number in column 5 (width), got 'five'"),
        ("1,,3,4,5,6", "a number in column 2 (id), got ''"),
        ("1,2,3,4,5,6,high", "a number in column 7 (score)"),
        ("0,2,3,4,5,6", "1-based integer frame numbers, got 0"),
        ("-3,2,3,4,5,6", "1-based integer frame numbers, got -3"),
        ("2.5,2,3,4,5,6", "1-based integer frame numbers, got 2.5"),
        ("1,2.5,3,4,5,6", "an integer id, got 2.5"),
        ("1,2,3,4,-5,6", "non-negative width and height"),
        ("1,2,nan,4,5,6", "a finite number in column 3 (left)"),
    ],
)
def test_bad_rows_are_input_errors_naming_file_and_line(tmp_path: Path, line: str, fragment: str) -> None:
    p = tmp_path / "det.txt"
    p.write_text(f"1,-1,0,0,1,1,0.9,-1,-1,-1\n\n{line}\n")
    with pytest.raises(InputError) as exc:
        read_mot(p)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"{p}:3: ") and fragment in msg


def test_missing_mot_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="a readable MOTChallenge text file"):
        read_mot(tmp_path / "none.txt")


def test_seqinfo_round_trip_and_defaults(tmp_path: Path) -> None:
    info = SeqInfo("B&F1", 540, 810, 1080, 15.0, "img1", ".png")
    write_seqinfo(tmp_path, info)
    assert read_seqinfo(tmp_path) == info
    assert read_seqinfo(tmp_path / "seqinfo.ini") == info
    text = "[Sequence]\nseqlength = 3\nIMWIDTH=64\nimHeight=48\nimExt=PNG\nimDir=\n"
    (tmp_path / "seqinfo.ini").write_text(text)
    got = read_seqinfo(tmp_path)
    assert got == SeqInfo(tmp_path.name, 3, 64, 48, 30.0, "img1", ".PNG")


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("[Sequence]\nimWidth=64\nimHeight=48\n", "key 'seqLength' in [Sequence], got none"),
        ("[Sequence]\nseqLength=3\nimHeight=48\n", "key 'imWidth' in [Sequence], got none"),
        ("[Sequence]\nseqLength=3\nimWidth=64\nimHeight=tall\n", "key 'imHeight' as int, got 'tall'"),
        ("[Sequence]\nseqLength=3\nimWidth=-64\nimHeight=48\n", "key 'imWidth' > 0, got '-64'"),
        ("[Sequence]\nseqLength=3\nimWidth=64\nimHeight=48\nframeRate=0\n", "key 'frameRate' > 0"),
        ("[Info]\nseqLength=3\n", "a [Sequence] section, got sections ['Info']"),
        ("seqLength=3\n", "text before any [section] header (line 1)"),
        ("[Sequence]\nseqLength\n", "an unparsable line 2: 'seqLength'"),
        ("[Sequence]\nimWidth=1\nimWidth=2\n", "key 'imWidth' twice in [Sequence] (line 3)"),
    ],
)
def test_bad_seqinfo_names_file_and_key(tmp_path: Path, text: str, fragment: str) -> None:
    p = tmp_path / "seqinfo.ini"
    p.write_text(text)
    with pytest.raises(InputError) as exc:
        read_seqinfo(p)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{p}: expected ") and fragment in msg


def test_missing_seqinfo(tmp_path: Path) -> None:
    with pytest.raises(InputError) as exc:
        read_seqinfo(tmp_path)
    expected = "expected a MOTChallenge seqinfo.ini file, got no such file"
    assert str(exc.value) == f"{tmp_path / 'seqinfo.ini'}: {expected}"


@pytest.mark.data
def test_lettucemot_bf1_ground_truth(caplog: pytest.LogCaptureFixture) -> None:
    path = shared_data("lettucemot", "BF1", "gt.txt")
    with caplog.at_level(logging.WARNING):
        rec = read_mot(path)
    assert len(rec) == 4548 - 1  # plant 14 is listed twice at frame 41
    assert len(np.unique(rec.ids)) == 53
    assert rec.frame.min() == 1 and rec.max_frame() == 540
    assert ((rec.frame == 41) & (rec.ids == 14)).sum() == 1
    assert any("frame 41 id 14" in r.getMessage() for r in caplog.records if r.levelno == logging.WARNING)
