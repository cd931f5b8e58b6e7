"""``--report PATH`` of every ``rowsight eval`` command on tiny inputs built here: the page is written, opens
offline (nothing fetched), shows the metrics the command wrote to JSON, has plots and the command line.

The scene-based commands (fertilize, weeding) are in ``test_eval_report_scenes.py``."""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from rowsight import __version__
from rowsight.act.spray import SprayPlanner, default_boom
from rowsight.cli.main import app
from rowsight.core.trajectory import Trajectory
from rowsight.eval.nav import write_nav_table
from rowsight.io.tum import write_tum
from rowsight.viz.plots import grouped_bar_chart, histogram_chart, stacked_bar_chart, timeline_chart
from tests.act.test_spray_harness import row_plants, run_planner, speed_profile
from tests.apps.test_rows_app import tiny_crbd
from tests.eval.test_spray_eval import _write_run as write_spray_run

#: A reference to anything outside the page (a CDN script, a stylesheet, a remote image).
EXTERNAL = re.compile(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//""", re.IGNORECASE)


def invoke(*args: object) -> str:
    """Run ``rowsight ARGS`` in this process; returns stdout (fails the test on a non-zero exit)."""
    res = CliRunner().invoke(app, [str(a) for a in args])
    assert res.exit_code == 0, f"rowsight {' '.join(map(str, args))}: {res.output} {res.exception!r}"
    return res.output


def check_report(path: Path, command: tuple[str, ...], expected: list[str]) -> str:
    """The page exists, is self-contained, has at least one plot, the *expected* strings and the command."""
    page = path.read_text()
    assert page.startswith("<!doctype html>") and page.rstrip().endswith("</html>")
    assert not EXTERNAL.search(page) and "<link" not in page and "<script" not in page
    assert page.count("<svg") >= 1
    for text in expected:
        assert text in page, f"{text!r} not in the report"
    assert f"rowsight {' '.join(command)}" in page and f"rowsight {__version__}" in page
    for svg in re.findall(r"<svg.*?</svg>", page, flags=re.DOTALL):
        ET.fromstring(svg)  # every chart is well-formed SVG
    return page


# ------------------------------------------------------------------------------------------- builders
def mot_case(tmp: Path) -> tuple[tuple[str, ...], Callable[[dict], list[str]]]:
    """Three plants through the view; the tracker keeps two, and gives the third two ids."""
    seq = tmp / "seq"
    (seq / "gt").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=seq\nseqLength=12\nimWidth=640\nimHeight=480\n")
    rows = [(f, pid, 100 * pid) for pid in (1, 2, 3) for f in range(4 * pid - 3, 4 * pid + 1)]
    (seq / "gt" / "gt.txt").write_text("".join(f"{f},{pid},{x},100,40,40,1,1,1\n" for f, pid, x in rows))
    ids = {1: 1, 2: 2, 3: 3}
    tr = [f"{f},{ids[pid] if f < 11 else 7},{x + 2},101,40,40,1,-1,-1,-1" for f, pid, x in rows]
    (tmp / "t.txt").write_text("\n".join(tr) + "\n")

    def expected(j: dict) -> list[str]:
        m = j["seq"]
        return [f"{m['hota']:.1f}", f"{m['mota']:.1f}", f"{m['idf1']:.1f}", "sprayed twice+", "merged ids"]
    return ("eval", "mot", "--gt", str(seq), "--tracks", str(tmp / "t.txt")), expected


def spray_case(tmp: Path) -> tuple[tuple[str, ...], Callable[[dict], list[str]]]:
    boom = default_boom()
    plants = row_plants(0.0, 1.5, seed=2)
    poses = speed_profile([(2.8, 0.4)])
    run = run_planner(SprayPlanner(boom), poses, plants)
    write_spray_run(tmp, poses, plants, run.rows, boom)

    def expected(j: dict) -> list[str]:
        return [f"{100 * j['mean_coverage']:.1f} %", f"{j['chemical_ml']:.1f} ml", f"{j['blanket_ml']:.1f} ml",
                "nozzle 0", f"{j['covered_95']} of {j['eligible']}"]
    return ("eval", "spray", "--gt", str(tmp), "--events", str(tmp / "valve_events.csv")), expected


def nav_case(tmp: Path) -> tuple[tuple[str, ...], Callable[[dict], list[str]]]:
    n = 120
    t = np.arange(n) / 10.0
    x = 0.05 * np.arange(n)
    off = 0.08 * np.sin(x)
    off[60] = 0.25  # one violation: an intervention
    cols = {"t_s": t, "x_m": x, "y_m": off, "yaw_rad": np.zeros(n), "true_offset_m": off,
            "true_heading_rad": 0.02 * np.cos(x), "est_offset_m": off + 0.01, "est_heading_rad": 0.02 * np.cos(x),
            "confidence": np.ones(n), "row_lost": np.zeros(n), "v_mps": np.full(n, 0.5), "omega_radps": np.zeros(n),
            "clearance_m": 0.2 - np.abs(off), "intervention": (np.arange(n) == 60).astype(float)}
    write_nav_table(tmp / "nav.csv", cols)

    def expected(j: dict) -> list[str]:
        return [f"{j['distance_m']:.1f} m", f"{j['lateral_rmse_m'] * 100:.1f} cm",
                f"{j['heading_rmse_deg']:.2f} deg", 'stroke-dasharray="4 3"']  # the intervention marked
    return ("eval", "nav", str(tmp)), expected


def vo_case(tmp: Path) -> tuple[tuple[str, ...], Callable[[dict], list[str]]]:
    n = 60
    yaw = np.linspace(0.0, 0.6, n)
    xyz = np.column_stack([np.cumsum(0.1 * np.cos(yaw)), np.cumsum(0.1 * np.sin(yaw)), np.zeros(n)])
    quat = Rotation.from_euler("z", yaw[:, None]).as_quat()
    write_tum(Trajectory(np.arange(n) / 10.0, xyz, quat, frame="field"), tmp / "gt.txt")
    est = 1.03 * xyz + np.random.default_rng(0).normal(0.0, 0.01, xyz.shape) * [1, 1, 0]
    write_tum(Trajectory(np.arange(n) / 10.0, est, quat), tmp / "est.txt")

    def expected(j: dict) -> list[str]:
        return [f"{j['ate_m']:.4g} m", f"{j['scale_error']:.4g}", "estimate (aligned)"]
    return ("eval", "vo", str(tmp / "est.txt"), str(tmp / "gt.txt")), expected


def rows_sequence_case(tmp: Path) -> tuple[tuple[str, ...], Callable[[dict], list[str]]]:
    seq = tmp / "seq"
    seq.mkdir()
    header = "frame,heading_rad,offset_m,confidence,row_lost\n"
    k = np.arange(40)
    lost = (k >= 35).astype(int)  # a headland at the end
    (seq / "truth.csv").write_text(header + "".join(
        f"{i},{0.05 * math.sin(i / 5):.6f},{0.03 * math.cos(i / 7):.6f},1.0,{lost[i]}\n" for i in k))
    (tmp / "rows.csv").write_text(header + "".join(
        f"{i},{0.05 * math.sin(i / 5) + 0.01:.6f},{0.03 * math.cos(i / 7) - 0.02:.6f},0.8,{int(i in (3, 4))}\n"
        for i in k))

    def expected(j: dict) -> list[str]:
        return [f"{j['heading_rmse_deg']:.2f}°", f"{100 * j['offset_rmse_m']:.1f} cm", "lateral offset"]
    return ("eval", "rows", str(tmp / "rows.csv"), "--gt", str(seq)), expected


def rows_crbd_case(tmp: Path) -> tuple[tuple[str, ...], Callable[[dict], list[str]]]:
    crbd, pred = tiny_crbd(tmp)

    def expected(j: dict) -> list[str]:
        return [f"{j['crda_mean']:.3f}", "crop_row_001.JPG", "images by CRDA"]
    return ("eval", "rows", str(pred), "--gt", str(crbd), "--kind", "crbd"), expected


def rows_crdld_case(tmp: Path) -> tuple[tuple[str, ...], Callable[[dict], list[str]]]:
    crdld = tmp / "crdld"
    (crdld / "image").mkdir(parents=True)
    (crdld / "label").mkdir()
    cv2.imwrite(str(crdld / "image" / "1.png"), np.zeros((256, 256, 3), np.uint8))
    label = np.zeros((256, 256), np.uint8)
    for u in (90, 170):
        cv2.line(label, (u, 0), (u + 20, 255), 255, 3)
    cv2.imwrite(str(crdld / "label" / "1.png"), label)
    (tmp / "rows.json").write_text(json.dumps({"1.png": [[[90, 0], [110, 255]], [[175, 0], [190, 255]]]}))

    def expected(j: dict) -> list[str]:
        return [f"{j['iou_mean']:.3f}", f"{j['recall_mean']:.3f}", "images by iou", "angle_err_deg"]
    return ("eval", "rows", str(tmp / "rows.json"), "--gt", str(crdld), "--kind", "crdld"), expected


CASES = {"mot": mot_case, "spray": spray_case, "nav": nav_case, "vo": vo_case, "rows sequence": rows_sequence_case,
         "rows crbd": rows_crbd_case, "rows crdld": rows_crdld_case}


@pytest.mark.parametrize("name", sorted(CASES))
def test_every_eval_command_writes_a_self_contained_report(name: str, tmp_path: Path) -> None:
    command, expected = CASES[name](tmp_path)
    invoke(*command, "--json", tmp_path / "m.json", "--report", tmp_path / "out" / "report.html")
    check_report(tmp_path / "out" / "report.html", command, expected(json.loads((tmp_path / "m.json").read_text())))


def test_the_report_does_not_change_what_the_command_prints_or_writes(tmp_path: Path) -> None:
    command, _ = mot_case(tmp_path)
    plain = invoke(*command, "--json", tmp_path / "a.json")
    with_report = invoke(*command, "--json", tmp_path / "b.json", "--report", tmp_path / "r.html")
    assert plain == with_report and (tmp_path / "a.json").read_text() == (tmp_path / "b.json").read_text()


@pytest.mark.parametrize("extra, shown", [((), "--tracks {t} --report"), (("--backend", "motrics"),
                                                                          "--backend motrics --report")])
def test_the_command_line_shows_the_flags_given(tmp_path: Path, extra: tuple[str, ...], shown: str) -> None:
    command, _ = mot_case(tmp_path)
    invoke(*command, *extra, "--report", tmp_path / "r.html")
    assert shown.format(t=tmp_path / "t.txt") in (tmp_path / "r.html").read_text()


def test_a_report_path_that_is_a_folder_is_one_line(tmp_path: Path) -> None:
    command, _ = mot_case(tmp_path)
    res = CliRunner().invoke(app, [*command, "--report", str(tmp_path)])
    assert res.exit_code != 0 and "a file to write the report to" in str(res.exception)


# ---------------------------------------------------------------------------------------------- charts
def _bars(svg: str) -> list[ET.Element]:
    return [e for e in ET.fromstring(svg).iter() if e.tag.endswith("rect") and e.get("fill", "none") != "none"]


@pytest.mark.parametrize("svg, bars", [
    (grouped_bar_chart({"a": {"x": 1.0, "y": 2.0}, "b": {"x": 3.0, "y": math.nan}}, "t", "v"), 3 + 2),  # + legend
    (stacked_bar_chart({"a": {"x": 1.0, "y": 2.0}, "b": {"x": 0.0, "y": 4.0}}, "t", "v"), 3 + 2),
    (histogram_chart([0.05, 0.15, 0.18, 0.95, math.nan], [0.0, 0.1, 0.2, 1.0], "t", "x"), 3),
    (timeline_chart({"n0": [(0.0, 1.0), (2.0, 3.0)], "n1": [(0.5, 0.7)]}, "t", "s"), 3),
])
def test_charts_draw_one_bar_per_value(svg: str, bars: int) -> None:
    assert len(_bars(svg)) == bars


def test_a_histogram_counts_its_bins() -> None:
    svg = histogram_chart([0.05, 0.15, 0.18, 0.95], [0.0, 0.1, 0.2, 1.0], "t", "x")
    labels = [e.text for e in ET.fromstring(svg).iter() if e.tag.endswith("text")]
    assert {"1", "2"} <= set(labels) and "0.1–0.2" in labels


@pytest.mark.parametrize("svg", [grouped_bar_chart({}, "empty", "v"), stacked_bar_chart({}, "empty", "v"),
                                 timeline_chart({"n0": []}, "empty", "s")])
def test_charts_without_data_say_so(svg: str) -> None:
    assert "empty: no data" in svg


def test_a_line_breaks_where_values_are_unknown() -> None:
    from rowsight.viz.plots import line_chart

    svg = line_chart({"est": ([0, 1, 2, 3, 4], [0.0, 1.0, math.nan, 2.0, 3.0])}, "t", "x", "y")
    assert sum(e.tag.endswith("polyline") for e in ET.fromstring(svg).iter()) == 2
