"""``run_rows`` (``rowsight rows``) and ``run_eval_rows`` on a folder and a video of rendered row images."""

from __future__ import annotations

import csv
import json
import math

import cv2
import numpy as np
import pytest

from rowsight.apps.rows import run_eval_rows, run_rows
from rowsight.core.errors import ConfigError, InputError
from rowsight.io.calibration import save_opencv_yaml
from tests.nav.test_croprows import CAM, render

HEADINGS_DEG = (0.0, 4.0, -6.0)
OFFSETS_M = (0.0, 0.1, -0.05)
COLUMNS = ["frame", "heading_rad", "offset_m", "confidence", "row_lost"]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("rows") / "imgs"
    d.mkdir()
    for i, (h, o) in enumerate(zip(HEADINGS_DEG, OFFSETS_M, strict=True)):
        cv2.imwrite(str(d / f"{i:03d}.png"), render(CAM, math.radians(h), o, seed=i))
    cv2.imwrite(str(d / "003.png"), render(CAM, rows=range(0)))  # bare soil: lost
    return d


@pytest.fixture(scope="module")
def calib(tmp_path_factory):
    p = tmp_path_factory.mktemp("calib") / "calib.yaml"
    save_opencv_yaml(CAM, p)
    return p


def _table(path):
    with path.open() as f:
        return list(csv.reader(f))


def test_csv_output_schema_and_values(folder, calib, tmp_path):
    out = tmp_path / "rows.csv"
    msg = run_rows(folder, out, camera_path=calib, temporal=False)  # unrelated images, not a drive
    assert "4 frames" in msg
    rows = _table(out)
    assert rows[0] == COLUMNS
    assert [int(r[0]) for r in rows[1:]] == [0, 1, 2, 3]
    for r, h, o in zip(rows[1:4], HEADINGS_DEG, OFFSETS_M, strict=True):
        assert float(r[1]) == pytest.approx(math.radians(h), abs=math.radians(1.0))
        assert float(r[2]) == pytest.approx(o, abs=0.03)
        assert 0 < float(r[3]) <= 1 and r[4] == "0"
    assert rows[4][4] == "1" and rows[4][1] == "nan" and float(rows[4][3]) == 0.0


def test_folder_output_rows_json_and_csv_with_camera(folder, calib, tmp_path):
    out = tmp_path / "out"
    run_rows(folder, out, camera_path=calib, temporal=False)
    data = json.loads((out / "rows.json").read_text())
    assert sorted(data) == ["000.png", "001.png", "002.png", "003.png"]
    assert data["003.png"] == []
    assert len(data["000.png"]) >= 3
    for pl in data["000.png"]:
        assert len(pl) >= 2 and all(len(p) == 2 and all(isinstance(x, float) for x in p) for p in pl)
    assert _table(out / "rows.csv")[0] == COLUMNS


def test_folder_output_without_camera_has_no_csv(folder, tmp_path):
    out = tmp_path / "out"
    msg = run_rows(folder, out)
    assert (out / "rows.json").is_file() and not (out / "rows.csv").exists()
    assert "no camera" in msg


def test_calibration_beside_the_source_is_used(folder, calib, tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for p in sorted(folder.iterdir())[:1]:
        (src / p.name).write_bytes(p.read_bytes())
    (src / "calib.yaml").write_bytes(calib.read_bytes())
    run_rows(src, tmp_path / "o.csv")
    assert _table(tmp_path / "o.csv")[1][4] == "0"


def test_csv_without_camera_is_one_line_error(folder, tmp_path):
    with pytest.raises(InputError, match="camera calibration") as e:
        run_rows(folder, tmp_path / "x.csv")
    assert "\n" not in str(e.value)


def test_video_source_keys(calib, tmp_path):
    video = tmp_path / "clip.avi"
    wr = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (640, 480))
    for i in range(3):
        wr.write(render(CAM, math.radians(2.0 * i), 0.0, seed=10 + i))
    wr.release()
    out = tmp_path / "v"
    run_rows(video, out, camera_path=calib, fps=10.0)
    data = json.loads((out / "rows.json").read_text())
    assert sorted(data) == ["clip.avi:000000", "clip.avi:000001", "clip.avi:000002"]
    assert [int(r[0]) for r in _table(out / "rows.csv")[1:]] == [0, 1, 2]


def test_unknown_detector_and_missing_source(folder, tmp_path):
    with pytest.raises(ConfigError, match="unknown row detector"):
        run_rows(folder, tmp_path / "o", detector="nope")
    with pytest.raises(InputError):
        run_rows(tmp_path / "missing", tmp_path / "o")


def test_comb_detector_and_config_file(folder, tmp_path):
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("row_detector:\n  croprows:\n    curve_window: 0.0\n")
    run_rows(folder, tmp_path / "a", config_path=cfg)
    run_rows(folder, tmp_path / "b", detector="comb")
    assert json.loads((tmp_path / "b" / "rows.json").read_text())["000.png"]
    cfg.write_text("row_detector:\n  croprows:\n    bogus: 1\n")
    with pytest.raises(ConfigError, match="bogus"):
        run_rows(folder, tmp_path / "c", config_path=cfg)


def tiny_crbd(tmp_path):
    """A one-image CRBD folder and a ``rows.json`` predicting its three rows exactly: ``(folder, rows.json)``."""
    crbd = tmp_path / "crbd"
    (crbd / "Images").mkdir(parents=True)
    (crbd / "GT data").mkdir()
    cv2.imwrite(str(crbd / "Images" / "crop_row_001.JPG"), np.zeros((240, 320, 3), np.uint8))
    v = np.arange(40, 240)
    d = np.linspace(20, 90, len(v))
    (crbd / "GT data" / "crop_row_001.crp").write_text("".join(f"-3.0\t{x:.4f}\n" for x in d))
    lines = [np.column_stack([160 - 3.0 + k * d, v]).tolist() for k in (-1, 0, 1)]
    pred = tmp_path / "rows.json"
    pred.write_text(json.dumps({"crop_row_001.JPG": lines}))
    return crbd, pred


def test_eval_rows_on_a_tiny_crbd(tmp_path):
    crbd, pred = tiny_crbd(tmp_path)
    res = run_eval_rows("crbd", crbd, pred, json_out=tmp_path / "m.json")
    assert res["crda"]["mean"] == pytest.approx(1.0)
    assert json.loads((tmp_path / "m.json").read_text())["crda"]["mean"] == pytest.approx(1.0)
    with pytest.raises(InputError, match="crbd"):
        run_eval_rows("nope", crbd, pred)  # type: ignore[arg-type]
