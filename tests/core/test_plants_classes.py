"""Plants.class_names (validated against the class ids) and Plants.in_frame (yaw-only frame changes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.core.plants import Plants
from rowsight.core.transforms import Transform3D

FOUR = ("cabbage", "red_cabbage", "small_cabbage", "small_red_cabbage")


def plants(class_ids=(0, 1), class_names=("crop", "weed"), frame="robot") -> Plants:
    n = len(class_ids)
    det = Detections(np.tile([0.0, 0.0, 10.0, 10.0], (n, 1)), class_ids=np.asarray(class_ids))
    z = np.full(n, 0.01)
    return Plants(np.arange(1, n + 1), det, np.column_stack([np.arange(n) + 1.0, np.arange(n) * 0.5, z]),
                  np.full(n, 0.2), np.full(n, 0.3), np.full(n, 0.05), np.full(n, 0.15), z, z + 0.15, np.ones(n),
                  frame, {"radius_m": np.full(n, 0.15)}, class_names)


def test_default_class_names_keep_crop_and_weed() -> None:
    p = plants()
    assert p.class_names == ("crop", "weed") and list(p.is_crop) == [True, False]


@pytest.mark.parametrize(("ids", "names", "ok"), [
    ((0, 1, 2, 3), FOUR, True), ((0, 4), FOUR, False), ((0, 2), ("crop", "weed"), False), ((0,), (), False),
    ((0,), ("a", "a"), False),
])
def test_class_ids_must_be_named(ids, names, ok) -> None:
    if ok:
        p = plants(ids, names)
        assert p.class_names == names and p.is_crop.all()
        assert p[[1, 3]].class_names == names and p.with_data(x=np.zeros(4)).class_names == names
        assert Plants.empty("robot", names).class_names == names
    else:
        with pytest.raises(InputError):
            plants(ids, names)


def test_in_frame_moves_positions_and_heights() -> None:
    p = plants((0, 3), FOUR)
    yaw = math.radians(30)
    R = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
    T = Transform3D(R, np.array([-0.35, 0.1, -0.55]))
    q = p.in_frame(T, "arm")
    assert q.frame == "arm" and q.class_names == FOUR
    np.testing.assert_allclose(q.xyz_m, p.xyz_m @ R.T + T.t_m)
    np.testing.assert_allclose(q.soil_z_m, p.soil_z_m - 0.55)
    np.testing.assert_allclose(q.top_z_m, p.top_z_m - 0.55)
    np.testing.assert_allclose(q.height_m, p.height_m)
    np.testing.assert_allclose(q.data["radius_m"], p.data["radius_m"])
    back = q.in_frame(T.inverse(), "robot")
    np.testing.assert_allclose(back.xyz_m, p.xyz_m, atol=1e-12)


def test_in_frame_refuses_a_tilt() -> None:
    T = Transform3D.from_xyz_rpy([0, 0, 0], [0.1, 0, 0])
    with pytest.raises(InputError, match="keeps z up"):
        plants().in_frame(T, "tilted")
