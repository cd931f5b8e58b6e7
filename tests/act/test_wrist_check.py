"""``DetectorWristCheck``: the paper's wrist-camera cases from a detector's plants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rowsight.act.weeding import KeepOut, PickTarget
from rowsight.act.weeding.wrist import DetectorWristCheck
from rowsight.core.camera import Camera
from rowsight.core.plants import Plants
from rowsight.core.rgbd import RGBDImage
from tests.act.test_weeding_builders import make_plants


class FakeDetector:
    def __init__(self, plants: Plants) -> None:
        self.plants = plants

    def detect(self, rgbd: RGBDImage) -> Plants:
        return self.plants


def rgbd() -> RGBDImage:
    cam = Camera.nadir(0.3, 64, 48, 40.0, forward_offset_m=0.4, lateral_offset_m=0.4)
    return RGBDImage(np.zeros((48, 64, 3), np.uint8), np.full((48, 64), 0.3, np.float32), cam)


TARGET = PickTarget(plant_id=5, row=0, xyz_m=(0.40, 0.40, 0.04), radius_m=0.02, height_m=0.08)


@pytest.mark.parametrize("rows, kind, keep_out", [
    ([], "none", False),
    ([{"x": 0.50, "y": 0.50}], "none", False),                       # 141 mm away: another plant
    ([{"x": 0.41, "y": 0.40, "crop": True, "d": 0.1}], "crop", False),  # the wrist calls it a crop
    ([{"x": 0.41, "y": 0.40}], "weed", False),
    ([{"x": 0.41, "y": 0.40}, {"x": 0.40, "y": 0.45, "crop": True}], "weed", False),  # nearest decides
])
def test_the_wrist_cases(rows, kind, keep_out):
    obs = DetectorWristCheck(FakeDetector(make_plants(rows)), ()).check(TARGET, rgbd())
    assert obs.kind == kind and obs.overlaps_keep_out is keep_out and obs.reason
    if kind == "weed":
        assert obs.xyz_m is not None and obs.xyz_m[:2] == pytest.approx((0.41, 0.40))


def test_a_refined_point_inside_a_crop_keep_out_is_flagged():
    box = KeepOut(1, (0.405, 0.35, -1.0), (0.50, 0.45, 0.15))
    obs = DetectorWristCheck(FakeDetector(make_plants([{"x": 0.41, "y": 0.40}])), (box,)).check(
        TARGET, rgbd())
    assert obs.kind == "weed" and obs.overlaps_keep_out and "crop 1" in obs.reason


@pytest.mark.parametrize("h, expect_wrist_z", [(0.08, True), (0.02, False), (math.nan, False)])
def test_the_wrist_height_is_used_only_when_it_saw_the_plant_tall(h, expect_wrist_z):
    plants = make_plants([{"x": 0.41, "y": 0.40, "h": h, "soil": 0.01}])
    obs = DetectorWristCheck(FakeDetector(plants), ()).check(TARGET, rgbd())
    assert obs.xyz_m is not None
    assert obs.xyz_m[2] == pytest.approx(0.01 + h / 2 if expect_wrist_z else TARGET.xyz_m[2])
