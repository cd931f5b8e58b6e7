import math

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.core.transforms import Pose2D, Transform3D, wrap_angle


@pytest.mark.parametrize("a, b", [((1, 2, 0.3), (-0.5, 0.2, -1.2)), ((0, 0, math.pi), (1, 0, 0))])
def test_pose2d_compose_matches_matrices(a, b):
    pa, pb = Pose2D(*a), Pose2D(*b)
    np.testing.assert_allclose((pa @ pb).matrix(), pa.matrix() @ pb.matrix(), atol=1e-12)


def test_pose2d_inverse_and_apply():
    p = Pose2D(1.0, -2.0, 0.7)
    pts = np.array([[0.1, 0.2], [3.0, -1.0]])
    np.testing.assert_allclose(p.inverse().apply(p.apply(pts)), pts, atol=1e-12)
    ident = p @ p.inverse()
    assert abs(ident.x_m) < 1e-12 and abs(ident.yaw_rad) < 1e-12


def test_pose2d_from_matrix_round_trip():
    p = Pose2D(0.3, 0.4, -2.0)
    q = Pose2D.from_matrix(p.matrix())
    assert q.as_tuple() == pytest.approx(p.as_tuple())


def test_wrap_angle():
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)
    np.testing.assert_allclose(wrap_angle(np.array([0.0, 2 * math.pi + 0.1])), [0.0, 0.1], atol=1e-12)


def test_pose_rejects_nan():
    with pytest.raises(InputError):
        Pose2D(math.nan, 0, 0)


def test_transform3d_roundtrip_and_validation():
    T = Transform3D.from_xyz_rpy([0.1, 0.2, 1.5], [0.1, -0.2, 0.3])
    pts = np.random.default_rng(1).normal(size=(5, 3))
    np.testing.assert_allclose(T.inverse().apply(T.apply(pts)), pts, atol=1e-12)
    np.testing.assert_allclose((T @ T.inverse()).matrix(), np.eye(4), atol=1e-12)
    with pytest.raises(InputError):
        Transform3D(np.diag([1.0, 1.0, -1.0]), np.zeros(3))
    with pytest.raises(InputError):
        Transform3D.from_matrix(np.eye(3))
