"""Export treatments as CSV or GeoJSON (one row / one Point feature per treatment), written atomically.

Positions are the treated plant's position from the ledger's plants table, in the local field frame
(metres; x along the rows, y across them) — not WGS84. The GeoJSON says so in its ``rowsight_crs``
member; GIS tools that assume longitude/latitude need a georeference of the field first. Plant ids are
per run (see :mod:`rowsight.act.ledger.base`): ``(field, run_id, plant_id)`` names a plant.

A damaged ledger (a corrupt checkpoint, a treated plant missing) is exported as far as it can be, with its
:meth:`~rowsight.act.ledger.base.Ledger.check` problems returned as warnings (:func:`export_report`). A
write error names the user's file, never the temporary file beside it, and leaves no temporary file.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rowsight.act.ledger.base import Ledger
from rowsight.core.errors import InputError
from rowsight.core.files import write_text_atomic

FORMATS = ("csv", "geojson")

#: CSV columns, in order (and the GeoJSON feature properties).
COLUMNS: tuple[str, ...] = (
    "plant_id", "kind", "t_s", "frame", "x_field_m", "y_field_m", "radius_m", "class_id", "dose_ml", "nozzle",
    "status", "run_id", "run_name", "field", "x_robot_field_m", "y_robot_field_m", "yaw_robot_rad",
)

#: The GeoJSON's description of its coordinates.
FIELD_CRS: dict[str, Any] = {
    "type": "local",
    "frame": "field",
    "units": "m",
    "axes": "x along the rows, y across them",
    "note": "local field frame in metres, not WGS84 longitude/latitude",
}


def treatment_rows(ledger: Ledger, field: str | None = None, run_id: int | None = None) -> list[dict[str, Any]]:
    """One dict per treatment (keys :data:`COLUMNS`), ordered by frame, run, plant id and kind.

    A plant missing from the ledger (see :meth:`Ledger.check`) gives NaN position and radius, no class.
    """
    runs = {r.run_id: r for r in ledger.runs(field)}
    if run_id is not None and run_id not in runs:
        raise InputError(None, f"a run id of the ledger{'' if field is None else f' in field {field!r}'}",
                         str(run_id))
    rows = []
    for run in sorted(runs.values(), key=lambda r: r.run_id):
        if run_id is not None and run.run_id != run_id:
            continue
        own = {p.plant_id: p for p in ledger.plants(run.field, run_id=run.run_id)}
        for t in ledger.treatments(run_id=run.run_id):
            p = own.get(t.plant_id)
            rows.append({
                "plant_id": t.plant_id, "kind": t.kind, "t_s": t.t_s, "frame": t.frame,
                "x_field_m": p.x_field_m if p else math.nan, "y_field_m": p.y_field_m if p else math.nan,
                "radius_m": p.radius_m if p else math.nan, "class_id": p.class_id if p else None,
                "dose_ml": t.dose_ml, "nozzle": t.nozzle, "status": t.status, "run_id": t.run_id,
                "run_name": run.name, "field": run.field, "x_robot_field_m": t.x_robot_field_m,
                "y_robot_field_m": t.y_robot_field_m, "yaw_robot_rad": t.yaw_robot_rad,
            })
    rows.sort(key=lambda r: (r["frame"], r["run_id"], r["plant_id"], r["kind"]))
    return rows


def _csv_text(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else ("" if v is None else v))
                         for k, v in row.items()})
    return buf.getvalue()


def _geojson_text(rows: list[dict[str, Any]]) -> str:
    features = []
    for row in rows:
        x, y = row["x_field_m"], row["y_field_m"]
        geometry = None if math.isnan(x) or math.isnan(y) else {"type": "Point", "coordinates": [x, y]}
        props = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
        features.append({"type": "Feature", "geometry": geometry, "properties": props})
    doc = {"type": "FeatureCollection", "name": "rowsight treatments", "rowsight_crs": FIELD_CRS,
           "features": features}
    return json.dumps(doc, indent=1, allow_nan=False) + "\n"


def write_atomic(path: Path, text: str) -> None:
    """Write an export atomically (:func:`rowsight.core.files.write_text_atomic`)."""
    write_text_atomic(path, text, "the export")


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_report` wrote.

    Attributes:
        path: the file written.
        treatments: rows written (one per treatment).
        warnings: the ledger's :meth:`~rowsight.act.ledger.base.Ledger.check` problems (a corrupt checkpoint,
            a treated plant missing, …); the intact treatments were exported all the same.
    """

    path: Path
    treatments: int
    warnings: tuple[str, ...] = ()


def export_report(
    ledger: Ledger, out: str | Path, fmt: str = "csv", field: str | None = None, run_id: int | None = None,
    *, check: bool = True,
) -> ExportResult:
    """Write the ledger's treatments to *out* (see :func:`export_treatments`) and report its problems.

    Args:
        ledger: an open ledger (read-only is enough).
        out: the file to write; replaced atomically.
        fmt: ``"csv"`` or ``"geojson"``.
        field: only this field's treatments.
        run_id: only this run's treatments.
        check: run :meth:`Ledger.check` and return its problems as warnings.

    Raises:
        InputError: an unknown format, *out* is a directory, an unknown run id.
        RowsightError: the file cannot be written (one line naming *out*).
    """
    if fmt not in FORMATS:
        raise InputError(out, f"an export format, one of {', '.join(FORMATS)}", repr(fmt))
    path = Path(out)
    if path.is_dir():
        raise InputError(path, "a file to write the export to", "a directory")
    rows = treatment_rows(ledger, field=field, run_id=run_id)
    write_atomic(path, _csv_text(rows) if fmt == "csv" else _geojson_text(rows))
    warnings: tuple[str, ...] = ()
    if check:
        warnings = tuple(ledger.check().problems)
    return ExportResult(path, len(rows), warnings)


def export_treatments(
    ledger: Ledger, out: str | Path, fmt: str = "csv", field: str | None = None, run_id: int | None = None,
    on_warning: Callable[[str], None] | None = None,
) -> Path:
    """Write the ledger's treatments to *out*.

    Args:
        ledger: an open ledger.
        out: the file to write; replaced atomically (a reader sees the old or the new file, never half).
        fmt: ``"csv"`` (header :data:`COLUMNS`) or ``"geojson"`` (a FeatureCollection of Points in the
            field frame, metres).
        field: only this field's treatments.
        run_id: only this run's treatments.
        on_warning: called with each problem :meth:`Ledger.check` finds (the export goes on); None skips
            the check.

    Returns:
        The path written.
    """
    res = export_report(ledger, out, fmt=fmt, field=field, run_id=run_id, check=on_warning is not None)
    if on_warning is not None:
        for line in res.warnings:
            on_warning(line)
    return res.path
