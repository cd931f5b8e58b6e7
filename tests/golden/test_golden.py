"""Golden metrics from seeded simulator runs: fail when detection or tracking accuracy regresses.

Regenerate (after an intended change): ``python -m tests.golden.regenerate``.
"""

import json
from pathlib import Path

import pytest

from tests.golden.runs import compute

GOLDEN = json.loads(Path(__file__).with_name("sim_metrics.json").read_text())

# Allowed slack for platform noise (OpenCV/NumPy builds): scores may drop this much, counts may not grow.
SCORE_TOL = {"precision": 0.01, "recall": 0.01, "mean_iou": 0.01, "hota": 1.0, "idf1": 1.0}


@pytest.fixture(scope="module")
def current():
    return compute()


@pytest.mark.slow
@pytest.mark.parametrize("run", sorted(GOLDEN))
def test_no_regression(current, run):
    gold, now = GOLDEN[run], current[run]
    assert now["frames"] == gold["frames"]
    problems = []
    for section in ("detection", "tracking"):
        for name, metrics in gold[section].items():
            for key, ref in metrics.items():
                val = now[section][name][key]
                if key in SCORE_TOL and val < ref - SCORE_TOL[key]:
                    problems.append(f"{section}.{name}.{key}: {val} < golden {ref}")
                if key in ("duplicates", "missed") and val > ref:
                    problems.append(f"{section}.{name}.{key}: {val} > golden {ref}")
    assert not problems, "; ".join(problems)


def test_spray_once_floor_holds_in_golden():
    # the shipped golden numbers themselves meet the tracker's promise: no plant gets a second id
    for run, entry in GOLDEN.items():
        assert entry["tracking"]["fieldmap"]["duplicates"] == 0, run
