"""io.fertilize_run: append-safe observation log, treatments, trajectories, refusals."""

from __future__ import annotations

from pathlib import Path

import pytest

from rowsight.core.errors import InputError
from rowsight.io.fertilize_run import (
    PLANTS_FILE,
    TRAJECTORIES_FILE,
    append_observations,
    append_trajectory,
    read_fertilize_run,
    write_summary,
    write_treatments,
)


def make_observation(frame: int = 0, plant_id: int = 1, **kw: object) -> dict[str, object]:
    row: dict[str, object] = {"frame": frame, "stem": f"{frame:06d}", "plant_id": plant_id, "class": "cabbage",
                              "x_arm_m": 0.5, "y_arm_m": -0.1, "z_arm_m": -0.55, "radius_m": 0.12,
                              "radius_sd_m": 0.002, "centre_sd_m": 0.003, "x_field_m": 1.0, "y_field_m": 0.2,
                              "height_m": float("nan"), "ndvi": 0.7, "ndvi_source": "bands", "needs": False,
                              "complete": True}
    row.update(kw)
    return row


def test_observations_append_and_read_back(tmp_path: Path) -> None:
    write_summary(tmp_path, {"frames": 2})
    append_observations(tmp_path, [make_observation(0, 1), make_observation(0, 2, needs=True)])
    append_observations(tmp_path, [make_observation(1, 1, radius_m=0.125)])
    rec = read_fertilize_run(tmp_path)
    assert [(o.frame, o.plant_id) for o in rec.observations] == [(0, 1), (0, 2), (1, 1)]
    assert rec.observations[1].needs and rec.observations[2].radius_m == pytest.approx(0.125)
    assert rec.observations[0].height_m != rec.observations[0].height_m  # NaN round-trips
    assert rec.summary["frames"] == 2 and rec.treatments == ()


def test_a_line_cut_by_a_crash_is_dropped_but_a_bad_middle_line_is_refused(tmp_path: Path) -> None:
    write_summary(tmp_path, {})
    append_observations(tmp_path, [make_observation(0, 1), make_observation(0, 2)])
    path = tmp_path / PLANTS_FILE
    path.write_text(path.read_text()[:-40])  # the last row cut mid-write
    assert [o.plant_id for o in read_fertilize_run(tmp_path).observations] == [1]
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], lines[1].replace("0.5", "x"), lines[1]]) + "\n")
    with pytest.raises(InputError, match="line 2"):
        read_fertilize_run(tmp_path)


def test_treatments_and_trajectories(tmp_path: Path) -> None:
    write_summary(tmp_path, {})
    write_treatments(tmp_path, [{"plant_id": 3, "frame": 5, "status": "sprayed", "dose_ml": 9.0, "x_field_m": 1.0,
                                 "y_field_m": 0.0, "radius_m": 0.1, "t_s": 2.0}])
    append_trajectory(tmp_path, ["frame", "plant_id", "t_s", "q0_rad"], [[0, 3, 0.0, 0.1], [0, 3, 0.1, 0.2]])
    append_trajectory(tmp_path, ["frame", "plant_id", "t_s", "q0_rad"], [[1, 4, 0.0, 0.3]])
    assert read_fertilize_run(tmp_path).treatments[0].dose_ml == 9.0
    assert (tmp_path / TRAJECTORIES_FILE).read_text().count("frame") == 1
    with pytest.raises(InputError, match="4 values"):
        append_trajectory(tmp_path, ["frame", "plant_id", "t_s", "q0_rad"], [[1, 4, 0.0]])


@pytest.mark.parametrize("content", ['{"format": "other"}', "[1, 2]"])
def test_not_a_run_is_refused(tmp_path: Path, content: str) -> None:
    (tmp_path / "run.json").write_text(content)
    with pytest.raises(InputError, match="rowsight-fertilize-run"):
        read_fertilize_run(tmp_path)


def test_wrong_columns_are_refused(tmp_path: Path) -> None:
    write_summary(tmp_path, {})
    (tmp_path / PLANTS_FILE).write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="columns"):
        read_fertilize_run(tmp_path)
