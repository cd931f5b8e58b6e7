"""The command line: the README's commands work, and bad input gives one line and exit code 2."""

import json
import subprocess
import sys
from pathlib import Path

import pytest


def rowsight(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    out = subprocess.run([sys.executable, "-m", "rowsight", *map(str, args)], capture_output=True, text=True)
    if check and out.returncode != 0:
        raise AssertionError(f"rowsight {' '.join(map(str, args))} failed: {out.stderr}")
    return out


@pytest.fixture(scope="module")
def seq(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "seq"
    rowsight("simulate", "topdown", "--scenario", "back-and-forth", "--seed", "4", "--frames", "60", "--out", out)
    return out


def test_help_lists_the_commands():
    out = rowsight("--help")
    for cmd in ("simulate", "detect", "track", "spray", "eval", "ledger", "demo"):
        assert cmd in out.stdout


def test_simulate_writes_a_motchallenge_sequence(seq):
    for name in ("seqinfo.ini", "gt/gt.txt", "poses.csv", "odometry.csv", "plants.csv", "calib.yaml"):
        assert (seq / name).is_file(), name
    assert len(list((seq / "img1").glob("*.jpg"))) == 60


def test_simulate_a_random_look_with_motchallenge_ground_truth(tmp_path):
    import yaml

    from rowsight.io.mot import read_mot, read_seqinfo
    from rowsight.sim.topdown import random_look

    out = rowsight("simulate", "topdown", "--look", "random", "--look-seed", "6", "--seed", "1", "--frames", "3",
                   "--min-visibility", "0.3", "--out", tmp_path / "look6")
    assert "look 6:" in out.stdout
    cfg, info = random_look(6), read_seqinfo(tmp_path / "look6")
    assert (info.width_px, info.height_px, info.seq_length) == (cfg.width_px, cfg.height_px, 3)
    gt = read_mot(tmp_path / "look6" / "gt" / "gt.txt")
    assert len(gt) > 0 and gt.visibility.min() >= 0.3
    meta = yaml.safe_load((tmp_path / "look6" / "sim.yaml").read_text())
    assert (meta["look_seed"], meta["min_visibility"], meta["config"]["crop"]) == (6, 0.3, cfg.crop)


@pytest.mark.parametrize(
    "args, fragment",
    [
        (("--look", "fancy"), "default or random"),
        (("--min-visibility", "1.5"), "min-visibility"),
        (("--crop", "tomato"), "crop"),
    ],
)
def test_simulate_rejects_bad_look_options_in_one_line(tmp_path, args, fragment):
    out = rowsight("simulate", "topdown", *args, "--frames", "2", "--out", tmp_path / "o", check=False)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1 and fragment in out.stderr, out.stderr


def test_detect_writes_det_masks_and_overlay(seq, tmp_path):
    rowsight("detect", seq, "--out", tmp_path, "--masks", "--overlay")
    rows = (tmp_path / "det.txt").read_text().splitlines()
    assert rows and all(len(r.split(",")) == 10 and r.split(",")[1] == "-1" for r in rows)
    frames = {int(r.split(",")[0]) for r in rows}
    assert min(frames) >= 1 and max(frames) <= 60
    masks = sorted((tmp_path / "masks").glob("*.png"))
    assert len(masks) == 60 and masks[0].stem == "000001"
    assert (tmp_path / "overlay.mp4").stat().st_size > 0


def test_track_then_eval(seq, tmp_path):
    rowsight("track", seq, "--out", tmp_path / "t.txt")
    rows = (tmp_path / "t.txt").read_text().splitlines()
    assert rows and all(int(r.split(",")[1]) >= 1 for r in rows)
    out = rowsight("eval", "mot", "--gt", seq, "--tracks", tmp_path / "t.txt", "--json", tmp_path / "m.json")
    assert "HOTA" in out.stdout
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["seq"]["hota"] > 50 and m["seq"]["spray"]["sprayed_multiple"] == 0


def test_track_writes_visibility_and_takes_a_config(seq, tmp_path):
    rowsight("track", seq, "--out", tmp_path / "default.txt")
    vis = [float(r.split(",")[8]) for r in (tmp_path / "default.txt").read_text().splitlines()]
    assert vis and min(vis) >= 0.25 and max(vis) <= 1.0  # 9th column: the visible fraction
    (tmp_path / "c.yaml").write_text("tracker:\n  fieldmap:\n    report:\n      min_visibility: 0.9\n")
    rowsight("track", seq, "--out", tmp_path / "strict.txt", "--config", tmp_path / "c.yaml")
    strict = [float(r.split(",")[8]) for r in (tmp_path / "strict.txt").read_text().splitlines()]
    assert strict and min(strict) >= 0.9 and len(strict) < len(vis)
    (tmp_path / "bad.yaml").write_text("tracker:\n  fieldmap:\n    report:\n      min_visibilty: 0.9\n")
    out = rowsight("track", seq, "--out", tmp_path / "x.txt", "--config", tmp_path / "bad.yaml", check=False)
    assert out.returncode == 2 and "min_visibilty" in out.stderr and "known:" in out.stderr


def test_track_detector_option(seq, tmp_path):
    rowsight("track", seq, "--out", tmp_path / "veg.txt", "--detector", "vegetation")
    assert (tmp_path / "veg.txt").read_text().strip()
    out = rowsight("track", seq, "--out", tmp_path / "x.txt", "--detector", "bogus", check=False)
    assert out.returncode == 2 and "known: crops, onnx, vegetation" in out.stderr


def test_track_on_detections_alone(seq, tmp_path):
    rowsight("detect", seq, "--out", tmp_path / "det")
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "seqinfo.ini").write_text((seq / "seqinfo.ini").read_text())
    out = rowsight("track", bare, "--detections", tmp_path / "det" / "det.txt", "--odometry", seq / "odometry.csv",
                   "--out", tmp_path / "t.txt")
    assert "detections only" in out.stdout


def test_spray_export_and_check(seq, tmp_path):
    url = f"sqlite:///{tmp_path / 'l.db'}"
    rowsight("spray", seq, "--ledger", url, "--out", tmp_path / "spray")
    header = (tmp_path / "spray" / "valve_events.csv").read_text().splitlines()[0]
    assert header == "t_s,frame,nozzle,plant_id,action"
    rowsight("ledger", "export", "--ledger", url, "--out", tmp_path / "t.csv")
    assert (tmp_path / "t.csv").read_text().splitlines()[0].startswith("plant_id,kind,t_s,frame,x_field_m,y_field_m")
    rowsight("ledger", "export", "--ledger", url, "--out", tmp_path / "t.geojson", "--format", "geojson")
    assert json.loads((tmp_path / "t.geojson").read_text())["type"] == "FeatureCollection"
    assert "ok:" in rowsight("ledger", "check", "--ledger", url).stdout
    ev = rowsight("eval", "spray", "--gt", seq, "--events", tmp_path / "spray" / "valve_events.csv")
    assert "double-sprayed plants: 0" in ev.stdout
    assert "valve times: actual" in ev.stdout  # the simulated valves wrote when they really switched
    planned = rowsight("eval", "spray", "--gt", seq, "--events", tmp_path / "spray" / "valve_events.csv",
                       "--valve-times", "intended")
    assert "valve times: intended" in planned.stdout


def test_eval_mot_shows_merged_ids(tmp_path):
    seq = tmp_path / "seq"
    (seq / "gt").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=seq\nseqLength=12\nimWidth=640\nimHeight=480\n")
    # three plants passing through the view one after another, the tracker calling each of them 9
    rows = [(f, pid, 100 * pid) for pid in (1, 2, 3) for f in range(4 * pid - 3, 4 * pid + 1)]
    (seq / "gt" / "gt.txt").write_text("".join(f"{f},{pid},{x},100,40,40,1,1,1\n" for f, pid, x in rows))
    one_id = [f"{f},9,{x},100,40,40,1,-1,-1,-1" for f, _, x in rows]
    (tmp_path / "t.txt").write_text("\n".join(one_id) + "\n")
    out = rowsight("eval", "mot", "--gt", seq, "--tracks", tmp_path / "t.txt")
    header, row = out.stdout.splitlines()[:2]
    cells = dict(zip(header.split(), row.split(), strict=True))
    assert (cells["once"], cells["missed"], cells["merged"]) == ("1", "2", "1")  # one id treats one plant


@pytest.mark.slow
def test_demo_prints_and_reports_merged_ids(tmp_path):
    out = rowsight("demo", "--out", tmp_path, "--frames", "90")
    lines = [ln for ln in out.stdout.splitlines() if "HOTA" in ln]
    assert len(lines) == 3 and all("merged ids" in ln and "missed" in ln for ln in lines)
    assert "switching times" in out.stdout
    assert "<th>merged ids</th>" in (tmp_path / "report.html").read_text()
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["spray"]["valve_times"] == "actual"
    assert all("merged_ids" in t["spray"] for t in metrics["tracking"].values())


@pytest.mark.parametrize(
    "make, args, fragment",
    [
        (None, ("detect", "{tmp}/nope", "--out", "{tmp}/o"), "nope"),
        ("empty", ("detect", "{tmp}/empty", "--out", "{tmp}/o"), "expected image files"),
        ("badini", ("track", "{tmp}/badini", "--out", "{tmp}/o.txt"), "seqinfo.ini"),
        (None, ("track", "{seq}", "--tracker", "bogus", "--out", "{tmp}/o.txt"), "known: fieldmap, lettucetrack, sort"),
        (None, ("spray", "{seq}", "--ledger", "mysql://x", "--out", "{tmp}/o"), "mysql"),
        ("notmot", ("eval", "mot", "--gt", "{seq}", "--tracks", "{tmp}/notmot.txt"), "notmot.txt"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(seq, tmp_path, make, args, fragment):
    if make == "empty":
        (tmp_path / "empty").mkdir()
    elif make == "badini":
        d = tmp_path / "badini"
        (d / "img1").mkdir(parents=True)
        (d / "seqinfo.ini").write_text("[Sequence]\nname=x\nimWidth=wide\n")
    elif make == "notmot":
        (tmp_path / "notmot.txt").write_text("1,2,3\n")
    out = rowsight(*(a.format(tmp=tmp_path, seq=seq) for a in args), check=False)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and fragment in lines[0], out.stderr
    assert "Traceback" not in out.stderr


def test_debug_shows_the_traceback(tmp_path):
    out = rowsight("--debug", "detect", tmp_path / "nope", "--out", tmp_path / "o", check=False)
    assert out.returncode == 2 and "Traceback" in out.stderr
