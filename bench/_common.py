"""Shared output plumbing of the benchmark scripts."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def emit(text: str, markdown: Path | None = None, json_path: Path | None = None, data: Any = None) -> None:
    """Print the result table and, when asked, write it as Markdown and the raw results as JSON."""
    print(text)
    if markdown:
        markdown.parent.mkdir(parents=True, exist_ok=True)
        markdown.write_text(text + "\n")
    if json_path:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(data, indent=1))


def parse_sets(items: list[str]) -> dict[str, object]:
    """``KEY=VALUE`` command-line overrides (values parsed as YAML: numbers, lists, null, …)."""
    from rowsight.core.config import parse_key_values

    return parse_key_values(items, "--set")


def seeds_arg(text: str) -> list[int]:
    """``"0-29"``, ``"3"`` or ``"0-4,10,20-22"`` → the seeds (an argparse ``type``)."""
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
    return out


def pin_to_cpu(cpu: int):
    """A ``preexec_fn`` that pins a child process to the *cpu*-th CPU this process may use (modulo their count)."""
    import os

    def pin() -> None:
        if hasattr(os, "sched_setaffinity"):
            cpus = sorted(os.sched_getaffinity(0))
            os.sched_setaffinity(0, {cpus[cpu % len(cpus)]})
    return pin


def run_pinned(cmd: list[str], cpu: int, what: str = "") -> None:
    """Run the command *cmd* pinned to the *cpu*-th CPU (:func:`pin_to_cpu`) with single-threaded OpenMP and
    OpenCV; exit with its command line and the end of its stderr if it fails (*what*: a prefix for the message)."""
    import os
    import subprocess

    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENCV_FOR_THREADS_NUM": "1"}
    proc = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=pin_to_cpu(cpu), env=env, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"{what + ': ' if what else ''}{' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
