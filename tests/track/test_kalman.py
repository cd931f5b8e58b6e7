"""Constant-velocity box Kalman filter: conversions, convergence, and the vectorised bank."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.track.kalman import BoxKalman, xyxy_to_z, z_to_xyxy


def box(cx: float, cy: float, w: float = 40.0, h: float = 60.0) -> np.ndarray:
    return np.array([[cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2]])


def test_box_state_round_trip():
    b = np.array([[10.0, 20.0, 50.0, 80.0], [0.0, 0.0, 1.0, 3.0]])
    z = xyxy_to_z(b)
    assert z[0].tolist() == pytest.approx([30.0, 50.0, 2400.0, 40.0 / 60.0])
    assert np.allclose(z_to_xyxy(z), b)


def test_degenerate_boxes_stay_finite():
    z = xyxy_to_z([[5.0, 5.0, 5.0, 5.0]])
    assert np.all(np.isfinite(z))
    assert np.all(np.isfinite(z_to_xyxy([[0.0, 0.0, -4.0, 0.0]])))


def test_new_filter_predicts_in_place():
    kf = BoxKalman()
    kf.add(box(100, 100))
    assert np.allclose(kf.predict(), box(100, 100))


def test_initial_velocity_is_used():
    kf = BoxKalman()
    kf.add(box(100, 100), velocity=(0.0, 10.0))
    assert np.allclose(kf.predict(), box(100, 110))


def test_learns_constant_velocity():
    kf = BoxKalman()
    kf.add(box(100, 100))
    for i in range(1, 30):
        kf.predict()
        kf.update([0], box(100 + 3 * i, 100 + 5 * i))
    assert kf.velocities()[0] == pytest.approx([3.0, 5.0], abs=0.05)
    assert np.allclose(kf.predict(), box(100 + 3 * 30, 100 + 5 * 30), atol=0.5)


def test_bank_equals_separate_filters():
    rng = np.random.default_rng(0)
    starts = [(100, 100), (300, 200), (500, 900)]
    bank = BoxKalman()
    bank.add(np.concatenate([box(*s) for s in starts]))
    singles = [BoxKalman() for _ in starts]
    for kf, s in zip(singles, starts, strict=True):
        kf.add(box(*s))
    for step in range(10):
        pred = bank.predict()
        rows = [r for r in range(3) if (r + step) % 3]  # some filters miss some frames
        meas = np.concatenate(
            [box(starts[r][0] + 4 * step + rng.normal(), starts[r][1] - 2 * step) for r in rows]
        )
        bank.update(rows, meas)
        for r, kf in enumerate(singles):
            assert np.allclose(kf.predict(), pred[r])
            if r in rows:
                kf.update([0], meas[rows.index(r)])
    assert np.allclose(bank.x, np.concatenate([kf.x for kf in singles]))
    assert np.allclose(bank.P, np.concatenate([kf.P for kf in singles]))


def test_keep_and_add_rows():
    kf = BoxKalman()
    assert kf.add(np.concatenate([box(10, 10), box(20, 20), box(30, 30)])).tolist() == [0, 1, 2]
    kf.keep(np.array([True, False, True]))
    assert len(kf) == 2
    assert np.allclose(kf.boxes(), np.concatenate([box(10, 10), box(30, 30)]))
    assert kf.add(box(40, 40)).tolist() == [2]


def test_area_never_goes_negative():
    kf = BoxKalman()
    kf.add(box(100, 100, 40, 40))
    for i in range(1, 8):
        kf.predict()
        kf.update([0], box(100, 100, 40 - 5 * i, 40 - 5 * i))
    for _ in range(50):
        b = kf.predict()
    assert np.all(np.isfinite(b))
    assert kf.x[0, 2] > 0


def test_covariance_stays_symmetric():
    kf = BoxKalman()
    kf.add(box(0, 0))
    for i in range(20):
        kf.predict()
        kf.update([0], box(i, 2 * i))
    assert np.allclose(kf.P[0], kf.P[0].T)
    assert np.all(np.linalg.eigvalsh(kf.P[0]) > 0)
