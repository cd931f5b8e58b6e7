"""The files a fertilizing run writes (``rowsight fertilize SOURCE --out RUN``) and their reader: one home.

``RUN/plants.csv`` — every plant characterised, one row per plant per frame, appended and fsync'd frame by
frame (a run killed mid-strip keeps what it measured)::

    frame,stem,plant_id,class,x_arm_m,y_arm_m,z_arm_m,radius_m,radius_sd_m,centre_sd_m,x_field_m,y_field_m,
    height_m,ndvi,ndvi_source,needs,complete

``plant_id`` is the run's plant (the same id at every stop that saw it); ``x_arm_m, y_arm_m`` are the paper's
(X, Y): the plant centre in the arm's base frame at that frame's stop; ``complete`` = 1 when the plant's
mask is clear of the image border (a cut plant is measured but never treated from that frame).

``RUN/treatments.csv`` — every plant fertilized, from the ledger (the durable record), rewritten at the end
of every invocation: ``plant_id,frame,status,dose_ml,x_field_m,y_field_m,radius_m,t_s``.

``RUN/trajectories.csv`` — the arm's joint trajectories and nozzle path, appended per plant:
``frame,plant_id,t_s,valve_open,x_arm_m,y_arm_m,z_arm_m,q0_rad,…``.

``RUN/plan.json`` — per stop, the targets in their order and every excluded plant with its reason.
``RUN/run.json`` — the summary: frames, timings, the NDVI source and the map registration, the settings.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rowsight.core.errors import InputError
from rowsight.core.files import write_text_atomic
from rowsight.io.jsonfiles import read_json

PLANTS_FILE, TREATMENTS_FILE, TRAJECTORIES_FILE = "plants.csv", "treatments.csv", "trajectories.csv"
PLAN_FILE, RUN_FILE = "plan.json", "run.json"
RUN_FORMAT, PLAN_FORMAT, VERSION = "rowsight-fertilize-run", "rowsight-fertilize-plan", 1
PLANT_COLUMNS: tuple[str, ...] = (
    "frame", "stem", "plant_id", "class", "x_arm_m", "y_arm_m", "z_arm_m", "radius_m", "radius_sd_m",
    "centre_sd_m", "x_field_m", "y_field_m", "height_m", "ndvi", "ndvi_source", "needs", "complete",
)
TREATMENT_COLUMNS: tuple[str, ...] = (
    "plant_id", "frame", "status", "dose_ml", "x_field_m", "y_field_m", "radius_m", "t_s",
)
_INT_COLUMNS = {"frame", "plant_id", "needs", "complete"}
_STR_COLUMNS = {"stem", "class", "ndvi_source", "status"}
#: Largest CSV read, bytes.
MAX_CSV_BYTES = 256 * 1024 * 1024


@dataclass(frozen=True)
class RunObservation:
    """One row of ``plants.csv``: a plant as the run measured it in one frame."""

    frame: int
    stem: str
    plant_id: int
    cls: str
    xyz_arm_m: tuple[float, float, float]
    radius_m: float
    radius_sd_m: float
    centre_sd_m: float
    xy_field_m: tuple[float, float]
    height_m: float
    ndvi: float
    ndvi_source: str
    needs: bool
    complete: bool


@dataclass(frozen=True)
class RunTreatment:
    """One row of ``treatments.csv``: a plant the run fertilized (or claimed and failed)."""

    plant_id: int
    frame: int
    status: str
    dose_ml: float
    xy_field_m: tuple[float, float]
    radius_m: float
    t_s: float


@dataclass(frozen=True)
class FertilizeRunRecord:
    """A fertilizing run read back (:func:`read_fertilize_run`)."""

    path: Path
    observations: tuple[RunObservation, ...]
    treatments: tuple[RunTreatment, ...]
    summary: Mapping[str, Any]


def _fsync_append(path: Path, text: str) -> None:
    with open(path, "a", encoding="utf-8", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def _csv_text(columns: Sequence[str], rows: Sequence[Mapping[str, Any]], header: bool) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n", extrasaction="raise")
    if header:
        w.writeheader()
    for r in rows:
        w.writerow({k: _fmt(r.get(k, "")) for k in columns})
    return buf.getvalue()


def _fmt(v: Any) -> Any:
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return "nan" if not np.isfinite(v) else f"{float(v):.6f}"
    return v


def append_observations(run_dir: str | Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """Append one frame's plants to ``plants.csv`` (header first when the file is new), fsync'd."""
    path = Path(run_dir) / PLANTS_FILE
    _fsync_append(path, _csv_text(PLANT_COLUMNS, rows, header=not path.exists() or path.stat().st_size == 0))


def append_trajectory(run_dir: str | Path, columns: Sequence[str], rows: Sequence[Sequence[float]]) -> None:
    """Append one plant's samples to ``trajectories.csv`` (*columns* as its header when the file is new)."""
    path = Path(run_dir) / TRAJECTORIES_FILE
    new = not path.exists() or path.stat().st_size == 0
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if new:
        w.writerow(columns)
    for r in rows:
        if len(r) != len(columns):
            raise InputError(path, f"{len(columns)} values per trajectory row", f"{len(r)}")
        w.writerow([_fmt(v) for v in r])
    _fsync_append(path, buf.getvalue())


def write_treatments(run_dir: str | Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Rewrite ``treatments.csv`` (atomically) from the ledger's treatments."""
    return write_text_atomic(Path(run_dir) / TREATMENTS_FILE, _csv_text(TREATMENT_COLUMNS, rows, header=True),
                             "the treatments file")


def write_plan(run_dir: str | Path, stops: Sequence[Mapping[str, Any]]) -> Path:
    doc = {"format": PLAN_FORMAT, "version": VERSION, "stops": list(stops)}
    return write_text_atomic(Path(run_dir) / PLAN_FILE, json.dumps(doc, indent=1, allow_nan=False) + "\n",
                             "the plan")


def write_summary(run_dir: str | Path, summary: Mapping[str, Any]) -> Path:
    doc = {"format": RUN_FORMAT, "version": VERSION, **summary}
    return write_text_atomic(Path(run_dir) / RUN_FILE, json.dumps(doc, indent=1) + "\n", "the run summary")


def forget_run(run_dir: str | Path) -> None:
    """Remove the files of an earlier run in *run_dir* (a fresh run: the ledger starts clean too)."""
    for name in (PLANTS_FILE, TREATMENTS_FILE, TRAJECTORIES_FILE, PLAN_FILE, RUN_FILE):
        (Path(run_dir) / name).unlink(missing_ok=True)


def _read_csv(path: Path, columns: Sequence[str]) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    if path.stat().st_size > MAX_CSV_BYTES:
        raise InputError(path, f"a file of at most {MAX_CSV_BYTES} bytes", f"{path.stat().st_size} bytes")
    with open(path, encoding="utf-8", newline="") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != tuple(columns):
            raise InputError(path, "columns " + ",".join(columns), ",".join(reader.fieldnames or ()) or "no header")
        rows = list(reader)
    out = []
    for n, row in enumerate(rows):
        try:
            out.append({k: (v if k in _STR_COLUMNS else int(v) if k in _INT_COLUMNS else float(v))
                        for k, v in row.items()})
        except (TypeError, ValueError):
            if n == len(rows) - 1:  # a line cut by a crash mid-write can only be the last one
                break
            raise InputError(path, f"numbers on line {n + 2}", ",".join(str(v) for v in row.values())) from None
    return out


def read_fertilize_run(run_dir: str | Path) -> FertilizeRunRecord:
    """Read a run folder written by :func:`rowsight.apps.fertilize.run_fertilize`.

    Raises:
        InputError: No ``run.json`` (not a fertilizing run), or a file that is not in the format above.
    """
    root = Path(run_dir)
    summary = read_json(root / RUN_FILE, "a fertilize run summary (run.json)")
    if not isinstance(summary, dict) or summary.get("format") != RUN_FORMAT:
        raise InputError(root / RUN_FILE, f"format {RUN_FORMAT!r}", repr(summary.get("format")
                         if isinstance(summary, dict) else type(summary).__name__))
    obs = tuple(
        RunObservation(r["frame"], r["stem"], r["plant_id"], r["class"], (r["x_arm_m"], r["y_arm_m"], r["z_arm_m"]),
                       r["radius_m"], r["radius_sd_m"], r["centre_sd_m"], (r["x_field_m"], r["y_field_m"]),
                       r["height_m"], r["ndvi"], r["ndvi_source"], bool(r["needs"]), bool(r["complete"]))
        for r in _read_csv(root / PLANTS_FILE, PLANT_COLUMNS)
    )
    treat = tuple(
        RunTreatment(r["plant_id"], r["frame"], r["status"], r["dose_ml"], (r["x_field_m"], r["y_field_m"]),
                     r["radius_m"], r["t_s"])
        for r in _read_csv(root / TREATMENTS_FILE, TREATMENT_COLUMNS)
    )
    return FertilizeRunRecord(root, obs, treat, summary)
