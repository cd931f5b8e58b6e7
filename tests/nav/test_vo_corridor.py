"""rowsight.nav.vo on the rendered corridor (plants, weeds, leaves, body vibration): metric scale from the ground."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.trajectory import Trajectory
from rowsight.eval.vo import evaluate_vo
from rowsight.nav.vo import MonocularVO, VOConfig

corridor = pytest.importorskip("rowsight.sim.corridor")
from rowsight.sim.corridor.plants import LEAF, STALK, WEED  # noqa: E402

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


@pytest.mark.parametrize("gate_m, gated", [(0.1, True), (0.0, False)])
def test_a_frame_from_farther_ahead_is_an_implausible_motion_change(gate_m: float, gated: bool) -> None:
    """Frame 16 shows the view from 0.6 m ahead (a dropped stretch, a mislabelled frame): the motion to it is
    measured, but no rover gains that speed in one frame, so the gate predicts it instead of jumping."""
    world = corridor.CorridorWorld.generate(7, corridor.CorridorConfig())
    path = corridor.drive(world, 30, None)
    gt = path.trajectory()
    # Soil features on plants kept (vegetation_exg=0): with the mask this seed keeps too few ground features
    # across the jump to measure it at all, and the test is about what the gate does with a measured jump.
    vo = MonocularVO(VOConfig(max_step_change_m=gate_m, vegetation_exg=0.0), world.camera)
    steps = []
    for i in range(20):
        j = i + 9 if i == 16 else i  # poses are ~7 cm apart
        frame = world.render(path.poses[j], float(path.pitch_rad[j]), float(path.roll_rad[j]))
        steps.append(vo.process(frame.image_bgr, float(gt.t_s[i])))
    reasons = [s.reason for s in steps]
    assert ("implausible motion change" in reasons[16]) == gated, reasons[14:18]
    xy = np.array([s.T_world_robot.matrix()[:2, 3] for s in steps])
    step_16 = float(np.linalg.norm(xy[16] - xy[15]))
    true_step = float(np.linalg.norm(gt.matrices[16][:2, 3] - gt.matrices[15][:2, 3]))
    if gated:
        assert not steps[16].ok and step_16 < 2 * true_step  # predicted at about the last speed
    else:
        assert steps[16].ok and step_16 > 4 * true_step  # measured: the jump is in the trajectory


def _plant_ground_features(vo: MonocularVO, labels: np.ndarray) -> tuple[int, int]:
    """(ground features of the first keyframe, how many of them sit on a plant's pixels)."""
    st = vo._state
    assert st is not None
    ground = np.all(np.isfinite(st.key_ground), axis=1) & (
        np.linalg.norm(st.key_ground, axis=1) < vo.config.max_ground_range_m)
    uv = np.round(st.key_pts[ground]).astype(np.int64)
    on_plant = np.isin(labels[uv[:, 1], uv[:, 0]], [STALK, LEAF, WEED])
    return int(ground.sum()), int(on_plant.sum())


@pytest.mark.parametrize("seed", [7, 21])
def test_soil_features_are_not_taken_on_plants(seed: int) -> None:
    """Weeds and leaves stand above the ground: a soil feature on them reads the motion too long. With the
    vegetation mask no soil feature sits on a plant's pixels; without it (``vegetation_exg=0``) some do."""
    world = corridor.CorridorWorld.generate(seed, corridor.CorridorConfig())
    path = corridor.drive(world, 2, None)
    frame = world.render(path.poses[0], float(path.pitch_rad[0]), float(path.roll_rad[0]))
    found = {}
    for threshold in (0.0, VOConfig().vegetation_exg):
        vo = MonocularVO(VOConfig(vegetation_exg=threshold), world.camera)
        vo.process(frame.image_bgr, 0.0)
        found[threshold] = _plant_ground_features(vo, frame.labels)
    n_masked, on_plant_masked = found[VOConfig().vegetation_exg]
    assert found[0.0][1] >= 10  # the scene has weeds and leaves where soil features would be taken
    assert n_masked >= 50 and on_plant_masked == 0
