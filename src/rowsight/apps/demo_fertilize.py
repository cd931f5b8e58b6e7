"""``rowsight demo --app fertilize``: one simulated strip end to end — scene, characterisation, NDVI, arm, scores.

Renders a strips scene (:mod:`rowsight.sim.strips`), runs :func:`rowsight.apps.fertilize.run_fertilize` on it
(simulated arm, ledger in the output folder) and scores the run against the scene's ground truth
(:func:`rowsight.eval.fertilize.evaluate_fertilize`). Writes ``scene/``, the run's files (``plants.csv``,
``plan.json``, ``trajectories.csv``, ``treatments.csv``, ``run.json``, ``overlay.png``, ``fertilize.mp4``,
``report.html``) and ``metrics.json``.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from rowsight.apps.common import Progress, no_progress, write_json
from rowsight.apps.fertilize import FertilizeResult, run_fertilize
from rowsight.apps.simulate import simulate_strips_scene
from rowsight.eval.fertilize import FertilizeEval, evaluate_fertilize
from rowsight.io.fertilize_run import read_fertilize_run
from rowsight.io.strips_scene import read_strips_scene

DEMO_FRAMES = 8


@dataclass
class FertilizeDemoResult:
    """What the fertilize demo produced and measured."""

    out_dir: Path
    seconds: float
    run: FertilizeResult
    metrics: FertilizeEval

    def summary(self) -> str:
        m = self.metrics
        return "\n".join([
            f"rowsight demo --app fertilize: one simulated strip in {self.seconds:.0f} s",
            f"  {self.run.summary().splitlines()[0]}",
            f"  class accuracy {m.class_accuracy:.3f} over {m.plant_views} plant views; e_R {m.e_R_pct:.2f} %, "
            f"e_X {m.e_X_pct:.2f} %, e_Y {m.e_Y_pct:.2f} % (paper eq. 2, pooled)",
            f"  {m.plants_needing_treated} of {m.plants_needing} plants needing fertilizer treated "
            f"({m.applied_ml:.0f} ml applied, {m.needed_ml:.0f} ml needed), {m.treated_twice} treated twice",
            f"  → {self.out_dir / 'report.html'}, {self.out_dir / 'fertilize.mp4'}, {self.out_dir / 'metrics.json'}",
        ])


def run_fertilize_demo(out: str | Path, seed: int = 0, frames: int | None = None,
                       progress: Progress = no_progress) -> FertilizeDemoResult:
    """Simulate, fertilize and score one strip into *out* (a fresh run: an earlier demo there is replaced)."""
    t0 = time.perf_counter()
    out_dir = Path(out)
    for stale in ("ledger.db", "ledger.db-wal", "ledger.db-shm"):  # a fresh run: the app drops the old files
        (out_dir / stale).unlink(missing_ok=True)
    scene = out_dir / "scene"
    if scene.exists():
        shutil.rmtree(scene)
    simulate_strips_scene(scene, seed=seed, frames=frames or DEMO_FRAMES)
    run = run_fertilize(scene, out_dir, progress=progress)
    metrics = evaluate_fertilize(read_strips_scene(scene), read_fertilize_run(out_dir))
    write_json(out_dir / "metrics.json", metrics.to_dict())
    return FertilizeDemoResult(out_dir, time.perf_counter() - t0, run, metrics)
