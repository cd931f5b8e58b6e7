"""``rowsight demo --app weeding``: one simulated patch, end to end — scene, perception, plan, cycle, scores.

Renders a weeding scene (:mod:`rowsight.sim.weeding`), runs :func:`rowsight.apps.weed.run_weeding` on it
(simulated gantry, wrist camera rendered by the simulator, ledger in the output folder) and scores the run
against the scene's ground truth (:func:`rowsight.eval.weeding.evaluate_weeding`). Writes ``scene/``,
``plan.json``, ``cycle.json``, ``path.csv``, ``overlay.png``, ``cycle.mp4``, ``report.html`` and ``metrics.json``.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from rowsight.apps.common import Progress, no_progress, write_json
from rowsight.apps.simulate import simulate_weeding_scene
from rowsight.apps.weed import WeedingResult, run_weeding
from rowsight.eval.weeding import WeedingEval, evaluate_weeding


@dataclass
class WeedingDemoResult:
    """What the weeding demo produced and measured."""

    out_dir: Path
    seconds: float
    run: WeedingResult
    metrics: WeedingEval

    def summary(self) -> str:
        m = self.metrics
        return "\n".join([
            f"rowsight demo --app weeding: one simulated patch in {self.seconds:.0f} s",
            f"  {self.run.summary().splitlines()[0]}",
            f"  detected {m.plants_detected_pct:.0f} % of the plants; crops identified {m.crops_identified_pct:.0f} %, "
            f"weeds {m.weeds_identified_pct:.0f} %; weed over-estimation {m.weed_overestimation_pct:+.0f} %",
            f"  weeds picked {m.weeds_picked} of {m.weeds} ({m.weeds_picked_pct:.0f} %), crops damaged "
            f"{m.crops_damaged} of {m.crops}, {m.weeds_per_min:.1f} weeds/min (simulated gantry clock)",
            f"  → {self.out_dir / 'report.html'}, {self.out_dir / 'cycle.mp4'}, {self.out_dir / 'metrics.json'}",
        ])


def run_weeding_demo(out: str | Path, seed: int = 0, progress: Progress = no_progress) -> WeedingDemoResult:
    """Simulate, weed and score one patch into *out* (a fresh run: an earlier demo there is replaced)."""
    t0 = time.perf_counter()
    out_dir = Path(out)
    for stale in ("ledger.db", "ledger.db-wal", "ledger.db-shm"):  # a fresh run: the app then drops old cycle files
        (out_dir / stale).unlink(missing_ok=True)
    scene = out_dir / "scene"
    if scene.exists():
        shutil.rmtree(scene)
    simulate_weeding_scene(scene, seed=seed)
    run = run_weeding(scene, out_dir, progress=progress)
    metrics = evaluate_weeding(scene, out_dir)
    write_json(out_dir / "metrics.json", metrics.as_dict())
    return WeedingDemoResult(out_dir, time.perf_counter() - t0, run, metrics)
