"""Shared plumbing for the application pipelines: progress callbacks and run summaries."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

Progress = Callable[[int, int | None], None]
"""Called as ``progress(done, total)`` after each unit of work (total ``None`` when unknown)."""


def no_progress(done: int, total: int | None) -> None:
    return None


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, Path):
        return str(v)
    return v


def write_json(path: str | Path, data: dict[str, Any]) -> None:
    """Write *data* as pretty JSON atomically (NaN → null, numpy scalars → Python)."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(json.dumps(_plain(data), indent=2, sort_keys=False) + "\n")
    tmp.replace(p)
