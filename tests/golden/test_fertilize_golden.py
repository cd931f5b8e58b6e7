"""Golden fertilizing metrics from seeded simulator runs: fail when characterisation or safety regresses.

Every entry of ``fertilize_metrics.json`` is recomputed from its seeded run (``fertilize_runs.py``) and
compared metric by metric: ``plant_views`` within 2 (rendering on another OpenCV build); scores (class
accuracy, recall, precision) may drop by at
most ``SCORE_TOL``; errors (``e_R_pct``, ``e_X_pct``, ``e_Y_pct``) may grow by at most ``ERROR_TOL`` points;
counts (plants treated twice, plants treated without need) may not grow. Regenerate after a change meant to
move the numbers (say why in the commit)::

    python -m tests.golden.regenerate_fertilize
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any

import pytest

from tests.golden.fertilize_runs import COUNTS, ERRORS, RUNS, SCORES, compute_run

GOLDEN_PATH = Path(__file__).with_name("fertilize_metrics.json")
GOLDEN: dict[str, Any] = json.loads(GOLDEN_PATH.read_text())
SCORE_TOL, ERROR_TOL = 0.02, 0.3
pytestmark = pytest.mark.slow


@functools.cache
def recompute(name: str) -> dict[str, Any]:
    return compute_run(*RUNS[name])


def test_the_file_holds_exactly_the_runs_and_metrics() -> None:
    assert set(GOLDEN) == set(RUNS)
    for entry in GOLDEN.values():
        assert set(entry) == {"plant_views", *SCORES, *ERRORS, *COUNTS}


@pytest.mark.parametrize("name", sorted(RUNS))
def test_a_seeded_run_does_not_regress(name: str) -> None:
    got, want = recompute(name), GOLDEN[name]
    assert abs(got["plant_views"] - want["plant_views"]) <= 2  # the rendered truth; a build may move a pixel
    for k in SCORES:
        assert got[k] >= want[k] - SCORE_TOL, f"{name}: {k} {got[k]:.3f} < golden {want[k]:.3f}"
    for k in ERRORS:
        assert got[k] <= want[k] + ERROR_TOL, f"{name}: {k} {got[k]:.2f} > golden {want[k]:.2f}"
    for k in COUNTS:
        assert got[k] <= want[k], f"{name}: {k} {got[k]} > golden {want[k]}"
