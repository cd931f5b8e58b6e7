"""Batched circle fits against the single fit and known circles."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.vision.circles import fit_circle, fit_circles, row_median


def _arc(cx: float, cy: float, r: float, n: int, span: float, noise: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.linspace(0, span, n, endpoint=False)
    return np.column_stack([cx + r * np.cos(t), cy + r * np.sin(t)]) + rng.normal(0, noise, (n, 2))


@pytest.mark.parametrize(("cx", "cy", "r", "n", "span", "noise"), [
    (0.0, 0.0, 1.0, 72, 2 * np.pi, 0.0),
    (0.4, -0.2, 0.15, 40, 2 * np.pi, 0.002),
    (1.0, 2.0, 0.2, 30, np.pi, 0.001),      # half an outline hidden
    (-3.0, 0.5, 0.05, 5, 2 * np.pi, 0.0),
])
def test_batched_fit_matches_known_circles(cx: float, cy: float, r: float, n: int, span: float,
                                           noise: float) -> None:
    pts = _arc(cx, cy, r, n, span, noise, seed=n)
    pad = np.full((2, 80, 2), np.nan)
    pad[0, :n] = pts
    pad[1, :n] = pts[::-1] + 1.0
    valid = np.isfinite(pad[..., 0])
    fits = fit_circles(pad, valid, iterations=8)
    single = fit_circle(pts, iterations=8)
    assert fits.ok.all() and list(fits.n) == [n, n]
    tol = 1e-6 + 5 * noise
    assert fits.cx[0] == pytest.approx(cx, abs=tol) and fits.cy[0] == pytest.approx(cy, abs=tol)
    assert fits.r[0] == pytest.approx(r, abs=tol) and fits.r[1] == pytest.approx(fits.r[0], abs=1e-9)
    assert fits.cx[1] == pytest.approx(fits.cx[0] + 1.0, abs=1e-9)
    assert fits.cx[0] == pytest.approx(single.cx, abs=max(tol, 1e-6))
    assert fits.r[0] == pytest.approx(single.r, abs=max(tol, 1e-6))


def test_too_few_points_and_bad_shapes() -> None:
    pts = np.array([[[0.0, 0.0], [2.0, 0.0], [np.nan, np.nan]]])
    fits = fit_circles(pts, np.array([[True, True, True]]))
    assert not fits.ok[0] and fits.cx[0] == pytest.approx(1.0) and fits.r[0] == pytest.approx(1.0)
    with pytest.raises(InputError):
        fit_circles(np.zeros((3, 2)), np.ones(3, bool))


@pytest.mark.parametrize(("values", "valid", "expected"), [
    ([[3.0, 1.0, 2.0]], [[True, True, True]], [2.0]),
    ([[3.0, 1.0, 2.0, 9.0]], [[True, True, True, True]], [2.5]),
    ([[3.0, 1.0, 2.0]], [[True, False, True]], [2.5]),
    ([[3.0, 1.0]], [[False, False]], [np.nan]),
])
def test_row_median(values: list, valid: list, expected: list) -> None:
    np.testing.assert_allclose(row_median(np.array(values), np.array(valid)), expected)


def test_batched_symmetric_3x3_solve_matches_lapack_and_flags_singular_systems() -> None:
    from rowsight.vision.circles import _inverse_trace_xy, _solve_sym3

    rng = np.random.default_rng(3)
    A = rng.normal(size=(20, 3, 3))
    M = A @ A.transpose(0, 2, 1) + 0.1 * np.eye(3)
    g = rng.normal(size=(20, 3))
    entries = (M[:, 0, 0], M[:, 0, 1], M[:, 0, 2], M[:, 1, 1], M[:, 1, 2], M[:, 2, 2])
    want = np.linalg.solve(M, g[..., None])[..., 0]
    np.testing.assert_allclose(_solve_sym3(*entries, *g.T).T, want, rtol=1e-9, atol=1e-12)
    inv = np.linalg.inv(M)
    np.testing.assert_allclose(_inverse_trace_xy(*entries), inv[:, 0, 0] + inv[:, 1, 1], rtol=1e-9)
    one = np.ones(1)
    singular = (one, 2 * one, 3 * one, 4 * one, 6 * one, 9 * one)  # [[1, 2, 3], [2, 4, 6], [3, 6, 9]]: rank 1
    assert not np.isfinite(_solve_sym3(*singular, one, one, one)).all()
