"""MOT metrics: HOTA/CLEAR/Identity on MotRecords, bad input, backends, agreement with TrackEval's own route.

The parity of every score with TrackEval on more sequences is in ``test_mot_parity.py``.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import numpy as np
import pytest

from rowsight.core.errors import InputError, RowsightError
from rowsight.eval.mot import COMBINED, MotMetrics, evaluate_mot, evaluate_mot_paths
from rowsight.io.mot import MotRecords, SeqInfo, format_mot_rows, read_mot, write_mot, write_seqinfo
from tests.conftest import shared_data
from tests.eval.test_mot_parity import needs_trackeval
from tests.eval.test_spray_once import (
    ALL,
    HANDOVER_GT,
    HANDOVER_TR,
    REENTRY_GT,
    REENTRY_TR,
    SWITCH,
    TWO,
    plant,
    records,
)

PERFECT = plant(11, 100, ALL) + plant(12, 300, ALL)

# name: (gt rows, track rows, expected values); scores are percent.
CASES = {
    "perfect": (TWO, PERFECT, dict(hota=100, idf1=100, mota=100, idsw=0, frag=0, duplicates=0,
                                   sprayed_once=2)),
    "id switch halfway": (TWO, SWITCH, dict(idsw=1, mota=97.5, idf1=75, duplicates=1, sprayed_multiple=1,
                                            num_tracker_ids=3)),
    "re-entry with a new id": (REENTRY_GT, REENTRY_TR, dict(idsw=1, duplicates=1, sprayed_multiple=1)),
    "one id over two plants": (HANDOVER_GT, HANDOVER_TR, dict(idsw=0, idf1=50, mota=100, merged_ids=1,
                                                              duplicates=0, num_tracker_ids=1, sprayed_once=1,
                                                              missed=1, lost_to_merged_ids=1)),
    "empty tracks": (TWO, [], dict(hota=0, deta=0, assa=0, mota=0, idf1=0, idsw=0, missed=2,
                                   num_tracker_ids=0)),
}


def value(m: MotMetrics, key: str) -> float:
    return getattr(m, key) if hasattr(m, key) else getattr(m.spray, key)


@pytest.mark.parametrize("name", list(CASES))
def test_metrics_table(name: str) -> None:
    gt_rows, tr_rows, expected = CASES[name]
    m = evaluate_mot(records(gt_rows), records(tr_rows), name=name)
    assert {k: value(m, k) for k in expected} == pytest.approx(expected)
    assert m.num_gt_ids == 2 and m.num_frames == 20


def test_reentry_lowers_association_not_detection() -> None:
    m = evaluate_mot(records(REENTRY_GT), records(REENTRY_TR))
    assert m.deta == pytest.approx(100)
    assert m.assa < 100 and m.hota < 100
    assert m.spray.ids_per_plant[1] == [11, 21]


def test_as_dict_is_flat_scores_with_nested_spray() -> None:
    d = evaluate_mot(records(TWO), records(PERFECT)).as_dict()
    assert {"hota", "deta", "assa", "assre", "asspr", "loca", "mota", "motp", "idf1", "idp", "idr", "idsw",
            "frag", "num_gt_ids", "num_tracker_ids", "num_frames"} <= d.keys()
    assert d["spray"]["plants"] == 2 and isinstance(d["idsw"], int)


# ---- bad input: warn and carry on ------------------------------------------------------------------------

def with_rows(rows: list[tuple[float, ...]], *extra: tuple[float, ...]) -> MotRecords:
    return records([*rows, *extra])


@pytest.mark.parametrize(
    ("gt", "tracks", "warning"),
    [
        (with_rows(TWO, (5, 1, 130, 85)), records(SWITCH), "repeated (frame, id)"),  # plant 1 twice, frame 5
        (records(TWO), with_rows(SWITCH, (7, 12, 330, 115)), "repeated (frame, id)"),
        (records(TWO), with_rows(SWITCH, (25, 12, 300, 385), (40, 99, 10, 10)), "past the last frame (20)"),
        (records(TWO), with_rows(SWITCH, (3, -1, 500, 500)), "negative id"),
    ],
    ids=["repeated gt row", "repeated tracker row", "tracker frames past the end", "detection row in tracks"],
)
def test_bad_rows_warn_and_leave_result_unchanged(gt, tracks, warning, caplog) -> None:
    clean = evaluate_mot(records(TWO), records(SWITCH))
    with caplog.at_level(logging.WARNING, logger="rowsight.eval.mot"):
        m = evaluate_mot(gt, tracks)
    assert warning in caplog.text
    assert m == clean


def test_duplicate_gt_row_in_file_is_warned_by_reader(tmp_path, caplog) -> None:
    gt = with_rows(TWO, (5, 1, 130, 85))
    write_mot(tmp_path / "gt.txt", gt, kind="gt")
    with caplog.at_level(logging.WARNING):
        m = evaluate_mot(read_mot(tmp_path / "gt.txt"), records(SWITCH))
    assert "repeated (frame, id)" in caplog.text
    assert m == evaluate_mot(records(TWO), records(SWITCH))


def test_empty_tracker_file_gives_zeros(tmp_path) -> None:
    (tmp_path / "empty.txt").write_text("")
    m = evaluate_mot(records(TWO), read_mot(tmp_path / "empty.txt"))
    assert (m.hota, m.mota, m.idf1, m.num_tracker_ids) == (0, 0, 0, 0)
    assert m.spray.missed == m.spray.plants == 2


def test_non_plant_and_zero_marked_gt_rows_are_dropped(caplog) -> None:
    a, b = records(TWO), records(plant(3, 500, ALL))
    n = len(b)
    gt = MotRecords(
        frame=np.r_[a.frame, b.frame, b.frame], ids=np.r_[a.ids, b.ids, b.ids + 1],
        xyxy=np.r_[a.xyxy, b.xyxy, b.xyxy],
        scores=np.r_[a.scores, np.ones(n), np.zeros(n)],  # plant 4: "consider" flag 0
        classes=np.r_[a.classes, np.full(n, 2), np.ones(n)],  # plant 3: class 2, not a plant
    )
    with caplog.at_level(logging.WARNING, logger="rowsight.eval.mot"):
        m = evaluate_mot(gt, records(PERFECT))
    assert "not a plant" in caplog.text and "'consider'" in caplog.text
    assert m.num_gt_ids == 2 and m.hota == pytest.approx(100)


def test_num_frames_counts_empty_frames_and_extends_for_gt(caplog) -> None:
    assert evaluate_mot(records(TWO), records(PERFECT), num_frames=30).num_frames == 30
    with caplog.at_level(logging.WARNING, logger="rowsight.eval.mot"):
        m = evaluate_mot(records(TWO), records(PERFECT), num_frames=10)
    assert "sequence extended" in caplog.text and m.num_frames == 20 and m.hota == pytest.approx(100)
    with pytest.raises(InputError):
        evaluate_mot(records(TWO), records(PERFECT), num_frames=-1)


@pytest.mark.parametrize(
    ("backend", "modules", "hint"),
    [
        ("trackeval", ["trackeval"], r"pip install --no-deps trackeval==1\.3\.0"),
        ("motrics", ["motrics", "motrics.compat", "motrics.compat.trackeval"], r"pip install \."),
    ],
)
def test_missing_backend_is_a_one_line_rowsight_error(monkeypatch, tmp_path, backend, modules, hint) -> None:
    for mod in modules:
        monkeypatch.setitem(sys.modules, mod, None)
    with pytest.raises(RowsightError, match=hint) as info:
        evaluate_mot(records(TWO), records(PERFECT), backend=backend)
    assert "\n" not in str(info.value) and repr(backend) in str(info.value)
    write_mot(tmp_path / "gt.txt", records(TWO), kind="gt")
    with pytest.raises(RowsightError, match=hint):
        evaluate_mot_paths(tmp_path / "gt.txt", tmp_path / "gt.txt", backend=backend)


def test_unknown_backend_is_an_input_error() -> None:
    with pytest.raises(InputError, match="one of motrics, trackeval, got 'hota'"):
        evaluate_mot(records(TWO), records(PERFECT), backend="hota")


def test_default_backend_needs_no_trackeval(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "trackeval", None)
    assert evaluate_mot(records(TWO), records(SWITCH)).idsw == 1


@needs_trackeval
def test_trackeval_prints_nothing(monkeypatch, capsys) -> None:
    for mod in [m for m in sys.modules if m == "trackeval" or m.startswith("trackeval.")]:
        monkeypatch.delitem(sys.modules, mod)  # re-import: its __init__ prints about pycocotools
    evaluate_mot(records(TWO), records(SWITCH), backend="trackeval")
    assert capsys.readouterr().out == ""


def test_motrics_prints_nothing(capsys) -> None:
    evaluate_mot(records(TWO), records(SWITCH))
    assert capsys.readouterr().out == ""


# ---- hostile tracker files: detections instead of tracks, mixed column counts -------------------------------

def test_tracks_with_only_negative_ids_are_refused_naming_the_file(tmp_path) -> None:
    write_mot(tmp_path / "seq" / "gt" / "gt.txt", records(TWO), kind="gt")
    write_mot(tmp_path / "det.txt", records(PERFECT), kind="det")  # every id -1
    with pytest.raises(InputError, match=r"det\.txt: expected tracker rows with track ids >= 0, got a negative "
                                         r"id on all 40 rows \(a detection file\?") as info:
        evaluate_mot_paths(tmp_path / "seq", tmp_path / "det.txt")
    assert "\n" not in str(info.value)
    dets = MotRecords(records(PERFECT).frame, np.full(40, -1), records(PERFECT).xyxy, np.ones(40))
    with pytest.raises(InputError, match="plot-7 tracks: expected tracker rows with track ids >= 0"):
        evaluate_mot(records(TWO), dets, name="plot-7")


def test_some_negative_ids_are_ignored_with_a_warning_naming_the_file(tmp_path, caplog) -> None:
    write_mot(tmp_path / "seq" / "gt" / "gt.txt", records(TWO), kind="gt")
    text = format_mot_rows(records(SWITCH)) + "3,-1,480.00,480.00,40.00,40.00,1.0000,-1,-1,-1\n"
    (tmp_path / "tracks.txt").write_text(text)
    with caplog.at_level(logging.WARNING, logger="rowsight.eval.mot"):
        m = evaluate_mot_paths(tmp_path / "seq", tmp_path / "tracks.txt")["seq"]
    assert f"{tmp_path / 'tracks.txt'}: ignored 1 row(s) with a negative id" in caplog.text
    assert m == evaluate_mot(records(TWO), records(SWITCH), name="seq")


def test_mixed_column_counts_are_read_row_by_row_with_a_warning_naming_file_and_line(tmp_path, caplog) -> None:
    """Rows of 9 and 11 values among rows of 10 keep the comma count of a uniform file (the trap of a
    reader that reshapes all values at once: a row became frame 500, id 500); a gt row of 6 values."""
    gt_rows = format_mot_rows(records(TWO), kind="gt").splitlines()
    tr_rows = format_mot_rows(records(SWITCH)).splitlines()
    gt_rows[5] = ",".join(gt_rows[5].split(",")[:6])
    tr_rows[3] = ",".join(tr_rows[3].split(",")[:9])
    tr_rows[8] = tr_rows[8] + ",500"
    (tmp_path / "gt.txt").write_text("\n".join(gt_rows) + "\n")
    (tmp_path / "tracks.txt").write_text("\n".join(tr_rows) + "\n")
    with caplog.at_level(logging.WARNING, logger="rowsight.eval.mot"):
        (m,) = evaluate_mot_paths(tmp_path / "gt.txt", tmp_path / "tracks.txt").values()
    assert f"{tmp_path / 'gt.txt'}:6: 6 values in this row but 9 on line 1" in caplog.text
    assert f"{tmp_path / 'tracks.txt'}:4: 9 values in this row but 10 on line 1" in caplog.text
    assert m == evaluate_mot(records(TWO), records(SWITCH), name=tmp_path.name)


def test_comments_blank_lines_and_whitespace_separated_files_are_not_mixed(tmp_path) -> None:
    rows = format_mot_rows(records(SWITCH)).splitlines()
    text = "# tracker output\n\n" + "\n".join(r.replace(",", " ") for r in rows) + "\n\n"
    (tmp_path / "tracks.txt").write_text(text)
    write_mot(tmp_path / "gt.txt", records(TWO), kind="gt")
    (m,) = evaluate_mot_paths(tmp_path / "gt.txt", tmp_path / "tracks.txt").values()
    assert m == evaluate_mot(records(TWO), records(SWITCH))


# ---- files ------------------------------------------------------------------------------------------------

def scene(rng: np.random.Generator, n_frames: int) -> tuple[MotRecords, MotRecords]:
    """Plants in three rows under a camera that drives forward then backs up (plants leave and re-enter).

    Tracker: boxes jittered by ~4 px, 10 % missed, a new id after each gap, one id swap, false positives.
    """
    gt_rows, tr_rows = [], []
    for pid in range(1, 13):
        x = 150.0 + 200.0 * (pid % 3)
        y0 = -300.0 + 90.0 * pid
        track_id, was_visible = 100 + pid, False
        for f in range(1, n_frames + 1):
            y = y0 + 14.0 * (f if f <= 35 else 70 - f)
            visible = 0.0 <= y <= 700.0
            if visible:
                gt_rows.append((f, pid, x, y))
                if not was_visible and f > 1:
                    track_id += 1000  # re-entry: a new id, as image-plane trackers do
                if rng.random() > 0.1:
                    tid = {101: 102, 102: 101}.get(track_id, track_id) if f > 40 else track_id  # swap
                    tr_rows.append((f, tid, x + rng.normal(0, 4), y + rng.normal(0, 4)))
            was_visible = visible
    for f in range(5, 15):
        tr_rows.append((f, 900, 650.0, 40.0 * f))
    return records(gt_rows), records(tr_rows)


def write_benchmark(root: Path, n_seqs: int = 3) -> list[str]:
    rng = np.random.default_rng(7)
    names = [f"row-{i}" for i in range(n_seqs)]
    for i, name in enumerate(names):
        n_frames = 60 + 10 * i
        gt, tracks = scene(rng, n_frames)
        seq = root / "gt" / name
        write_mot(seq / "gt" / "gt.txt", gt, kind="gt")
        write_seqinfo(seq, SeqInfo(name, n_frames, 800, 720))
        write_mot(root / "trackers" / "trk" / "data" / f"{name}.txt", tracks)
    (root / "seqmap.txt").write_text("name\n" + "\n".join(names) + "\n")
    return names


def trackeval_route(root: Path) -> dict:
    """TrackEval's own file-based MOTChallenge evaluation of the same files."""
    import trackeval

    evaluator = trackeval.Evaluator({
        "USE_PARALLEL": False, "PRINT_RESULTS": False, "PRINT_CONFIG": False, "TIME_PROGRESS": False,
        "OUTPUT_SUMMARY": False, "OUTPUT_DETAILED": False, "PLOT_CURVES": False, "LOG_ON_ERROR": None,
    })
    dataset = trackeval.datasets.MotChallenge2DBox({
        "GT_FOLDER": str(root / "gt"), "TRACKERS_FOLDER": str(root / "trackers"), "TRACKERS_TO_EVAL": ["trk"],
        "SEQMAP_FILE": str(root / "seqmap.txt"), "SKIP_SPLIT_FOL": True, "PRINT_CONFIG": False,
        "OUTPUT_FOLDER": str(root / "out"),
    })
    metrics = [trackeval.metrics.HOTA(), trackeval.metrics.CLEAR({"PRINT_CONFIG": False}),
               trackeval.metrics.Identity({"PRINT_CONFIG": False})]
    res, _ = evaluator.evaluate([dataset], metrics)
    return res["MotChallenge2DBox"]["trk"]


@needs_trackeval
def test_numbers_equal_trackevals_own_mot_challenge_route(tmp_path, capsys) -> None:
    names = write_benchmark(tmp_path)
    theirs = trackeval_route(tmp_path)
    capsys.readouterr()
    ours = evaluate_mot_paths(tmp_path / "gt", tmp_path / "trackers" / "trk")
    assert list(ours) == [*names, COMBINED]
    for name in ours:
        t = theirs["COMBINED_SEQ" if name == COMBINED else name]["pedestrian"]
        h, c, i = t["HOTA"], t["CLEAR"], t["Identity"]
        expected = {
            "hota": h["HOTA"], "deta": h["DetA"], "assa": h["AssA"], "assre": h["AssRe"], "asspr": h["AssPr"],
            "loca": h["LocA"], "mota": c["MOTA"], "motp": c["MOTP"], "idf1": i["IDF1"], "idp": i["IDP"],
            "idr": i["IDR"],
        }
        expected = {k: 100 * float(np.mean(v)) for k, v in expected.items()}
        got = {k: getattr(ours[name], k) for k in expected}
        assert got == pytest.approx(expected, abs=1e-9), name
        assert (ours[name].idsw, ours[name].frag) == (int(c["IDSW"]), int(c["Frag"]))
        assert ours[name].num_frames == int(c["CLR_Frames"])
    assert 20 < ours[COMBINED].hota < 95  # a non-trivial case
    assert ours[COMBINED].spray.duplicates > 0 and ours[COMBINED].idsw > 0


def test_paths_single_sequence_folder_and_tracker_file(tmp_path) -> None:
    write_mot(tmp_path / "seq" / "gt" / "gt.txt", records(TWO), kind="gt")
    write_seqinfo(tmp_path / "seq", SeqInfo("seq", 25, 640, 480))
    write_mot(tmp_path / "tracks.txt", records(SWITCH))
    out = evaluate_mot_paths(tmp_path / "seq", tmp_path / "tracks.txt")
    assert list(out) == ["seq"]
    assert out["seq"].num_frames == 25 and out["seq"].idsw == 1


@pytest.mark.parametrize(
    ("gt", "tracks", "message"),
    [
        ("nowhere", "tracks.txt", "no such file or folder"),
        ("benchmark/gt", "tracks.txt", "a single file"),
        ("benchmark/gt", "benchmark/missing", "no such file or folder"),
        ("benchmark/gt", "benchmark/partial", "tracker file row-2.txt"),
        ("benchmark", "tracks.txt", "no gt/gt.txt inside"),
    ],
)
def test_paths_bad_layout_is_input_error(tmp_path, gt, tracks, message) -> None:
    write_benchmark(tmp_path / "benchmark")
    write_mot(tmp_path / "tracks.txt", records(SWITCH))
    partial = tmp_path / "benchmark" / "partial"
    partial.mkdir()
    for name in ("row-0", "row-1"):
        (partial / f"{name}.txt").write_text("")
    with pytest.raises(InputError, match=message):
        evaluate_mot_paths(tmp_path / gt, tmp_path / tracks)


# ---- LettuceMOT B&F1 (research-only data in ../shared/data; skipped when absent) ---------------------------

@pytest.mark.data
def test_lettucemot_bf1_gt_against_itself(caplog) -> None:
    path = shared_data("lettucemot", "BF1", "gt.txt")
    with caplog.at_level(logging.WARNING):
        raw = read_mot(path, drop_duplicates=False)  # keep plant 14's second row at frame 41
        m = evaluate_mot(raw, raw, name="BF1")
    assert "frame 41 id 14" in caplog.text
    assert (m.hota, m.idf1, m.mota) == pytest.approx((100, 100, 100))
    assert m.spray.duplicates == 0 and m.spray.sprayed_once == m.spray.plants == m.num_gt_ids
    assert evaluate_mot_paths(path, path)["BF1"] == m


@pytest.mark.data
def test_lettucemot_bf1_new_id_on_every_reentry_sprays_again() -> None:
    """The paper's failure: a plant leaving the view and returning gets a new id and is sprayed again."""
    gt = read_mot(shared_data("lettucemot", "BF1", "gt.txt"))
    ids = gt.ids.copy()
    reentries = 0
    for pid in np.unique(gt.ids):
        rows = np.flatnonzero(gt.ids == pid)
        rows = rows[np.argsort(gt.frame[rows], kind="stable")]
        segment = np.r_[0, np.cumsum(np.diff(gt.frame[rows]) > 1)]
        ids[rows] = pid + 10_000 * segment
        reentries += int(segment[-1])
    tracks = MotRecords(gt.frame, ids, gt.xyxy, gt.scores)
    m = evaluate_mot(gt, tracks, name="BF1")
    assert reentries > 0
    assert m.spray.duplicates == m.idsw == reentries
    assert m.deta == pytest.approx(100) and m.assa < 100
