"""What ``weed``, ``spray`` and ``navigate --sim`` publish with ``--out-bag``: the gantry over the weeding cycle,
spray's detections, the navigator's row estimate and steering command (``check_navigate_commands`` of
``tests/io/results_builders.py``, in ``tests/io/test_bag_write_apps.py``'s navigate test) — each the same as
the run's own files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rowsight.act.weeding import CycleResult, State, TargetOutcome
from rowsight.apps.weed_results import gantry_states, paced
from rowsight.cli.main import app
from rowsight.io.bags.results import result_messages
from rowsight.io.overlay import FrameResults
from tests.io.results_builders import boxes_of, frame_results, read_bag


def _stamp_ns(msg: object) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.fixture(scope="module")
def weeded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A tiny simulated patch (one row, three weeds, a small wrist camera) weeded with ``--out-bag``."""
    from rowsight.apps.simulate import simulate_weeding_scene
    from rowsight.sim.weeding.config import WeedingSceneConfig

    tmp = tmp_path_factory.mktemp("weed_bag")
    cfg = WeedingSceneConfig(rows=1, weeds=(3, 3), wrist_width_px=212, wrist_height_px=120, wrist_fx_px=110.0,
                             stone_density_per_m2=0.0, residue_density_per_m2=0.0)
    simulate_weeding_scene(tmp / "scene", seed=3, config=cfg)
    res = CliRunner().invoke(app, ["weed", str(tmp / "scene"), "--out", str(tmp / "run"), "--no-video",
                                   "--out-bag", str(tmp / "weed.mcap")])
    assert res.exit_code == 0, res.output
    return tmp / "run", tmp / "weed.mcap"


def test_weed_bag_tool_follows_the_cycle_path(weeded: tuple[Path, Path]) -> None:
    """The tool point and the tool marker are where ``path.csv`` has the tool at their times, from the cycle's
    start to its end; the jaws are shown closed at every grasp, at the grasp's point."""
    run, bag = weeded
    types, msgs = read_bag(bag)
    assert types["/rowsight/gantry"] == "visualization_msgs/msg/MarkerArray"
    assert types["/rowsight/gantry/tool"] == "geometry_msgs/msg/PointStamped"
    with (run / "path.csv").open() as f:
        path = np.array([[float(v) for v in r.values()] for r in csv.DictReader(f)])
    points = msgs["/rowsight/gantry/tool"]
    t_s = np.array([t for t, _ in points]) / 1e9
    got = np.array([[m.point.x, m.point.y, m.point.z] for _, m in points])
    want = np.column_stack([np.interp(t_s, path[:, 0], path[:, i]) for i in (1, 2, 3)])
    np.testing.assert_allclose(got, want, atol=1e-4)
    assert np.all(np.diff(t_s) > 0) and t_s[0] == 0 and t_s[-1] == pytest.approx(path[-1, 0], abs=1e-3)
    assert len(points) > path[-1, 0] / 0.2, "the tool is sampled over the whole cycle"
    assert {m.header.frame_id for _, m in points} == {"gantry"}
    tools = [(t, next(mk for mk in a.markers if mk.ns == "tool")) for t, a in msgs["/rowsight/gantry"]]
    np.testing.assert_allclose([[mk.pose.position.x, mk.pose.position.y, mk.pose.position.z] for _, mk in tools],
                               got, atol=1e-9)
    cycle = json.loads((run / "cycle.json").read_text())
    assert cycle["grasps"]
    for g in cycle["grasps"]:  # the jaws close at the grasp's time: closed from there until the release
        k = int(np.searchsorted(t_s, g["t_s"] + 0.5 * 0.3))
        assert tools[k][1].text.startswith("gripper closed"), (g, tools[k][1].text)
        np.testing.assert_allclose(got[int(np.searchsorted(t_s, g["t_s"] - 1e-9))], g["xyz_m"], atol=1e-3)


def test_weed_bag_targets_end_in_the_cycles_states(weeded: tuple[Path, Path]) -> None:
    """Every target starts pending (or approaching), goes through the state machine and ends in the state
    ``cycle.json`` records; the plan's image comes once, with its overlay and detections."""
    run, bag = weeded
    _, msgs = read_bag(bag)
    history: dict[int, list[str]] = {}
    for _, a in msgs["/rowsight/gantry"]:
        for mk in a.markers:
            if mk.ns == "targets":
                history.setdefault(mk.id, []).append(mk.text)
    cycle = json.loads((run / "cycle.json").read_text())
    assert {pid: h[-1] for pid, h in history.items()} == {t["plant_id"]: t["state"] for t in cycle["targets"]}
    picked = [t["plant_id"] for t in cycle["targets"] if t["state"] == "done"]
    assert picked and all(history[p][:1] in (["pending"], ["approach"]) for p in picked)
    assert all({"descend", "grasp", "lift", "drop"} <= set(history[p]) for p in picked)
    plan = json.loads((run / "plan.json").read_text())
    assert len(msgs["/rowsight/image"]) == len(msgs["/rowsight/annotations"]) == len(msgs["/rowsight/detections"]) == 1
    ann = msgs["/rowsight/annotations"][0][1]
    assert len(ann.circles) == len(plan["targets"])
    labels = [t.text for t in ann.texts]
    assert sum(s.startswith("keep-out") for s in labels) == len(plan["keep_out"]) > 0
    assert sum(s.startswith(("crop", "weed")) for s in labels) == len(plan["plants"])
    assert {h.hypothesis.class_id for d in msgs["/rowsight/detections"][0][1].detections for h in d.results} <= {
        "crop", "weed"}


def test_a_planned_only_run_publishes_the_plan_alone(weeded: tuple[Path, Path], tmp_path: Path) -> None:
    """A real scene (no cycle on the simulated gantry) gives one result: the top image with the plan's overlay."""
    from rowsight.apps.weed import run_weeding
    from rowsight.io.weeding_scene import read_scene, write_scene

    sim = read_scene(weeded[0].parent / "scene")
    write_scene(tmp_path / "real", top=sim.top, wrist_intrinsics=sim.wrist_intrinsics, T_tool_camera=sim.T_tool_camera,
                crop=sim.crop)
    got: list[FrameResults] = []
    res = run_weeding(tmp_path / "real", tmp_path / "out", video=False, on_frame=got.append)
    assert res.cycle is None and len(got) == 1
    assert got[0].gantry is None and got[0].image is not None and got[0].overlay is not None
    assert len(got[0].overlay) >= len(got[0].detections) > 0


def _outcome(pid: int, trace: list[tuple[str, float]], state: State) -> TargetOutcome:
    return TargetOutcome(pid, state, trace=trace)


@pytest.mark.parametrize(("t_s", "tool_x", "closed", "active", "state"), [
    (0.0, 0.0, False, 1, "approach"),
    (1.0, 0.5, False, 1, "descend"),
    (2.5, 1.0, True, 1, "lift"),
    (4.0, 1.0, False, -1, ""),
])
def test_gantry_states_at_times(t_s: float, tool_x: float, closed: bool, active: int, state: str) -> None:
    """The tool is interpolated along the path, the jaws are as the path's last row by then says, the active
    target is the one in a working state; target 2 was settled earlier (no trace) and stays so."""
    path = np.array([[0.0, 0.0, 0, 0.3, 0], [2.0, 1.0, 0, 0.3, 0], [2.2, 1.0, 0, 0.3, 1], [3.0, 1.0, 0, 0.3, 0],
                     [4.0, 1.0, 0, 0.3, 0]])
    cycle = CycleResult([_outcome(1, [("pending", 0.0), ("approach", 0.0), ("descend", 1.0), ("lift", 2.2),
                                      ("done", 3.0)], State.DONE), _outcome(2, [], State.SKIPPED)], set(), 0,
                        path=path)
    states = dict(gantry_states(cycle, {1: (1.0, 0.0, 0.05)}, sample_s=0.5))
    g = states[t_s]
    assert (g.tool_xyz_gantry_m[0], g.gripper_closed, g.active_target, g.active_state) == pytest.approx(
        (tool_x, closed, active, state))
    first = states[0.0]
    assert dict(zip(first.target_ids.tolist(), first.target_states, strict=True)) == {1: "approach", 2: "skipped"}
    assert np.isnan(first.target_xyz_gantry_m[1]).all()
    assert states[0.5].target_ids.size == 0, "only targets whose state changed are listed"


def test_gantry_and_command_messages() -> None:
    """The gantry's markers and tool point, the steering command's twist and reason (a stop zeroes the twist)."""
    for k, (v, w, reason) in enumerate([(0.5, 0.0, ""), (0.5, 0.1, ""), (0.0, 0.0, "stop: row lost")]):
        msgs = result_messages(frame_results(k))
        assert (msgs["cmd_vel"].linear.x, msgs["cmd_vel"].angular.z) == pytest.approx((v, w))
        assert msgs["cmd_reason"].data == reason
        tool, target = msgs["gantry"].markers
        assert (tool.ns, tool.text, target.ns, target.id, target.text) == (
            "tool", f"gripper {'closed' if k == 1 else 'open'} · #7 descend", "targets", 7, "descend")
        assert (msgs["gantry_tool"].point.x, target.pose.position.z) == pytest.approx((0.1 * k, 0.05))
        assert _stamp_ns(msgs["gantry_tool"]) == frame_results(k).t_ns


def test_paced_replays_at_the_clocks_pace() -> None:
    """A paced sink waits until each result's time (relative to the first) has passed on the wall clock."""
    now, slept, got = [100.0], [], []

    def sleep(s: float) -> None:
        slept.append(s)
        now[0] += s

    sink = paced(got.append, speed=2.0, clock=lambda: now[0], sleep=sleep)
    for t_s in (5.0, 5.0, 6.0, 9.0):
        sink(FrameResults(1, int(t_s * 1e9)))
    assert slept == pytest.approx([0.5, 1.5]) and len(got) == 4


def test_spray_bag_holds_the_detections_of_its_frames(tmp_path: Path) -> None:
    """``rowsight spray --out-bag``: each frame's detections (det.txt's boxes) beside its tracks, same stamps."""
    from rowsight.io.mot import MotRecords, read_mot, write_mot
    from rowsight.sim.topdown import TopDownSimulator, write_sequence

    seq = write_sequence(TopDownSimulator().run("straight", seed=1, frames=20), tmp_path / "seq", write_images=False)
    gt = read_mot(seq / "gt" / "gt.txt")
    write_mot(seq / "det" / "det.txt", MotRecords(gt.frame, np.full(len(gt), -1), gt.xyxy, np.ones(len(gt))),
              kind="det")
    res = CliRunner().invoke(app, ["spray", str(seq), "--ledger", f"sqlite:///{tmp_path / 'l.db'}", "--out",
                                   str(tmp_path / "o"), "--no-images", "--odometry", str(seq / "odometry.csv"),
                                   "--out-bag", str(tmp_path / "s.mcap")])
    assert res.exit_code == 0, res.output
    _, msgs = read_bag(tmp_path / "s.mcap")
    dets, tracks = msgs["/rowsight/detections"], msgs["/rowsight/tracks"]
    assert [t for t, _ in dets] == [t for t, _ in tracks] and len(dets) == 20
    for k, (_, m) in enumerate(dets):
        want = gt.xyxy[gt.frame == k + 1]
        np.testing.assert_allclose(boxes_of(m).reshape(-1, 4), want, atol=1e-6)
