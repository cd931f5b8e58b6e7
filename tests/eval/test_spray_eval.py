"""Spray evaluation on hand-made cases with known answers, file formats and the every-detection baseline."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rowsight.act.spray import Boom, Nozzle, SprayPlanner, default_boom, save_boom
from rowsight.core.errors import InputError
from rowsight.eval.spray import (
    ACTUAL_EVENTS_FILE,
    BoomGeometry,
    PlantDiscs,
    PoseTrack,
    ValveEventRow,
    ValveIntervals,
    baseline_events_every_detection,
    baseline_intervals_every_detection,
    detections_in_view,
    evaluate_spray,
    evaluate_spray_arrays,
    events_from_intervals,
    intervals_from_events,
    read_boom_geometry,
    read_plants_csv,
    read_poses_csv,
    read_valve_events_csv,
    valve_events_file,
    write_valve_events_csv,
)
from tests.act.test_spray_harness import CAMERA_FOOTPRINT_M, evaluate, row_plants, run_planner, speed_profile

ONE = Boom((Nozzle(0, -0.9, 0.0, 0.05, 0.3),), flow_ml_per_s=10.0)
TWO = Boom((Nozzle(0, -0.9, 0.15, 0.05, 0.3), Nozzle(1, -0.9, -0.15, 0.05, 0.3)), flow_ml_per_s=10.0)


def _line(speed: float = 0.5, t_end: float = 8.0, x0: float = -1.0, rate: float = 100.0) -> PoseTrack:
    t = np.arange(0.0, t_end, 1.0 / rate)
    return PoseTrack(t, x0 + speed * t, np.zeros(len(t)), np.zeros(len(t)))


def _lead_time(poses: PoseTrack, lead_x: float, nozzle: Nozzle) -> float:
    """When the footprint's leading edge is at field x = *lead_x* (straight line along +x)."""
    x_robot = lead_x - nozzle.x_robot_m - 0.5 * nozzle.footprint_length_m
    return float(np.interp(x_robot, poses.x_m, poses.t_s))


def _plants(*rows: tuple[float, float, float], kind: str = "crop") -> PlantDiscs:
    a = np.array(rows, float).reshape(-1, 3)
    return PlantDiscs(np.arange(1, len(a) + 1), np.full(len(a), kind), a[:, 0], a[:, 1], a[:, 2])


def _iv(*rows: tuple[int, float, float]) -> ValveIntervals:
    a = np.array(rows, float).reshape(-1, 3)
    return ValveIntervals(a[:, 0].astype(np.int64), a[:, 1], a[:, 2], np.full(len(a), -1, np.int64))


def test_half_covered_disc_along_track() -> None:
    poses, n = _line(), ONE.nozzles[0]
    plants = _plants((0.0, 0.0, 0.05))
    t0, t1 = _lead_time(poses, -0.2, n), _lead_time(poses, 0.0, n)  # the leading edge stops at the centre
    ev = evaluate_spray_arrays(poses, plants, _iv((0, t0, t1)), ONE)
    p = ev.plants[0]
    assert p.coverage == pytest.approx(0.5, abs=0.02)
    assert p.sprays == 1 and not p.double_sprayed and p.eligible


def test_half_covered_disc_across_track() -> None:
    poses = _line()
    plants = _plants((0.0, 0.0, 0.05))
    n = TWO.nozzles[0]  # strip y in [0, 0.3]: the left half of the disc
    t0, t1 = _lead_time(poses, -0.2, n), _lead_time(poses, 0.3, n)
    ev = evaluate_spray_arrays(poses, plants, _iv((0, t0, t1)), TWO)
    assert ev.plants[0].coverage == pytest.approx(0.5, abs=0.02)


def test_full_pass_covers_the_disc_and_counts_chemical() -> None:
    poses, n = _line(), ONE.nozzles[0]
    plants = _plants((0.0, 0.0, 0.05))
    t0, t1 = _lead_time(poses, -0.06, n), _lead_time(poses, 0.11, n)
    ev = evaluate_spray_arrays(poses, plants, _iv((0, t0, t1)), ONE)
    assert ev.plants[0].coverage == pytest.approx(1.0)
    assert ev.open_nozzle_s == pytest.approx(t1 - t0)
    assert ev.chemical_ml == pytest.approx(10.0 * (t1 - t0))
    assert ev.blanket_nozzle_s == pytest.approx(poses.t_s[-1] - poses.t_s[0], abs=0.02)
    assert ev.blanket_ml == pytest.approx(10.0 * ev.blanket_nozzle_s)
    assert ev.floors_met()


def test_a_valve_reopening_in_one_pass_sprays_the_overlap_twice() -> None:
    poses, n = _line(), ONE.nozzles[0]
    plants = _plants((0.0, 0.0, 0.05))
    t0, t1 = _lead_time(poses, -0.06, n), _lead_time(poses, 0.11, n)
    tm = 0.5 * (t0 + t1)
    ev = evaluate_spray_arrays(poses, plants, _iv((0, t0, tm), (0, tm + 0.001, t1)), ONE)
    p = ev.plants[0]  # the footprint is 5 cm long: the two pulses overlap on the ground around the middle
    assert p.sprays == 2 and p.double_sprayed and 0.1 < p.double_fraction < 0.9
    full = evaluate_spray_arrays(poses, plants, _iv((0, t0, t1), (0, t0 + 0.001, t1)), ONE)
    assert full.plants[0].double_fraction == pytest.approx(1.0) and full.double_sprayed == 1
    assert not full.floors_met()


def test_abutting_strips_are_two_sprays_but_no_double() -> None:
    poses = _line()
    plants = _plants((0.0, 0.0, 0.05))
    t0, t1 = _lead_time(poses, -0.06, TWO.nozzles[0]), _lead_time(poses, 0.11, TWO.nozzles[0])
    ev = evaluate_spray_arrays(poses, plants, _iv((0, t0, t1), (1, t0, t1)), TWO)
    p = ev.plants[0]
    assert p.coverage == pytest.approx(1.0) and p.sprays == 2 and not p.double_sprayed


def test_a_pulse_over_bare_soil_or_weeds_is_counted() -> None:
    poses, n = _line(), ONE.nozzles[0]
    crops = _plants((0.0, 0.0, 0.05))
    weeds = _plants((1.0, 0.0, 0.01), kind="weed")
    plants = PlantDiscs(np.array([1, 2]), np.array(["crop", "weed"]), np.r_[crops.x_m, weeds.x_m],
                        np.r_[crops.y_m, weeds.y_m], np.r_[crops.radius_m, weeds.radius_m])
    soil = (0, _lead_time(poses, 0.5, n), _lead_time(poses, 0.6, n))
    weed = (0, _lead_time(poses, 0.99, n), _lead_time(poses, 1.02, n))
    ev = evaluate_spray_arrays(poses, plants, _iv(soil, weed), ONE)
    assert ev.sprays == 2 and ev.sprays_missing == 1 and ev.sprays_on_weeds_only == 1
    assert ev.crops == 1 and len(ev.plants) == 1


def test_eligibility_needs_a_full_boom_pass_after_the_plant_was_seen() -> None:
    poses = _line(t_end=4.0)  # robot x from -1.0 to 1.0: the boom reaches x = 0.125
    plants = _plants((-1.8, 0.0, 0.05), (-0.5, 0.0, 0.05), (0.1, 0.0, 0.05))
    ev = evaluate_spray_arrays(poses, plants, ValveIntervals.empty(), ONE, camera_footprint_m=CAMERA_FOOTPRINT_M)
    # plant 1 was never in view (and under the boom from the start), plant 3 was never passed completely
    assert [p.eligible for p in ev.plants] == [False, True, False]
    no_camera = evaluate_spray_arrays(poses, plants, ValveIntervals.empty(), ONE)
    assert [p.eligible for p in no_camera.plants] == [False, True, False]  # plant 1: passed before min_lead_s
    assert ev.eligible == 1 and ev.covered_95 == 0 and ev.mean_coverage == 0.0


def test_coverage_follows_the_true_heading() -> None:
    t = np.arange(0.0, 6.0, 0.01)
    yaw = np.full(len(t), 0.3)  # driving diagonally: the footprint is rotated with the robot
    poses = PoseTrack(t, -1.0 + 0.5 * t * np.cos(0.3), 0.5 * t * np.sin(0.3), yaw)
    x, y, _ = poses.at(np.array([3.5]))
    centre = np.array([x[0], y[0]]) + np.array([np.cos(0.3), np.sin(0.3)]) * -0.9
    plants = _plants((centre[0], centre[1], 0.05))
    ev = evaluate_spray_arrays(poses, plants, _iv((0, 3.0, 4.0)), ONE)
    assert ev.plants[0].coverage == pytest.approx(1.0)


def test_as_dict_is_json() -> None:
    poses = _line()
    ev = evaluate_spray_arrays(poses, _plants((0.0, 0.0, 0.05)), _iv((0, 1.0, 1.1)), ONE)
    d = json.loads(json.dumps(ev.as_dict(), allow_nan=False))
    assert d["sprays"] == 1 and d["plants"][0]["id"] == 1 and d["floors_met"] is False
    empty = evaluate_spray_arrays(PoseTrack([0.0], [0.0], [0.0], [0.0]), _plants(), ValveIntervals.empty(), ONE)
    assert empty.as_dict()["chemical_vs_blanket"] is None and math.isnan(empty.mean_coverage) is True


# ------------------------------------------------------------------------------------------ events
def test_intervals_pair_opens_and_closes() -> None:
    rows = [(0.5, 1, 0, 3, "open"), (0.6, 1, 0, 3, "open"), (0.9, 2, 0, 3, "close"), (0.95, 2, 0, 3, "close"),
            (0.2, 1, 1, 4, "close"), (1.0, 3, 1, 4, "open")]
    iv = intervals_from_events(rows, t_end_s=2.0)
    assert iv.nozzle.tolist() == [0, 1]
    assert iv.t_open_s.tolist() == [0.5, 1.0] and iv.t_close_s.tolist() == [0.9, 2.0]
    assert iv.plant_id.tolist() == [3, 4]
    back = intervals_from_events(events_from_intervals(iv, _line()), 2.0)
    assert np.allclose(back.t_open_s, iv.t_open_s) and np.allclose(back.t_close_s, iv.t_close_s)


def _write_run(tmp: Path, poses: PoseTrack, plants: PlantDiscs, rows: list[ValveEventRow], boom: Boom) -> None:
    lines = ["frame,t_s,x_field_m,y_field_m,yaw_rad,x_camera_field_m,y_camera_field_m,yaw_camera_rad"]
    lines += [f"{i + 1},{float(t)!r},{float(x)!r},{float(y)!r},{float(w)!r},0,0,0" for i, (t, x, y, w) in
              enumerate(zip(poses.t_s, poses.x_m, poses.y_m, poses.yaw_rad, strict=True))]
    (tmp / "poses.csv").write_text("\n".join(lines) + "\n")
    lines = ["id,kind,x_field_m,y_field_m,radius_m,stage"]
    lines += [f"{i},{k},{float(x)!r},{float(y)!r},{float(r)!r},3" for i, k, x, y, r in
              zip(plants.ids, plants.kind, plants.x_m, plants.y_m, plants.radius_m, strict=True)]
    (tmp / "plants.csv").write_text("\n".join(lines) + "\n")
    write_valve_events_csv(tmp / "valve_events.csv", rows)
    save_boom(boom, tmp / "nozzles.yaml")


def test_files_give_the_same_result_as_arrays(tmp_path: Path) -> None:
    boom = default_boom()
    plants = row_plants(0.0, 1.5, seed=2)
    poses = speed_profile([(2.8, 0.4)])
    run = run_planner(SprayPlanner(boom), poses, plants)
    _write_run(tmp_path, poses, plants, run.rows, boom)
    from_files = evaluate_spray(tmp_path / "poses.csv", tmp_path / "plants.csv", tmp_path / "valve_events.csv",
                                camera_footprint_m=CAMERA_FOOTPRINT_M)
    from_arrays = evaluate(run, poses, plants, boom)
    a, b = from_files.as_dict(per_plant=False), from_arrays.as_dict(per_plant=False)
    assert a.pop("valve_times") == b.pop("valve_times") == "intended"
    assert a == pytest.approx(b, rel=1e-6)
    assert [(p.id, p.sprays, p.eligible) for p in from_files.plants] == [
        (p.id, p.sprays, p.eligible) for p in from_arrays.plants]
    assert len(read_valve_events_csv(tmp_path / "valve_events.csv")) == len(run.rows)
    assert read_boom_geometry(tmp_path / "nozzles.yaml").flow_ml_per_s == boom.flow_ml_per_s
    assert np.allclose(read_poses_csv(tmp_path / "poses.csv").x_m, poses.x_m)
    assert read_plants_csv(tmp_path / "plants.csv").ids.tolist() == plants.ids.tolist()
    geo = BoomGeometry.of(boom)
    assert geo.index.tolist() == [0, 1, 2, 3] and geo.row(2) == 2


@pytest.mark.parametrize(("name", "text", "match"), [
    ("poses.csv", "frame,t_s,x_field_m,y_field_m\n1,0,0,0\n", r"poses.csv:1: expected a header with column 'yaw_rad'"),
    ("poses.csv", "frame,t_s,x_field_m,y_field_m,yaw_rad\n1,0,0,abc,0\n", r"poses.csv:2: .*'y_field_m', got 'abc'"),
    ("poses.csv", "frame,t_s,x_field_m,y_field_m,yaw_rad\n1,0.1,0,0,0\n2,0.1,0,0,0\n", r"poses.csv:3: .*increasing"),
    ("plants.csv", "id,kind,x_field_m,y_field_m,radius_m\n1,tree,0,0,0.1\n", r"plants.csv:2: expected kind"),
    ("plants.csv", "id,kind,x_field_m,y_field_m,radius_m\n1,crop,0,0,-0.1\n", r"plants.csv:2: expected radius_m > 0"),
    ("valve_events.csv", "t_s,frame,nozzle,plant_id,action\n0.1,1,0,3,toggle\n", r"valve_events.csv:2: .*action"),
    ("valve_events.csv", "t_s,frame,nozzle,plant_id,action\n0.1,1,0,3\n", r"valve_events.csv:2: expected 5"),
    ("valve_events.csv", "", r"an empty file"),
])
def test_bad_files_give_one_line_errors(tmp_path: Path, name: str, text: str, match: str) -> None:
    (tmp_path / name).write_text(text)
    reader = {"poses.csv": read_poses_csv, "plants.csv": read_plants_csv, "valve_events.csv": read_valve_events_csv}
    with pytest.raises(InputError, match=match) as err:
        reader[name](tmp_path / name)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(("has_actual", "asked", "scored"), [
    (True, "auto", "actual"), (False, "auto", "intended"), (True, "intended", "intended"),
    (True, "actual", "actual"), (False, "actual", None), (True, "planned", None),
])
def test_the_actual_valve_times_are_scored_when_present(tmp_path: Path, has_actual: bool, asked: str,
                                                         scored: str | None) -> None:
    events = tmp_path / "valve_events.csv"
    write_valve_events_csv(events, [])
    if has_actual:
        write_valve_events_csv(tmp_path / ACTUAL_EVENTS_FILE, [])
    if scored is None:
        with pytest.raises(InputError, match=r"valve_actual|valve_times"):
            valve_events_file(events, asked)
        return
    path, which = valve_events_file(events, asked)
    assert which == scored and path.name == (ACTUAL_EVENTS_FILE if scored == "actual" else "valve_events.csv")


def test_late_valves_are_scored_where_the_spray_landed(tmp_path: Path) -> None:
    poses, n = _line(), ONE.nozzles[0]
    plants = _plants((0.0, 0.0, 0.05))
    t0, t1 = _lead_time(poses, -0.06, n), _lead_time(poses, 0.11, n)
    _write_run(tmp_path, poses, plants, [ValveEventRow(t0, 1, 0, 1, "open"), ValveEventRow(t1, 2, 0, 1, "close")],
               ONE)
    late = 0.2  # 10 cm at 0.5 m/s: past the footprint's 5 cm
    write_valve_events_csv(tmp_path / ACTUAL_EVENTS_FILE, [(t0 + late, 1, 0, 1, "open"), (t1 + late, 2, 0, 1, "close")])
    files = (tmp_path / "poses.csv", tmp_path / "plants.csv")
    planned = evaluate_spray(*files, valve_events_file(tmp_path / "valve_events.csv", "intended")[0])
    landed = evaluate_spray(*files, valve_events_file(tmp_path / "valve_events.csv")[0], valve_times="actual")
    assert planned.plants[0].coverage == pytest.approx(1.0) and planned.valve_times == "intended"
    assert landed.valve_times == "actual" and landed.plants[0].coverage < 0.8
    with pytest.raises(InputError, match="valve_times"):
        evaluate_spray(*files, tmp_path / "valve_events.csv", valve_times="auto")


def test_missing_files_and_unknown_nozzles(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_poses_csv(tmp_path / "poses.csv")
    poses = _line(t_end=1.0)
    _write_run(tmp_path, poses, _plants((0.0, 0.0, 0.05)), [ValveEventRow(0.1, 1, 7, -1, "open")], ONE)
    with pytest.raises(InputError, match=r"nozzle index in \[0\]"):
        evaluate_spray(tmp_path / "poses.csv", tmp_path / "plants.csv", tmp_path / "valve_events.csv")


# ------------------------------------------------------------------------------------------ baseline
def test_every_detection_baseline_double_sprays_on_back_and_forth() -> None:
    boom = default_boom()
    plants = row_plants(-0.3, 3.0, seed=4)
    poses = speed_profile([(2.6, 0.4), (0.0, 1.0), (-3.0, 0.4)])
    det = detections_in_view(poses, plants, CAMERA_FOOTPRINT_M)
    assert len(det) > 10 * len(plants)  # every plant in many frames
    base = evaluate_spray_arrays(poses, plants, baseline_intervals_every_detection(det, poses, boom), boom,
                                 camera_footprint_m=CAMERA_FOOTPRINT_M)
    once = evaluate(run_planner(SprayPlanner(boom), poses, plants), poses, plants, boom)
    assert base.covered_95_fraction == 1.0 and base.sprays_missing == 0
    assert base.double_sprayed >= 0.8 * base.eligible  # sprayed going forward and again backing up
    assert once.double_sprayed == 0
    assert base.chemical_ml > 1.7 * once.chemical_ml
    rows = baseline_events_every_detection(det, poses, boom)
    assert sum(r.action == "open" for r in rows) == base.sprays


def test_every_detection_baseline_sprays_once_on_a_straight_run() -> None:
    boom = default_boom()
    plants = row_plants(0.0, 1.5, seed=2)
    poses = speed_profile([(2.8, 0.4)])
    det = detections_in_view(poses, plants, CAMERA_FOOTPRINT_M)
    base = evaluate_spray_arrays(poses, plants, baseline_intervals_every_detection(det, poses, boom), boom,
                                 camera_footprint_m=CAMERA_FOOTPRINT_M)
    assert base.floors_met() and base.sprays == len(plants)


def test_adjacent_nozzles_in_one_pass_are_one_application_even_when_turning() -> None:
    # a plant on the seam between two strips while the robot yaws: the swept strips overlap near the seam
    t = np.arange(0.0, 6.0, 0.01)
    yaw = 0.05 * np.sin(3.0 * t)
    poses = PoseTrack(t, -1.0 + 0.5 * t, np.zeros(len(t)), yaw)
    plants = _plants((1.0, 0.0, 0.05))
    both = _iv((0, 0.0, float(t[-1])), (1, 0.0, float(t[-1])))
    ev = evaluate_spray_arrays(poses, plants, both, TWO)
    p = ev.plants[0]
    assert p.sprays == 2 and p.coverage == pytest.approx(1.0) and not p.double_sprayed
    assert p.passes == p.passes_sprayed == 1 and ev.sprayed_in_several_passes == 0


# ------------------------------------------------------------------------------------------ passes
def _there_and_back(turn_x: float, speed: float = 0.5, rate: float = 100.0) -> tuple[PoseTrack, Any, Any]:
    """Robot x from -1 to *turn_x* and back to -1 along field x; returns the poses and two functions giving
    the time the robot is at x on the way out and on the way back."""
    t_turn = (turn_x + 1.0) / speed
    t = np.arange(0.0, 2.0 * t_turn, 1.0 / rate)
    x = np.where(t <= t_turn, -1.0 + speed * t, turn_x - speed * (t - t_turn))
    poses = PoseTrack(t, x, np.zeros(len(t)), np.zeros(len(t)))
    return poses, (lambda xr: (xr + 1.0) / speed), (lambda xr: t_turn + (turn_x - xr) / speed)


# The plant (x 0, y 0.03, r 0.05) lies on the seam: nozzle 0's strip (y 0 … 0.3) holds 86 % of it, nozzle 1's
# (y -0.3 … 0) the rest; both footprints are over it while the robot is at x 0.825 … 0.975. Turning at x 1.0
# the robot leaves the plant's reach before coming back; turning at 0.95 it turns with the plant under the boom.
PASS_CASES = {
    # name: (turn x, intervals (nozzle, open, close) from (out, back, t_turn), double sprayed, passes sprayed)
    "nozzle 0 in each pass, the neighbour open from one to the other": (
        1.0, lambda o, b, tt: [(0, o(0.8), o(0.99)), (1, o(0.8), b(0.8)), (0, b(0.99), b(0.8))], True, 2),
    "the same, turning over the plant": (
        0.95, lambda o, b, tt: [(0, o(0.8), tt - 0.02), (1, o(0.8), b(0.8)), (0, tt + 0.02, b(0.8))], True, 2),
    "both nozzles held open out and back": (1.0, lambda o, b, tt: [(0, o(0.8), b(0.8)), (1, o(0.8), b(0.8))],
                                            True, 2),
    "both held open, turning over the plant": (0.95, lambda o, b, tt: [(0, o(0.8), b(0.8)), (1, o(0.8), b(0.8))],
                                               True, 2),
    "both nozzles on the way out only": (1.0, lambda o, b, tt: [(0, o(0.8), o(0.99)), (1, o(0.8), o(0.99))],
                                         False, 1),
}


@pytest.mark.parametrize("name", list(PASS_CASES))
def test_a_second_pass_is_a_second_application(name: str) -> None:
    turn_x, build, double, passes_sprayed = PASS_CASES[name]
    poses, out, back = _there_and_back(turn_x)
    t_turn = out(turn_x)
    ev = evaluate_spray_arrays(poses, _plants((0.0, 0.03, 0.05)), _iv(*build(out, back, t_turn)), TWO)
    p = ev.plants[0]
    assert p.passes == 2 and p.passes_sprayed == passes_sprayed
    assert p.coverage == pytest.approx(1.0)
    assert p.double_sprayed is double and ev.double_sprayed == int(double)
    assert ev.sprayed_in_several_passes == int(passes_sprayed >= 2)
    if double:
        assert p.double_fraction > 0.5


def test_a_pulse_cut_by_the_end_of_the_recording_is_not_a_miss() -> None:
    poses = _line(t_end=2.0)
    plants = _plants((0.5, 0.0, 0.05))  # the footprint never gets there before the recording ends
    ev = evaluate_spray_arrays(poses, plants, _iv((0, 1.9, float(poses.t_s[-1]))), ONE)
    assert ev.sprays_missing == 0 and ev.sprays_cut_at_end == 1
    early = evaluate_spray_arrays(poses, plants, _iv((0, 1.5, 1.6)), ONE)
    assert early.sprays_missing == 1 and early.sprays_cut_at_end == 0
