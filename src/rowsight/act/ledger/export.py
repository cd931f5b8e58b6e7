"""Export treatments as CSV or GeoJSON (one row / one Point feature per treatment), written atomically.

Positions are the treated plant's position from the ledger's plants table, in the local field frame
(metres; x along the rows, y across them) — not WGS84. The GeoJSON says so in its ``rowsight_crs``
member; GIS tools that assume longitude/latitude need a georeference of the field first.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from rowsight.act.ledger.base import Ledger
from rowsight.core.errors import InputError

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
    plants: dict[str, dict[int, Any]] = {}
    rows = []
    for run in sorted(runs.values(), key=lambda r: r.run_id):
        if run_id is not None and run.run_id != run_id:
            continue
        if run.field not in plants:
            plants[run.field] = {p.plant_id: p for p in ledger.plants(run.field)}
        for t in ledger.treatments(run_id=run.run_id):
            p = plants[run.field].get(t.plant_id)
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
    """Write *text* to a temporary file beside *path*, fsync it, then rename it over *path*."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def export_treatments(
    ledger: Ledger, out: str | Path, fmt: str = "csv", field: str | None = None, run_id: int | None = None
) -> Path:
    """Write the ledger's treatments to *out*.

    Args:
        ledger: an open ledger.
        out: the file to write; replaced atomically (a reader sees the old or the new file, never half).
        fmt: ``"csv"`` (header :data:`COLUMNS`) or ``"geojson"`` (a FeatureCollection of Points in the
            field frame, metres).
        field: only this field's treatments.
        run_id: only this run's treatments.

    Returns:
        The path written.
    """
    if fmt not in FORMATS:
        raise InputError(out, f"an export format, one of {', '.join(FORMATS)}", repr(fmt))
    rows = treatment_rows(ledger, field=field, run_id=run_id)
    path = Path(out)
    write_atomic(path, _csv_text(rows) if fmt == "csv" else _geojson_text(rows))
    return path
