"""The weeding run files: written, read back, merged on resume, and refused in one line when damaged."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rowsight.core.errors import InputError
from rowsight.io.weeding_run import (
    CYCLE_FILE,
    GRASP_LOG,
    PATH_FILE,
    PLAN_FILE,
    append_grasp,
    forget_run,
    merge_with_previous,
    previous_end,
    read_grasp_log,
    read_weeding_run,
    write_cycle,
    write_plan,
)


def make_plan(n_weeds: int = 2) -> dict:
    plants = [{"plant_id": 1, "class": "crop", "p_crop": 0.9, "xyz_m": [0.2, 0.2, 0.0], "max_diameter_m": 0.1,
               "height_m": 0.08}]
    plants += [{"plant_id": 10 + k, "class": "weed", "p_crop": 0.1, "xyz_m": [0.4, 0.1 * k, 0.0],
                "max_diameter_m": 0.03, "height_m": None} for k in range(n_weeds)]
    return {"plants": plants, "targets": [], "excluded": [{"plant_id": 10, "reason": "no depth"}]}


def make_cycle(t0: float = 0.0) -> tuple[dict, list[list[float]]]:
    cyc = {"total_s": 4.0, "message": "patch done", "targets": [{"target_id": 0, "plant_id": 11, "state": "done"}],
           "grasps": [{"target_id": 0, "plant_id": 11, "xyz_m": [0.4, 0.1, 0.03], "t_s": 2.0 + t0}]}
    return cyc, [[0.0, 0.0, 0.0, 0.3, 0], [2.0, 0.4, 0.1, 0.03, 1], [4.0, 0.0, 0.0, 0.3, 0]]


def test_round_trip(tmp_path: Path):
    write_plan(tmp_path, make_plan())
    rec = read_weeding_run(tmp_path)
    assert [p.plant_id for p in rec.plants] == [1, 10, 11]
    assert rec.excluded == ((10, "no depth"),) and rec.total_s == 0 and rec.path_txyz.shape == (0, 4)
    cyc, rows = make_cycle()
    write_cycle(tmp_path, cyc, rows)
    rec = read_weeding_run(tmp_path)
    assert rec.total_s == 4.0 and rec.grasps[0].plant_id == 11 and rec.path_txyz.shape == (3, 4)
    assert rec.states == ((0, 11, "done", ""),)


def test_resume_appends_after_the_earlier_end(tmp_path: Path):
    write_plan(tmp_path, make_plan())
    cyc, rows = make_cycle()
    append_grasp(tmp_path, {**cyc["grasps"][0], "invocation": 1})
    write_cycle(tmp_path, cyc, rows)
    assert previous_end(tmp_path) == (4.0, 1)
    append_grasp(tmp_path, {**cyc["grasps"][0], "t_s": 6.0, "plant_id": 12, "invocation": 2})
    merged, all_rows = merge_with_previous(tmp_path, *make_cycle(), 4.0, 2)
    assert merged["total_s"] == 8.0 and merged["invocations"] == 2
    assert [(g["plant_id"], g["t_s"]) for g in merged["grasps"]] == [(11, 2.0), (12, 6.0)]
    assert len(all_rows) == 6 and all_rows[3][0] == 4.0 and all_rows[4][4] == 1


def test_after_a_crash_the_grasp_log_says_where_the_run_got_to(tmp_path: Path):
    append_grasp(tmp_path, {"target_id": 0, "plant_id": 3, "xyz_m": [0.1, 0.2, 0.03], "t_s": 2.5, "invocation": 1})
    append_grasp(tmp_path, {"target_id": 1, "plant_id": 4, "xyz_m": [0.3, 0.2, 0.03], "t_s": 7.5, "invocation": 1})
    with (tmp_path / GRASP_LOG).open("a") as f:
        f.write('{"target_id": 2, "plant_')  # the write the kill cut short
    assert [g["plant_id"] for g in read_grasp_log(tmp_path)] == [3, 4]
    assert previous_end(tmp_path) == (7.5, 1)
    forget_run(tmp_path)
    assert previous_end(tmp_path) == (0.0, 0) and not (tmp_path / GRASP_LOG).exists()


def test_a_damaged_line_before_the_last_is_refused(tmp_path: Path):
    (tmp_path / GRASP_LOG).write_text('not json\n{"plant_id": 1, "xyz_m": [0, 0, 0], "t_s": 1}\n')
    with pytest.raises(InputError, match="line 1"):
        read_grasp_log(tmp_path)


def test_without_an_earlier_cycle_the_path_is_this_invocations(tmp_path: Path):
    cyc, rows = make_cycle()
    merged, out = merge_with_previous(tmp_path, cyc, rows, 0.0, 1)
    assert merged["grasps"] == [] and merged["total_s"] == 4.0 and out == [list(map(float, r)) for r in rows]


@pytest.mark.parametrize("name, text, match", [
    (PLAN_FILE, "{", "JSON"),
    (PLAN_FILE, json.dumps({"format": "other", "version": 1}), "format"),
    (PLAN_FILE, json.dumps({"format": "rowsight-weeding-plan", "version": 9}), "version"),
    (PLAN_FILE, json.dumps({"format": "rowsight-weeding-plan", "version": 1, "plants": [{"plant_id": 1}]}),
     "plants with"),
    (PLAN_FILE, json.dumps({"format": "rowsight-weeding-plan", "version": 1, "plants": 3}), "list of objects"),
    (PATH_FILE, "t,x\n1,2\n", "columns"),
    (CYCLE_FILE, json.dumps({"format": "rowsight-weeding-cycle", "version": 1, "grasps": [{"t_s": 1}]}),
     "grasps"),
])
def test_damaged_files_are_refused_naming_the_file(tmp_path: Path, name: str, text: str, match: str):
    write_plan(tmp_path, make_plan())
    write_cycle(tmp_path, *make_cycle())
    (tmp_path / name).write_text(text)
    with pytest.raises(InputError, match=match) as err:
        read_weeding_run(tmp_path)
    assert name in str(err.value)


def test_a_missing_plan_is_named(tmp_path: Path):
    with pytest.raises(InputError, match=r"plan\.json"):
        read_weeding_run(tmp_path)
