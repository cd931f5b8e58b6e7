"""Bounded JSON reading for every rowsight folder format: one home for ``read_json`` and the versioned header.

A scene or run folder starts with a JSON document that names its format and version (``scene.json``,
``run.json``, ``plan.json``…). Every reader reads it here: the size is bounded, a syntax error is one line
naming the file, and a document of another format or version is refused before any of it is used.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rowsight.core.config import YamlLimitError, read_text_limited
from rowsight.core.errors import InputError

#: Largest JSON document read, bytes.
MAX_JSON_BYTES = 8 * 1024 * 1024


def read_json(path: Path, what: str) -> Any:
    """A JSON file of at most :data:`MAX_JSON_BYTES`; every failure is one :class:`InputError` naming *path*."""
    try:
        text = read_text_limited(path, MAX_JSON_BYTES)
    except FileNotFoundError:
        raise InputError(path, what, "no such file") from None
    except OSError as exc:
        raise InputError(path, what, exc.strerror or type(exc).__name__) from None
    except YamlLimitError:
        raise InputError(path, f"{what} of at most {MAX_JSON_BYTES} bytes", "a larger file") from None
    try:
        return json.loads(text, parse_constant=lambda c: math.nan)
    except json.JSONDecodeError as exc:
        raise InputError(path, f"{what} (valid JSON)", f"a syntax error at line {exc.lineno}") from None


def read_scene_header(path: str | Path, fmt: str, version: int) -> tuple[Path, Path, Mapping[str, Any], int | None]:
    """A scene folder's ``scene.json`` (*path* is the folder or the file), checked for *fmt* and *version*.

    Returns:
        ``(folder, scene.json path, the document, its seed or None)``.

    Raises:
        InputError: No such file, not JSON, another format or version, a seed that is not a non-negative int.
    """
    p = Path(path)
    folder = p.parent if p.name == "scene.json" else p
    src = folder / "scene.json"
    doc = read_json(src, f"a {fmt} scene.json")
    if not isinstance(doc, Mapping) or doc.get("format") != fmt:
        got = repr(doc.get("format"))[:60] if isinstance(doc, Mapping) else type(doc).__name__
        raise InputError(src, f"format '{fmt}'", got)
    if doc.get("version") != version:
        raise InputError(src, f"version {version}", repr(doc.get("version"))[:40])
    seed = doc.get("seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool) or seed < 0):
        raise InputError(src, "'seed': a non-negative integer or null", repr(seed)[:40])
    return folder, src, doc, seed
