"""Treatment export: CSV and GeoJSON contents (plant positions from the plants table), atomic writes."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import pytest

from rowsight.act.ledger import Ledger, PlantRecord, export_treatments, open_ledger
from rowsight.act.ledger import export as export_mod
from rowsight.core.errors import InputError, RowsightError
from tests.act.conftest import claim, frame_commit, plant, spray


@pytest.fixture
def ledger(ledger_url: str):
    """north: plants 1 and 2 claimed for spray (1 sprayed); south: its own plant 1, claimed to fertilize."""
    with open_ledger(ledger_url) as led:
        n = led.open_run("pass-1", field="north").run_id
        led.commit(frame_commit(n, 0, plants=(plant(1), plant(2)), claims=(claim(n, 1, 0), claim(n, 2, 0, nozzle=1))))
        led.commit(spray(n, 1, 1))
        s = led.open_run("pass-1", field="south").run_id
        led.commit(frame_commit(s, 3, plants=(PlantRecord(1, 5.0, 2.25, 0.1, 2, 3, 3, 0.3, 0.3),),
                                claims=(claim(s, 1, 3, kind="fertilize"),)))
        yield led


def test_csv_has_one_row_per_treatment_with_the_plant_position(ledger: Ledger, tmp_path: Path) -> None:
    out = export_treatments(ledger, tmp_path / "t.csv")
    with out.open(newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames or ()) == export_mod.COLUMNS
        rows = list(reader)
    got = [(r["field"], r["plant_id"], r["kind"], r["frame"], float(r["x_field_m"]), float(r["y_field_m"]),
            r["status"], r["nozzle"], float(r["dose_ml"]), r["run_name"]) for r in rows]
    assert got == [
        ("north", "1", "spray", "0", 0.3, 0.75, "sprayed", "0", 1.5, "pass-1"),
        ("north", "2", "spray", "0", 0.6, 0.75, "planned", "1", 1.5, "pass-1"),
        ("south", "1", "fertilize", "3", 5.0, 2.25, "planned", "0", 1.5, "pass-1"),
    ]
    assert float(rows[2]["t_s"]) == pytest.approx(0.3)
    with export_treatments(ledger, tmp_path / "n.csv", field="north").open(newline="") as f:
        north = list(csv.DictReader(f))
    assert [r["plant_id"] for r in north] == ["1", "2"]


def test_geojson_points_in_the_field_frame(ledger: Ledger, tmp_path: Path) -> None:
    south_run = next(r.run_id for r in ledger.runs("south"))
    out = export_treatments(ledger, tmp_path / "t.geojson", fmt="geojson", run_id=south_run)
    doc = json.loads(out.read_text())
    assert doc["type"] == "FeatureCollection"
    assert doc["rowsight_crs"]["units"] == "m" and "not WGS84" in doc["rowsight_crs"]["note"]
    (feature,) = doc["features"]
    assert feature["geometry"] == {"type": "Point", "coordinates": [5.0, 2.25]}
    props = feature["properties"]
    assert (props["plant_id"], props["kind"], props["frame"], props["status"], props["field"]) == (
        1, "fertilize", 3, "planned", "south")
    assert props["x_field_m"] == 5.0 and props["class_id"] == 2 and props["run_id"] == south_run


def test_export_replaces_atomically_and_a_failed_write_keeps_the_old_file(
    ledger: Ledger, tmp_path: Path, monkeypatch
) -> None:
    folder = tmp_path / "exports"
    folder.mkdir()
    out = folder / "t.csv"
    out.write_text("old\n")
    export_treatments(ledger, out)
    assert out.read_text().startswith("plant_id,kind,")
    assert sorted(os.listdir(folder)) == ["t.csv"]  # no temporary left

    def broken_fsync(fd: int) -> None:
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "fsync", broken_fsync)
    before = out.read_bytes()
    with pytest.raises(RowsightError, match="No space left on device") as info:
        export_treatments(ledger, out, fmt="geojson")
    assert str(info.value).startswith(f"{out}: ") and ".tmp" not in str(info.value)
    assert out.read_bytes() == before and sorted(os.listdir(folder)) == ["t.csv"]


def test_bad_format_and_unknown_run(ledger: Ledger, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="csv, geojson"):
        export_treatments(ledger, tmp_path / "t.kml", fmt="kml")
    with pytest.raises(InputError, match="run id"):
        export_treatments(ledger, tmp_path / "t.csv", run_id=99)
    assert not (tmp_path / "t.csv").exists()
