"""rowsight.nav.vo on the rendered corridor (plants, weeds, leaves, body vibration): metric scale from the ground."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.trajectory import Trajectory
from rowsight.eval.vo import evaluate_vo
from rowsight.nav.vo import MonocularVO, VOConfig

corridor = pytest.importorskip("rowsight.sim.corridor")

FRAMES = 30


@pytest.mark.parametrize("seed", [7])
def test_metric_vo_on_a_rendered_corridor(seed: int) -> None:
    world = corridor.CorridorWorld.generate(seed, corridor.CorridorConfig())
    path = corridor.drive(world, FRAMES, None)
    gt = path.trajectory()
    vo = MonocularVO(VOConfig(), world.camera)
    steps = []
    for i, pose in enumerate(path.poses):
        frame = world.render(pose, float(path.pitch_rad[i]), float(path.roll_rad[i]))
        steps.append(vo.process(frame.image_bgr, float(gt.t_s[i])))
    assert sum(not s.ok for s in steps[1:]) <= 2, [s.reason for s in steps if not s.ok]
    est = Trajectory.from_matrices(gt.t_s, np.stack([s.T_world_robot.matrix() for s in steps]))
    m = evaluate_vo(est, gt)
    assert m.distance_m > 1.0
    assert m.scale_error < 0.05  # metric: no scale was given, the camera height made it
    assert m.ate_m < 0.03 * m.distance_m


@pytest.mark.parametrize("gate_mps, gated", [(1.0, True), (0.0, False)])
def test_a_frame_from_farther_ahead_is_an_implausible_speed_change(gate_mps: float, gated: bool) -> None:
    """Frame 16 shows the view from 0.6 m ahead (a dropped stretch, a mislabelled frame): the motion to it is
    measured, but no rover gains that speed in one frame, so the gate predicts it instead of jumping."""
    world = corridor.CorridorWorld.generate(7, corridor.CorridorConfig())
    path = corridor.drive(world, 30, None)
    gt = path.trajectory()
    vo = MonocularVO(VOConfig(max_speed_change_mps=gate_mps), world.camera)
    steps = []
    for i in range(20):
        j = i + 9 if i == 16 else i  # poses are ~7 cm apart
        frame = world.render(path.poses[j], float(path.pitch_rad[j]), float(path.roll_rad[j]))
        steps.append(vo.process(frame.image_bgr, float(gt.t_s[i])))
    reasons = [s.reason for s in steps]
    assert ("implausible speed change" in reasons[16]) == gated, reasons[14:18]
    xy = np.array([s.T_world_robot.matrix()[:2, 3] for s in steps])
    step_16 = float(np.linalg.norm(xy[16] - xy[15]))
    true_step = float(np.linalg.norm(gt.matrices[16][:2, 3] - gt.matrices[15][:2, 3]))
    if gated:
        assert not steps[16].ok and step_16 < 2 * true_step  # predicted at about the last speed
    else:
        assert steps[16].ok and step_16 > 4 * true_step  # measured: the jump is in the trajectory
