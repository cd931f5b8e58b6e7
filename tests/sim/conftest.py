"""Builders for the simulator tests: small images with the default footprint keep the suite quick."""

from __future__ import annotations

from typing import Any

import pytest

from rowsight.sim.topdown import SimRun, TopDownSimulator

# A quarter of 810×1080 with a quarter of the focal length: the same 0.95 m × 1.27 m footprint.
SMALL = {"width_px": 202, "height_px": 270, "fx_px": 320.0}


def small_sim(**overrides: Any) -> TopDownSimulator:
    """A simulator with 202×270 images (LettuceMOT's footprint at a quarter of the resolution)."""
    return TopDownSimulator(**{**SMALL, **overrides})


_RUNS: dict[tuple[str, int, int | None], SimRun] = {}


def cached_run(scenario: str, seed: int = 0, frames: int | None = None) -> SimRun:
    """A default small run, planned once per test session (truth only is cheap; images render lazily)."""
    key = (scenario, seed, frames)
    if key not in _RUNS:
        _RUNS[key] = small_sim().run(scenario, seed=seed, frames=frames)
    return _RUNS[key]


@pytest.fixture
def straight_run() -> SimRun:
    return cached_run("straight", seed=0, frames=60)
