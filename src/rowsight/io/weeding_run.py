"""The files a weeding run writes (``rowsight weed SCENE --out RUN``) and their reader: one home for the format.

``RUN/plan.json`` — what perception found and what the planner decided::

    {"format": "rowsight-weeding-plan", "version": 1, "scene": "...", "frame": "gantry", "strategy": "...",
     "plants":   [{"plant_id", "class": "crop"|"weed", "p_crop", "xyz_m": [x, y, z], "centroid_px": [u, v],
                   "box_px": [x1, y1, x2, y2], "min_diameter_m", "max_diameter_m", "area_m2", "height_m"}],
     "targets":  [{"target_id", "plant_id", "order", "pick_xyz_m": [x, y, z], "bin"}],
     "excluded": [{"plant_id", "reason"}],
     "keep_out": [{"plant_id", "box_xy_m": [x1, y1, x2, y2], "z_max_m"}],
     "estimated_s": {"<strategy>": seconds, ...}}

``RUN/cycle.json`` — what the weeding cycle did::

    {"format": "rowsight-weeding-cycle", "version": 1, "total_s", "message",
     "targets": [{"target_id", "plant_id", "state", "reason"}],
     "grasps":  [{"target_id", "plant_id", "xyz_m": [x, y, z], "t_s"}]}

``RUN/path.csv`` — the tool tip's path, sampled in time: ``t_s,x_m,y_m,z_m,gripper_closed``.

``RUN/grasps.jsonl`` — one line per closing of the jaws, appended and fsync'd as it happens
(``{"target_id", "plant_id", "xyz_m", "t_s", "invocation"}``), so a process killed mid-patch loses none: a
resumed run's ``cycle.json`` lists every grasp of every invocation from it.

Positions are in the gantry frame (metres; origin at the workspace corner on the nominal soil plane, z up);
times in seconds from the start of the cycle.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.core.files import write_text_atomic
from rowsight.io.jsonfiles import read_json

PLAN_FILE, CYCLE_FILE, PATH_FILE, GRASP_LOG = "plan.json", "cycle.json", "path.csv", "grasps.jsonl"
PLAN_FORMAT, CYCLE_FORMAT, VERSION = "rowsight-weeding-plan", "rowsight-weeding-cycle", 1
PATH_COLUMNS = ("t_s", "x_m", "y_m", "z_m", "gripper_closed")


@dataclass(frozen=True)
class RunPlant:
    """A plant as the run saw it (``plan.json``'s ``plants``)."""

    plant_id: int
    cls: str
    p_crop: float
    xyz_m: tuple[float, float, float]
    max_diameter_m: float
    height_m: float


@dataclass(frozen=True)
class RunGrasp:
    """One closing of the gripper (``cycle.json``'s ``grasps``)."""

    target_id: int
    plant_id: int
    xyz_m: tuple[float, float, float]
    t_s: float


@dataclass(frozen=True)
class WeedingRunRecord:
    """A weeding run read back.

    Attributes:
        path: The run folder.
        plants: What perception reported.
        excluded: ``(plant_id, reason)`` of every weed the planner left out.
        grasps: Every grasp, in time order.
        path_txyz: ``(N, 4)`` tool path samples ``(t_s, x_m, y_m, z_m)``; ``(0, 4)`` when the cycle did not run.
        total_s: Duration of the cycle, seconds (0 when it did not run).
        states: ``(target_id, plant_id, state, reason)`` per target.
        message: The cycle's last word to the operator.
    """

    path: Path
    plants: tuple[RunPlant, ...]
    excluded: tuple[tuple[int, str], ...]
    grasps: tuple[RunGrasp, ...]
    path_txyz: NDArray[np.float64]
    total_s: float
    states: tuple[tuple[int, int, str, str], ...]
    message: str


def _load(path: Path, fmt: str) -> dict[str, Any]:
    data = read_json(path, f"a {fmt} file (written by rowsight weed)")
    if not isinstance(data, dict) or data.get("format") != fmt:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise InputError(path, f"format {fmt!r}", repr(got))
    if data.get("version") != VERSION:
        raise InputError(path, f"version {VERSION}", repr(data.get("version")))
    return data


def _xyz(path: Path, what: str, value: Any) -> tuple[float, float, float]:
    try:
        x, y, z = (float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(path, f"{what} as [x, y, z] metres", repr(value)) from None
    return x, y, z


def _items(path: Path, data: Mapping[str, Any], key: str) -> list[Mapping[str, Any]]:
    items = data.get(key, [])
    if not isinstance(items, list) or not all(isinstance(i, Mapping) for i in items):
        raise InputError(path, f"{key!r} as a list of objects", type(items).__name__)
    return items


def _plants(path: Path, data: Mapping[str, Any]) -> tuple[RunPlant, ...]:
    out = []
    for p in _items(path, data, "plants"):
        try:
            out.append(RunPlant(int(p["plant_id"]), str(p["class"]), float(p["p_crop"]),
                                _xyz(path, "plants xyz_m", p["xyz_m"]), float(p["max_diameter_m"]),
                                float(p["height_m"]) if p.get("height_m") is not None else float("nan")))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(path, "plants with plant_id, class, p_crop, xyz_m, max_diameter_m", repr(exc)) from None
    return tuple(out)


def _read_path(path: Path) -> NDArray[np.float64]:
    """``path.csv``'s rows ``(N, 5)`` ``(t_s, x, y, z, gripper_closed)``; ``(0, 5)`` when there is none."""
    if not path.is_file():
        return np.zeros((0, 5))
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None or tuple(header) != PATH_COLUMNS:
            raise InputError(path, f"columns {','.join(PATH_COLUMNS)}", ",".join(header or []))
        try:
            rows = [[float(v) for v in r[:5]] for r in reader if r]
        except ValueError as exc:
            raise InputError(path, "numbers", str(exc)) from None
    return np.asarray(rows, dtype=np.float64).reshape(-1, 5)


def read_weeding_run(run_dir: str | Path) -> WeedingRunRecord:
    """Read ``plan.json`` (required), ``cycle.json`` and ``path.csv`` (absent: the cycle did not run)."""
    run = Path(run_dir)
    plan = _load(run / PLAN_FILE, PLAN_FORMAT)
    plants = _plants(run / PLAN_FILE, plan)
    excluded = tuple((int(e["plant_id"]), str(e["reason"])) for e in _items(run / PLAN_FILE, plan, "excluded"))
    grasps: tuple[RunGrasp, ...] = ()
    states: tuple[tuple[int, int, str, str], ...] = ()
    total_s, message = 0.0, "the cycle did not run (no cycle.json)"
    if (run / CYCLE_FILE).is_file():
        cyc = _load(run / CYCLE_FILE, CYCLE_FORMAT)
        try:
            grasps = tuple(RunGrasp(int(g["target_id"]), int(g["plant_id"]), _xyz(run / CYCLE_FILE, "grasps xyz_m",
                                                                                   g["xyz_m"]), float(g["t_s"]))
                           for g in _items(run / CYCLE_FILE, cyc, "grasps"))
            states = tuple((int(t["target_id"]), int(t["plant_id"]), str(t["state"]), str(t.get("reason", "")))
                           for t in _items(run / CYCLE_FILE, cyc, "targets"))
            total_s = float(cyc["total_s"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(run / CYCLE_FILE, "grasps, targets and total_s", repr(exc)) from None
        message = str(cyc.get("message", ""))
    return WeedingRunRecord(run, plants, excluded, grasps, _read_path(run / PATH_FILE)[:, :4], total_s, states,
                            message)


def keep_out_top_m(keep_out: Mapping[str, Any]) -> NDArray[np.float64]:
    """The top face of one ``plan.json`` keep-out (``box_xy_m`` at ``z_max_m``): ``(4, 3)`` corners in the
    gantry frame, metres, in order around the face (for drawing it through the top camera)."""
    x1, y1, x2, y2 = (float(v) for v in keep_out["box_xy_m"])
    z = float(keep_out["z_max_m"])
    return np.array([[x1, y1, z], [x2, y1, z], [x2, y2, z], [x1, y2, z]])


def write_plan(run_dir: str | Path, plan: Mapping[str, Any]) -> Path:
    """Write ``plan.json`` (atomically) with its format and version stamped in."""
    path = Path(run_dir) / PLAN_FILE
    write_text_atomic(path, json.dumps({"format": PLAN_FORMAT, "version": VERSION, **plan}, indent=1))
    return path


def write_cycle(run_dir: str | Path, cycle: Mapping[str, Any], path_rows: Sequence[Sequence[float]]) -> Path:
    """Write ``cycle.json`` and ``path.csv`` (atomically); *path_rows* are ``(t_s, x, y, z, gripper_closed)``."""
    run = Path(run_dir)
    write_text_atomic(run / CYCLE_FILE, json.dumps({"format": CYCLE_FORMAT, "version": VERSION, **cycle}, indent=1))
    lines = [",".join(PATH_COLUMNS)]
    lines += [f"{r[0]:.4f},{r[1]:.5f},{r[2]:.5f},{r[3]:.5f},{int(bool(r[4]))}" for r in path_rows]
    write_text_atomic(run / PATH_FILE, "\n".join(lines) + "\n")
    return run / CYCLE_FILE


def previous_end(run_dir: str | Path) -> tuple[float, int]:
    """Where earlier invocations of a run left off: ``(end time s, invocations)``.

    From ``cycle.json`` when the last invocation finished; else, after a crash, the latest logged grasp (a
    lower bound of its end: its moves after that grasp were not recorded); ``(0, 0)`` for a fresh run.
    """
    run = Path(run_dir)
    if (run / CYCLE_FILE).is_file():
        prev = _load(run / CYCLE_FILE, CYCLE_FORMAT)
        return float(prev.get("total_s", 0.0)), int(prev.get("invocations", 1))
    log = read_grasp_log(run)
    if log:
        return max(float(g["t_s"]) for g in log), max(int(g.get("invocation", 1)) for g in log)
    return 0.0, 0


def forget_run(run_dir: str | Path) -> None:
    """Remove a finished or killed run's cycle files (a fresh run in the same folder starts clean)."""
    for name in (CYCLE_FILE, PATH_FILE, GRASP_LOG):
        (Path(run_dir) / name).unlink(missing_ok=True)


def merge_with_previous(run_dir: str | Path, cycle: Mapping[str, Any], path_rows: Sequence[Sequence[float]],
                        t0_s: float, invocation: int) -> tuple[dict[str, Any], list[list[float]]]:
    """This invocation's cycle joined to the earlier ones of the run (times shifted by *t0_s*).

    ``grasps`` are every line of ``grasps.jsonl`` (all invocations, killed ones included); ``total_s`` is
    *t0_s* plus this invocation's; the earlier path rows stay in front of this invocation's (shifted).
    """
    run = Path(run_dir)
    merged = dict(cycle)
    merged["grasps"] = read_grasp_log(run)
    merged["total_s"] = t0_s + float(cycle["total_s"])
    merged["invocations"] = invocation
    old_rows = _read_path(run / PATH_FILE).tolist()  # all five columns, the gripper's included
    return merged, old_rows + [[float(r[0]) + t0_s, *map(float, r[1:])] for r in path_rows]


def append_grasp(run_dir: str | Path, record: Mapping[str, Any]) -> None:
    """Append one grasp to ``grasps.jsonl`` and make it durable (flush and fsync) before returning."""
    import os

    path = Path(run_dir) / GRASP_LOG
    with path.open("a", encoding="utf-8") as f:
        f.write(json.dumps(dict(record)) + "\n")
        f.flush()
        os.fsync(f.fileno())


def read_grasp_log(run_dir: str | Path) -> list[dict[str, Any]]:
    """Every grasp logged in ``grasps.jsonl`` (empty when there is none); a torn last line is ignored.

    Raises:
        InputError: A line before the last one that is not a grasp record.
    """
    path = Path(run_dir) / GRASP_LOG
    if not path.is_file():
        return []
    lines = path.read_text(encoding="utf-8").splitlines()
    out: list[dict[str, Any]] = []
    for k, line in enumerate(lines):
        try:
            rec = json.loads(line)
            _xyz(path, "grasps xyz_m", rec["xyz_m"])
            float(rec["t_s"]), int(rec["plant_id"])
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            if k == len(lines) - 1:  # the write a crash cut short
                break
            raise InputError(path, "one grasp record per line", f"line {k + 1}: {line[:60]!r}") from None
        out.append(rec)
    return out
