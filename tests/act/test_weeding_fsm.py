"""The per-target state machine: the paper's four wrist cases, not found, refinement, timeouts, faults."""

from __future__ import annotations

import pytest

from rowsight.act.weeding import GantryConfig, SimulatedGantry, State, TargetMachine, WristObservation, plan_picks
from rowsight.act.weeding.fsm import wrist_camera_pose
from tests.act.test_weeding_builders import FakeWrist, fake_capture, make_plants

CROP = {"x": 0.40, "y": 0.40, "crop": True, "d": 0.10, "h": 0.12, "id": 1}
WEED = {"x": 0.40, "y": 0.20, "d": 0.02, "id": 7}  # pick point (0.4, 0.2, 0.04)


def _run(answer: WristObservation | None = None, cfg: GantryConfig | None = None, claim: bool = True,
         **sim: object):
    cfg = cfg or GantryConfig()
    plan = plan_picks(make_plants([CROP, WEED]), cfg)
    (target,) = plan.targets
    drv = SimulatedGantry(gantry=cfg, **sim)  # type: ignore[arg-type]
    claims, grasps = [], []
    wrist = FakeWrist({7: answer} if answer is not None else {})
    fsm = TargetMachine(drv, wrist, fake_capture, cfg, plan, lambda t, xyz: claims.append((t.plant_id, xyz)) or claim,
                        lambda t, xyz: grasps.append((t.plant_id, xyz)))
    out = fsm.run(target, cfg.bins_xy_m[plan.bins[0]], plan.bins[0])
    return out, drv, claims, grasps, wrist


def test_both_cameras_say_weed_and_it_is_picked():
    out, drv, claims, grasps, wrist = _run()
    assert out.state is State.DONE and out.reason == ""
    assert [s for s, _ in out.trace] == ["pending", "approach", "confirm", "refine", "claim", "descend", "grasp",
                                         "lift", "drop", "done"]
    assert claims == [(7, (0.4, 0.2, 0.04))] and grasps == [(7, (0.4, 0.2, 0.04))]
    assert [g.close for g in drv.grips] == [True, False]
    assert out.grasp_t_s < out.release_t_s and not out.gripper_closed
    # the wrist image was taken at the approach height: 20 mm over the weed's top (80 mm), camera offset
    # applied (10 cm up: 12 cm from the top, inside the 7–50 cm range); the release happened at rest at the
    # bin's height
    assert wrist.calls[0][1] == pytest.approx((0.4, 0.25, 0.20))
    plan = plan_picks(make_plants([CROP, WEED]))
    b = plan.bins[0]
    assert drv.grips[1].xyz_m == pytest.approx((*GantryConfig().bins_xy_m[b], plan.drop_height(b)))
    # the claim came before the jaws closed
    t_claim = dict(out.trace)["claim"]
    assert t_claim <= out.grasp_t_s


@pytest.mark.parametrize(("answer", "text"), [
    (WristObservation("crop", reason="lettuce leaf"), "sees a crop"),                   # top wrong, wrist right
    (WristObservation("weed", overlaps_keep_out=True), "inside a crop keep-out"),      # wrist sees crop volume
    (WristObservation("none"), "not found"),                                           # already pulled
])
def test_wrist_disagreements_skip_the_target_without_touching_it(answer, text):
    out, drv, claims, grasps, _ = _run(answer)
    assert out.state is State.SKIPPED and text in out.reason
    assert claims == [] and grasps == [] and drv.grips == []
    assert out.wrist == answer


def test_both_wrong_the_pick_happens_and_both_opinions_are_recorded():
    """A crop both cameras call a weed: the machine cannot know; it picks and records what the wrist said."""
    answer = WristObservation("weed", reason="p_crop 0.1")
    out, _, _, grasps, _ = _run(answer)
    assert out.state is State.DONE and out.wrist == answer and grasps


@pytest.mark.parametrize(("dx", "used"), [(0.02, (0.42, 0.2, 0.05)), (0.045, (0.4, 0.2, 0.04))])
def test_refinement_within_the_limit_is_used_and_a_larger_one_ignored(dx, used):
    out, drv, claims, _, _ = _run(WristObservation("weed", (0.4 + dx, 0.2, 0.05)))
    assert out.state is State.DONE
    assert out.pick_xyz_m == pytest.approx(used) and claims[0][1] == pytest.approx(used)
    assert drv.grips[0].xyz_m == pytest.approx(used)


def test_a_refined_point_the_jaws_cannot_reach_falls_back_to_the_planned_one():
    # crop keep-out (10 mm margin) spans y in [0.34, 0.46]; jaws 20 mm: y = 0.315 is refused; the planned point
    # (0.4, 0.2) was checked by the plan, so the grasp happens there, never at the refused one
    out, drv, claims, _, _ = _run(WristObservation("weed", (0.4, 0.325, 0.04)), GantryConfig(max_refine_m=0.2))
    assert out.state is State.DONE and out.refine_m == 0.0
    assert drv.grips[0].xyz_m[:2] == pytest.approx((0.4, 0.2)) and claims[0][1][:2] == pytest.approx((0.4, 0.2))


def test_a_refined_point_outside_the_workspace_falls_back_to_the_planned_one():
    out, drv, _, _, _ = _run(WristObservation("weed", (0.4, 0.2 - 0.21, 0.04)), GantryConfig(max_refine_m=0.3))
    assert out.state is State.DONE and drv.grips[0].xyz_m[:2] == pytest.approx((0.4, 0.2))


def test_a_rejected_claim_is_not_grasped():
    out, drv, claims, grasps, _ = _run(claim=False)
    assert out.state is State.SKIPPED and "claim rejected" in out.reason
    assert claims and grasps == [] and drv.grips == []


# commands of one pick: approach move 0, wait 1, confirm dwell 2, descend move 3, wait 4, grasp 5, lift move 6,
# wait 7, drop move 8, wait 9, release 10
@pytest.mark.parametrize(("kind", "k", "at", "claimed", "closed"), [
    ("fail_at", 0, "approach", False, False),
    ("timeout_at", 1, "approach", False, False),
    ("fail_at", 2, "confirm", False, False),
    ("fail_at", 3, "descend", True, False),
    ("timeout_at", 5, "grasp", True, False),
    ("fail_at", 7, "lift", True, True),
    ("fail_at", 10, "drop", True, True),
])
def test_driver_faults_safe_stop_in_the_state_they_hit(kind, k, at, claimed, closed):
    out, drv, _, grasps, _ = _run(**{kind: (k,)})
    assert out.state is State.SAFE_STOP and out.reason.startswith(at + ":")
    assert out.claimed is claimed and out.gripper_closed is closed and bool(grasps) is closed
    assert drv.stopped and out.trace[-1][0] == "safe_stop"
    assert drv.move_to((0.1, 0.1, 0.3)).ok is False  # the gantry stays stopped


def test_a_state_that_takes_too_long_is_a_timeout():
    out, *_ = _run(cfg=GantryConfig(wrist_capture_s=2.0, state_timeout_s=1.5))
    assert out.state is State.SAFE_STOP and out.reason.startswith("timeout in confirm")


def test_a_move_that_does_not_finish_in_time_is_a_fault():
    out, *_ = _run(cfg=GantryConfig(state_timeout_s=0.3))
    assert out.state is State.SAFE_STOP and "not finished after 0.3 s" in out.reason


def test_wrist_camera_pose_looks_down():
    T = wrist_camera_pose((0.1, 0.2, 0.25), GantryConfig())
    assert T.t_m.tolist() == pytest.approx([0.1, 0.25, 0.35])
    assert T.R[2, 2] == -1.0
