"""The seeded fertilizing runs behind ``fertilize_metrics.json`` (shared by the test and the regenerator).

Each run renders a small strips scene (640×480, the default field otherwise) from its seed, runs the whole app
(characterisation, plant map, need, plans, the simulated arm, the ledger) and scores it with
:func:`rowsight.eval.fertilize.evaluate_fertilize`. ``compute()`` gives the whole file's content.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from rowsight.apps.fertilize import run_fertilize
from rowsight.apps.simulate import simulate_strips_scene
from rowsight.eval.fertilize import evaluate_fertilize
from rowsight.io.fertilize_run import read_fertilize_run
from rowsight.io.strips_scene import read_strips_scene
from rowsight.sim.strips import StripsSceneConfig

#: Run name → (seed, frames, depth).
RUNS: dict[str, tuple[int, int, bool]] = {"strips-s7-depth": (7, 3, True), "strips-s8-nodepth": (8, 3, False)}
SCORES = ("class_accuracy", "recall", "precision")
ERRORS = ("e_R_pct", "e_X_pct", "e_Y_pct")
COUNTS = ("treated_twice", "plants_treated_not_needing")
SMALL = StripsSceneConfig(width_px=640, height_px=480, fx_px=550.0)


def compute_run(seed: int, frames: int, depth: bool) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        scene, run = Path(tmp) / "scene", Path(tmp) / "run"
        simulate_strips_scene(scene, seed=seed, frames=frames, depth=depth, config=SMALL)
        run_fertilize(scene, run, video=False)
        ev = evaluate_fertilize(read_strips_scene(scene), read_fertilize_run(run))
    d = ev.to_dict()
    return {"plant_views": ev.plant_views, **{k: d[k] for k in (*SCORES, *ERRORS, *COUNTS)}}


def compute() -> dict[str, Any]:
    return {name: compute_run(*args) for name, args in RUNS.items()}
