"""The simulate application: render a top-down field sequence with ground truth to disk."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from rowsight.apps.common import Progress, no_progress
from rowsight.apps.settings import component_config
from rowsight.sim.topdown import TopDownSimulator, write_sequence


def simulate_topdown_sequence(
    out: str | Path,
    scenario: str = "straight",
    seed: int = 0,
    frames: int | None = None,
    crop: str | None = None,
    config_path: str | Path | None = None,
    progress: Progress = no_progress,
) -> str:
    """Simulate and write a sequence folder; returns a one-line summary.

    Args:
        out: Sequence folder (MOTChallenge layout plus poses, odometry, plants, calibration).
        scenario: Motion scenario name.
        seed: Random seed (same seed, same sequence).
        frames: Frame count (``None``: the scenario's natural length).
        crop: ``"lettuce"`` or ``"cabbage"``; overrides the config file.
        config_path: YAML with ``TopDownSimConfig`` keys (or a full rowsight config).
    """
    cfg = component_config("simulator", "topdown", config_path)
    if crop is not None:
        cfg = dataclasses.replace(cfg, crop=crop)
    sim = TopDownSimulator.from_config(cfg)
    run = sim.run(scenario, seed=seed, frames=frames)
    total = len(run)
    folder = write_sequence(run, out, progress=lambda done: progress(done, total))
    crops = int((run.plants.class_ids == 0).sum())
    return f"{total} frames of '{scenario}' (seed {seed}, {crops} crop plants) → {folder}"
