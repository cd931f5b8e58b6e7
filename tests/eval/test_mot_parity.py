"""rowsight's MOT scores are TrackEval 1.3.0's, to 1e-6 on every score, whichever backend computes them.

* Always: :func:`rowsight.eval.mot.evaluate_mot_paths` (default backend, motrics) on the committed parity
  sequences (``data/parity``, see ``make_parity_reference.py``) against TrackEval's recorded output of
  the same files (``trackeval_1.3.0.json``, from TrackEval's own MOTChallenge route).
* With TrackEval importable (marker ``trackeval``; CI installs it aside, see ``.ci/run``): the recorded
  output against a live TrackEval run, both backends on the parity files, and both backends on tracker
  runs over LettuceMOT B&F1 (``../shared/data``). ``ROWSIGHT_REQUIRE_TRACKEVAL=1`` turns the skip into a
  failure, so a CI whose TrackEval did not install cannot pass silently.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import logging
import os
import shutil
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pytest

from rowsight.eval.mot import BACKENDS, COMBINED, MotMetrics, evaluate_mot, evaluate_mot_paths
from rowsight.io.mot import MotRecords, read_mot
from tests.conftest import shared_data
from tests.eval.make_parity_reference import PARITY, REFERENCE, TRACKER, sequences, trackeval_results

TOL = 1e-6
_HAVE_TRACKEVAL = importlib.util.find_spec("trackeval") is not None
_REQUIRED = os.environ.get("ROWSIGHT_REQUIRE_TRACKEVAL", "") not in ("", "0")

_SKIP_WITHOUT_TRACKEVAL = pytest.mark.skipif(
    not _HAVE_TRACKEVAL and not _REQUIRED,
    reason="TrackEval not installed (pip install --no-deps --target DIR trackeval==1.3.0; PYTHONPATH=DIR)",
)
#: The marks of a test that runs TrackEval itself (for ``pytest.param(..., marks=TRACKEVAL_MARKS)``).
TRACKEVAL_MARKS = [pytest.mark.trackeval, _SKIP_WITHOUT_TRACKEVAL]
_T = TypeVar("_T")


def needs_trackeval(test: _T) -> _T:
    """Mark a test that runs TrackEval itself (marker ``trackeval``): skipped without it, unless
    ``ROWSIGHT_REQUIRE_TRACKEVAL`` is set."""
    for mark in TRACKEVAL_MARKS:
        test = mark(test)
    return test

#: rowsight's score → (TrackEval metric, field): percentages of the field (HOTA's: mean over α).
PERCENT = {
    "hota": ("HOTA", "HOTA"), "deta": ("HOTA", "DetA"), "assa": ("HOTA", "AssA"), "assre": ("HOTA", "AssRe"),
    "asspr": ("HOTA", "AssPr"), "loca": ("HOTA", "LocA"), "mota": ("CLEAR", "MOTA"), "motp": ("CLEAR", "MOTP"),
    "idf1": ("Identity", "IDF1"), "idp": ("Identity", "IDP"), "idr": ("Identity", "IDR"),
}
COUNTS = {"idsw": ("CLEAR", "IDSW"), "frag": ("CLEAR", "Frag")}


def trackeval_scores(res: dict[str, dict[str, Any]]) -> dict[str, float]:
    """TrackEval's result fields as rowsight's scores (percent; HOTA's averaged over α)."""
    out = {k: 100.0 * float(np.mean(res[m][f])) for k, (m, f) in PERCENT.items()}
    out.update({k: int(res[m][f]) for k, (m, f) in COUNTS.items()})
    return out


def rowsight_scores(m: MotMetrics) -> dict[str, float]:
    return {k: getattr(m, k) for k in (*PERCENT, *COUNTS)}


def assert_same(ours: dict[str, float], theirs: dict[str, float], what: str) -> None:
    assert ours.keys() == theirs.keys()
    for k in ours:
        if k in COUNTS:
            assert ours[k] == theirs[k], f"{what}: {k}"
        else:
            assert abs(ours[k] - theirs[k]) <= TOL, f"{what}: {k} {ours[k]!r} vs TrackEval {theirs[k]!r}"


def recorded() -> dict[str, dict[str, dict[str, Any]]]:
    ref = json.loads(REFERENCE.read_text())
    assert ref["trackeval"] == "1.3.0"
    return ref["results"]


def test_recorded_reference_covers_every_parity_sequence() -> None:
    assert set(recorded()) == {*sequences(), "COMBINED_SEQ"}
    assert (PARITY / "seqmap.txt").read_text().split()[1:] == list(sequences())


def test_scores_equal_trackevals_recorded_output() -> None:
    ours = evaluate_mot_paths(PARITY / "gt", PARITY / "trackers" / TRACKER)  # the default backend: motrics
    ref = recorded()
    assert list(ours) == [*sorted(sequences()), COMBINED]
    for name, m in ours.items():
        assert_same(rowsight_scores(m), trackeval_scores(ref["COMBINED_SEQ" if name == COMBINED else name]), name)
    # the cases are not trivial: every score takes values away from 0 and 100 somewhere
    for k in ("hota", "deta", "assa", "mota", "idf1"):
        assert any(1 < getattr(m, k) < 99 for m in ours.values()), k
    assert ours["false-positives"].hota == 0 and ours["threshold"].idsw > 0 and ours["crowded"].idsw > 0
    assert ours["no-tracks"].num_tracker_ids == 0 and ours["no-tracks"].loca == 100  # TrackEval's convention
    lengths = {name: n for name, (_, _, n) in sequences().items()}
    assert {name: m.num_frames for name, m in ours.items()} == {**lengths, COMBINED: sum(lengths.values())}


@needs_trackeval
def test_recorded_reference_is_trackevals_output(tmp_path: Path) -> None:
    """The committed reference is what TrackEval 1.3.0 says of the committed files (run on a copy)."""
    from importlib import metadata

    assert metadata.version("trackeval") == "1.3.0"
    root = tmp_path / "parity"
    shutil.copytree(PARITY, root)
    live, ref = trackeval_results(root), recorded()
    assert live.keys() == ref.keys()
    for seq in live:
        for metric, fields in live[seq].items():
            for field, value in fields.items():
                np.testing.assert_allclose(value, ref[seq][metric][field], rtol=0, atol=1e-12,
                                           err_msg=f"{seq} {metric} {field}")


@needs_trackeval
def test_backends_agree_on_parity_sequences() -> None:
    runs = {b: evaluate_mot_paths(PARITY / "gt", PARITY / "trackers" / TRACKER, backend=b) for b in BACKENDS}
    ours, ref = runs["motrics"], runs["trackeval"]
    for name in ours:
        assert_same(rowsight_scores(ours[name]), rowsight_scores(ref[name]), name)
        assert ours[name].spray == ref[name].spray


def _plant(pid: int, frames: range, x: float = 100.0) -> list[tuple[float, ...]]:
    return [(f, pid, x, 10.0 + 15.0 * f, x + 40, 50.0 + 15.0 * f) for f in frames]


def _rows(rows: list[tuple[float, ...]]) -> MotRecords:
    if not rows:
        return MotRecords.empty()
    a = np.asarray(rows, dtype=float)
    return MotRecords(a[:, 0], a[:, 1], a[:, 2:6], np.ones(len(a)))


EDGE_CASES = {  # name: (gt rows, tracker rows, num_frames)
    "no tracks": (_plant(1, range(1, 11)), [], None),
    "no ground truth": ([], _plant(5, range(1, 11)), None),
    "nothing at all, 5 frames": ([], [], 5),
    "tracks only before the plant": (_plant(1, range(10, 21)), _plant(5, range(1, 5)), 30),
    "one frame": (_plant(1, range(1, 2)) + _plant(2, range(1, 2), 300), _plant(9, range(1, 2)), None),
}


@needs_trackeval
@pytest.mark.parametrize("case", list(EDGE_CASES))
def test_backends_agree_on_empty_and_one_frame_sequences(case: str) -> None:
    gt, tracks, n = EDGE_CASES[case]
    runs = {b: evaluate_mot(_rows(gt), _rows(tracks), num_frames=n, backend=b) for b in BACKENDS}
    assert_same(rowsight_scores(runs["motrics"]), rowsight_scores(runs["trackeval"]), case)
    counts = ("num_gt_ids", "num_tracker_ids", "num_frames", "spray")
    assert [getattr(runs["motrics"], k) for k in counts] == [getattr(runs["trackeval"], k) for k in counts]


# ---- LettuceMOT B&F1: real plant trajectories, tracker runs on replayed noisy detections --------------------

def _bf1_cases(gt: MotRecords) -> dict[str, MotRecords]:
    from rowsight.sim.replay import noise_preset, replay_detections, run_tracker
    from rowsight.track.base import create_tracker

    cases = {"gt itself": gt}
    for noise, seed in (("white", 0), ("field", 1)):
        dets = replay_detections(gt, noise_preset(noise), seed=seed)
        cases[f"sort, {noise} noise, seed {seed}"] = run_tracker(create_tracker("sort"), dets)
    # every re-entry into the view gets a new id (the paper's failure); boxes jittered by 3 px
    rng = np.random.default_rng(3)
    ids = gt.ids.copy()
    for pid in np.unique(gt.ids):
        rows = np.flatnonzero(gt.ids == pid)
        rows = rows[np.argsort(gt.frame[rows], kind="stable")]
        ids[rows] = pid + 10_000 * np.r_[0, np.cumsum(np.diff(gt.frame[rows]) > 1)]
    cases["new id on re-entry, jitter"] = MotRecords(gt.frame, ids, gt.xyxy + rng.normal(0, 3, gt.xyxy.shape),
                                                     gt.scores)
    return cases


@needs_trackeval
@pytest.mark.data
@pytest.mark.slow
def test_backends_agree_on_lettucemot_bf1_tracker_runs(caplog) -> None:
    gt = read_mot(shared_data("lettucemot", "BF1", "gt.txt"))
    with caplog.at_level(logging.ERROR):
        cases = _bf1_cases(gt)
    hotas = []
    for case, tracks in cases.items():
        runs = {b: evaluate_mot(gt, tracks, name="BF1", backend=b) for b in BACKENDS}
        ours, ref = runs["motrics"], runs["trackeval"]
        assert_same(rowsight_scores(ours), rowsight_scores(ref), case)
        mine, theirs = dataclasses.asdict(ours), dataclasses.asdict(ref)
        assert {k: mine[k] for k in ("num_gt_ids", "num_tracker_ids", "spray")} == {
            k: theirs[k] for k in ("num_gt_ids", "num_tracker_ids", "spray")}, case
        hotas.append(ours.hota)
    assert hotas[0] == pytest.approx(100) and min(hotas) < 80  # a perfect case and hard ones
