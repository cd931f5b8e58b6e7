"""Shared fixtures and builders for the test suite."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from rowsight.core.detections import Detections

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("ROWSIGHT_DATA", REPO.parent / "shared" / "data"))


def shared_data(*parts: str) -> Path:
    """Path under ``../shared/data``; skips the test when it is absent."""
    p = SHARED_DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared dataset not available: {p}")
    return p


def make_detections(
    centers: list[tuple[float, float]] | np.ndarray | None = None,
    size: float = 40.0,
    scores: list[float] | None = None,
    class_ids: list[int] | None = None,
    **data: object,
) -> Detections:
    """Square boxes of side *size* around *centers* ``(u, v)``."""
    c = np.asarray(centers if centers is not None else [], dtype=np.float64).reshape(-1, 2)
    h = size / 2.0
    xyxy = np.column_stack([c[:, 0] - h, c[:, 1] - h, c[:, 0] + h, c[:, 1] + h])
    return Detections(xyxy, scores=scores, class_ids=class_ids, data={k: np.asarray(v) for k, v in data.items()})


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)
