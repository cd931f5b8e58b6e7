"""The intra-row spacing prior: a fitted row, vetoes and rescues."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.detect.rowprior import apply_row_prior, fit_row


def row_scene() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Five crops on the line v = 0.2·u + 100 every 100 px (one gap at u = 300), and two weeds off it."""
    us = np.array([0.0, 100, 200, 400, 500])
    crops = np.column_stack([us, 0.2 * us + 100])
    weeds = np.array([[150.0, 300.0], [450.0, -100.0]])
    centres = np.vstack([crops, weeds])
    sizes = np.full(len(centres), 40.0)
    p = np.array([0.9, 0.8, 0.9, 0.7, 0.9, 0.2, 0.1])
    return centres, sizes, p


def test_the_row_is_fitted_from_the_crop_candidates() -> None:
    c, s, p = row_scene()
    fit = fit_row(c, s, p)
    assert fit.ok and fit.reason == ""
    slope = fit.direction[1] / fit.direction[0]
    assert slope == pytest.approx(0.2, abs=1e-6)
    assert fit.inliers.tolist() == [True] * 5 + [False] * 2
    assert fit.spacing_px == pytest.approx(100 * np.hypot(1, 0.2))
    assert fit.support == pytest.approx(p[:5].sum())
    np.testing.assert_allclose(fit.distances_px(c[:5]), 0, atol=1e-9)


@pytest.mark.parametrize(("p", "reason"), [
    ([0.9, 0.1, 0.1], "1 crop candidate"),
    ([0.1, 0.1, 0.1], "0 crop candidate"),
    ([0.5, 0.5, 0.1], "support 1.00 below 2"),
])
def test_too_little_evidence_is_a_failed_fit_that_says_why(p: list[float], reason: str) -> None:
    c = np.array([[0.0, 0], [100, 0], [50, 80]])
    fit = fit_row(c, np.full(3, 30.0), p)
    assert not fit.ok and reason in fit.reason
    assert np.isinf(fit.distances_px(c)).all()
    d = apply_row_prior(c, np.full(3, 30.0), p)
    assert d.is_crop.tolist() == [x >= 0.5 for x in p] and not d.vetoed.any() and not d.rescued.any()


def test_a_crop_off_the_row_is_vetoed_and_a_weed_in_a_gap_is_rescued() -> None:
    c, s, p = row_scene()
    c = np.vstack([c, [[300.0, 160.0], [205.0, 141.0], [0.0, 400.0]]])  # gap; beside a crop; far off
    s = np.full(len(c), 40.0)
    p = np.concatenate([p, [0.4, 0.4, 0.6]])
    before = (c.copy(), p.copy())
    d = apply_row_prior(c, s, p)
    assert d.fit.ok
    assert d.rescued.tolist() == [False] * 7 + [True, False, False]  # the plant filling the gap only
    assert d.vetoed.tolist() == [False] * 9 + [True]
    assert d.is_crop.tolist() == [True] * 5 + [False, False, True, False, False]
    np.testing.assert_array_equal(c, before[0])
    np.testing.assert_array_equal(p, before[1])


@pytest.mark.parametrize(("c", "s", "p"), [
    (np.zeros((3, 3)), np.ones(3), np.ones(3)),
    (np.zeros((3, 2)), np.ones(2), np.ones(3)),
    (np.zeros((3, 2)), np.ones(3), np.full(3, 1.5)),
    (np.full((3, 2), np.nan), np.ones(3), np.ones(3)),
])
def test_bad_input_is_one_line(c: np.ndarray, s: np.ndarray, p: np.ndarray) -> None:
    with pytest.raises(InputError) as exc:
        fit_row(c, s, p)
    assert "\n" not in str(exc.value)
