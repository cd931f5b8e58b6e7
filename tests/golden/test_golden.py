"""Golden metrics from seeded simulator runs: fail when detection or tracking accuracy regresses.

Every entry of ``sim_metrics.json`` is *recomputed* here from its seeded simulator run (``runs.py``:
both detectors, all three trackers on the ``crops`` detections) and compared with the file, metric by
metric; every metric in the file has a rule in ``RULES`` and none is only read:

* ``frames`` must be equal;
* scores (precision, recall, mean IoU, HOTA, IDF1) may drop by at most ``SCORE_TOL`` (platform noise:
  OpenCV/NumPy builds);
* counts (identity switches; spray-once ``duplicates``, ``missed``, ``merged_ids``) may not grow.

The file must hold exactly the runs of ``runs.RUNS``, the detectors of ``runs.DETECTORS``, the trackers
of ``runs.TRACKERS`` and the metrics of ``runs.DETECTION_METRICS``/``TRACKING_METRICS`` (a run removed
from the code but left in the file, or the other way round, fails). A result *better* than the file by
more than the tolerance passes with a ``StaleGoldenWarning``: regenerate so a later regression is caught.

Regenerate (from the repository root, after a change meant to move the numbers; say why in the commit)::

    python -m tests.golden.regenerate
"""

from __future__ import annotations

import functools
import json
import warnings
from pathlib import Path
from typing import Any

import pytest

from tests.golden.runs import (
    DETECTION_METRICS,
    DETECTORS,
    RUN_KEYS,
    TRACKERS,
    TRACKING_METRICS,
    compute_run,
)

GOLDEN_PATH = Path(__file__).with_name("sim_metrics.json")
GOLDEN: dict[str, Any] = json.loads(GOLDEN_PATH.read_text())
REGENERATE = "python -m tests.golden.regenerate"

# Allowed slack for platform noise (OpenCV/NumPy builds): scores may drop this much, counts may not grow.
SCORE_TOL = {"precision": 0.01, "recall": 0.01, "mean_iou": 0.01, "hota": 1.0, "idf1": 1.0}
COUNTS = ("idsw", "duplicates", "missed", "merged_ids")
EXACT = ("frames",)
RULES = {**{k: "score" for k in SCORE_TOL}, **{k: "count" for k in COUNTS}, **{k: "exact" for k in EXACT}}


class StaleGoldenWarning(UserWarning):
    """The recomputed metrics beat the golden file: regenerate it to lock the gain in."""


@functools.cache
def recompute(key: str) -> dict[str, Any]:
    """One golden entry recomputed from its seeded simulator run (once per test session)."""
    return compute_run(*RUN_KEYS[key])


def compare(gold: Any, now: Any, path: str = "") -> tuple[list[str], list[str]]:
    """``(problems, improvements)`` of *now* against *gold*, walking both trees; every leaf is compared."""
    problems: list[str] = []
    better: list[str] = []
    if isinstance(gold, dict) or isinstance(now, dict):
        if not (isinstance(gold, dict) and isinstance(now, dict)):
            return [f"{path}: golden {gold!r}, now {now!r}"], []
        for key in sorted(set(gold) - set(now)):
            problems.append(f"{path}{key}: in the golden file but no longer computed")
        for key in sorted(set(now) - set(gold)):
            problems.append(f"{path}{key}: computed but not in the golden file (regenerate)")
        for key in sorted(set(gold) & set(now)):
            p, b = compare(gold[key], now[key], f"{path}{key}." if isinstance(gold[key], dict) else f"{path}{key}")
            problems += p
            better += b
        return problems, better
    metric = path.rsplit(".", 1)[-1]
    rule = RULES.get(metric)
    if rule is None:
        return [f"{path}: no comparison rule for metric {metric!r} (add it to RULES)"], []
    if rule == "exact":
        if now != gold:
            problems.append(f"{path}: {now} != golden {gold}")
    elif rule == "count":
        if now > gold:
            problems.append(f"{path}: {now} > golden {gold}")
        elif now < gold:
            better.append(f"{path}: {now} < golden {gold}")
    else:
        if now < gold - SCORE_TOL[metric]:
            problems.append(f"{path}: {now} < golden {gold} - {SCORE_TOL[metric]}")
        elif now > gold + SCORE_TOL[metric]:
            better.append(f"{path}: {now} > golden {gold} + {SCORE_TOL[metric]}")
    return problems, better


# ------------------------------------------------------------------------- the file against the code
def test_golden_file_has_exactly_the_runs_of_runs_py():
    only_file = sorted(set(GOLDEN) - set(RUN_KEYS))
    only_code = sorted(set(RUN_KEYS) - set(GOLDEN))
    assert not only_file and not only_code, (
        f"runs in {GOLDEN_PATH.name} but not in runs.RUNS: {only_file}; "
        f"in runs.RUNS but not in {GOLDEN_PATH.name}: {only_code}; run {REGENERATE}"
    )


@pytest.mark.parametrize("run", sorted(GOLDEN))
def test_golden_entry_has_every_detector_tracker_and_metric(run):
    entry = GOLDEN[run]
    assert set(entry) == {"frames", "detection", "tracking"}, sorted(entry)
    assert set(entry["detection"]) == set(DETECTORS), sorted(entry["detection"])
    assert set(entry["tracking"]) == set(TRACKERS), sorted(entry["tracking"])
    for name, metrics in entry["detection"].items():
        assert set(metrics) == set(DETECTION_METRICS), (name, sorted(metrics))
    for name, metrics in entry["tracking"].items():
        assert set(metrics) == set(TRACKING_METRICS), (name, sorted(metrics))


def test_every_metric_has_a_comparison_rule():
    assert set(RULES) == {"frames", *DETECTION_METRICS, *TRACKING_METRICS}


def test_compare_catches_each_kind_of_regression():
    gold = {"frames": 10, "detection": {"d": {"recall": 0.9}}, "tracking": {"t": {"hota": 80.0, "merged_ids": 1}}}
    assert compare(gold, gold) == ([], [])
    cases = {
        "frames": {"frames": 11},
        "score drop": {"detection": {"d": {"recall": 0.88}}},
        "count growth": {"tracking": {"t": {"hota": 80.0, "merged_ids": 2}}},
        "metric gone": {"tracking": {"t": {"hota": 80.0}}},
        "metric added": {"tracking": {"t": {"hota": 80.0, "merged_ids": 1, "idsw": 0}}},
        "tracker gone": {"tracking": {}},
        "unknown metric": {"detection": {"d": {"recall": 0.9, "f2": 0.5}}},
    }
    for why, change in cases.items():
        problems, _ = compare(gold, {**gold, **change})
        assert problems, why
    assert compare(gold, {**gold, "detection": {"d": {"recall": 0.895}}}) == ([], [])  # within tolerance
    problems, better = compare(gold, {**gold, "tracking": {"t": {"hota": 85.0, "merged_ids": 0}}})
    assert not problems and len(better) == 2


# ------------------------------------------------------------------------- recomputed against the file
@pytest.mark.slow
@pytest.mark.parametrize("run", sorted(set(GOLDEN) | set(RUN_KEYS)))
def test_no_regression(run):
    if run not in RUN_KEYS:
        pytest.fail(f"{run} is in {GOLDEN_PATH.name} but not in runs.RUNS; run {REGENERATE}")
    if run not in GOLDEN:
        pytest.fail(f"{run} is in runs.RUNS but has no golden entry; run {REGENERATE}")
    problems, better = compare(GOLDEN[run], recompute(run))
    assert not problems, f"{run}: " + "; ".join(problems)
    if better:
        warnings.warn(f"{run} beats {GOLDEN_PATH.name} ({'; '.join(better)}); run {REGENERATE}",
                      StaleGoldenWarning, stacklevel=1)


@pytest.mark.slow
@pytest.mark.parametrize("run", sorted(RUN_KEYS))
def test_spray_once_floor_holds(run):
    # the tracker's promise, in the file and in the recomputed run: no plant gets a second id
    assert GOLDEN.get(run, {}).get("tracking", {}).get("fieldmap", {}).get("duplicates") == 0, run
    assert recompute(run)["tracking"]["fieldmap"]["duplicates"] == 0, run
