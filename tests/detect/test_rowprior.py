"""The intra-row spacing prior: a fitted row, vetoes and rescues."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.detect.rowprior import apply_row_prior, fit_row, fit_rows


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


# ------------------------------------------------------------------------------------------ several rows
def grid(rows: int = 3, per_row: int = 4, row_spacing: float = 0.25, spacing: float = 0.25, angle_deg: float = 3.0,
         jitter: float = 0.01, seed: int = 0) -> np.ndarray:
    """Crop centres of *rows* parallel rows (gantry metres), rotated by *angle_deg*."""
    rng = np.random.default_rng(seed)
    xs, ys = np.meshgrid(np.arange(per_row) * spacing, np.arange(rows) * row_spacing)
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    t = np.radians(angle_deg)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    return pts @ R.T + 0.1 + rng.uniform(-jitter, jitter, pts.shape)


@pytest.mark.parametrize(("rows", "row_spacing", "spacing", "angle"), [
    (3, 0.25, 0.25, 3.0), (2, 0.30, 0.20, -5.0), (4, 0.20, 0.30, 0.0), (1, 0.25, 0.25, 10.0),
])
def test_parallel_rows_are_fitted_with_their_spacings(rows: int, row_spacing: float, spacing: float,
                                                      angle: float) -> None:
    crops = grid(rows, 4, row_spacing, spacing, angle)
    weeds = np.random.default_rng(1).uniform(0.0, 0.9, (6, 2))
    c = np.vstack([crops, weeds])
    p = np.concatenate([np.full(len(crops), 0.9), np.full(len(weeds), 0.2)])
    fit = fit_rows(c, np.full(len(c), 0.06), p, unit="m", direction_hint=(1.0, 0.0))
    assert fit.ok and fit.reason == "" and len(fit.rows) == rows and fit.unit == "m"
    assert abs(np.degrees(np.arctan2(fit.direction[1], fit.direction[0]))) % 180 == pytest.approx(abs(angle), abs=1.5)
    assert fit.plant_spacing == pytest.approx(spacing, abs=0.02)
    if rows > 1:
        assert fit.row_spacing == pytest.approx(row_spacing, abs=0.02)
    else:
        assert np.isnan(fit.row_spacing)
    assert (fit.nearest_row(crops) == np.repeat(np.arange(rows), 4)).all()
    assert fit.distances(crops).max() < 0.02


def test_pixels_and_metres_give_the_same_decisions() -> None:
    crops = grid()
    extra = np.array([[0.1 + 0.5 * np.cos(np.radians(3)), 0.2 + 0.1], [0.45, 0.23], [0.36, 0.36 + 0.01]])
    c = np.vstack([crops, extra])
    p = np.concatenate([np.full(len(crops), 0.9), [0.7, 0.2, 0.4]])
    p[5] = 0.35  # a crop the classifier doubted: rescued in its row's gap
    fm = fit_rows(c, np.full(len(c), 0.06), p, unit="m")
    fp = fit_rows(c * 800 + 17, np.full(len(c), 48.0), p, unit="px")
    dm, dp = fm.decide(c, np.full(len(c), 0.06), p), fp.decide(c * 800 + 17, np.full(len(c), 48.0), p)
    assert dm.is_crop.tolist() == dp.is_crop.tolist()
    assert dm.rescued[5] and not dm.is_crop[-2]
    assert dm.vetoed.tolist() == dp.vetoed.tolist() and dm.rescued.tolist() == dp.rescued.tolist()


@pytest.mark.parametrize(("p", "reason"), [([0.9, 0.1, 0.1, 0.1], "1 crop candidate"), ([0.5, 0.5, 0.1, 0.1],
                                                                                         "support 1.00 below 2")])
def test_no_row_is_a_failed_fit_that_changes_nothing(p: list[float], reason: str) -> None:
    c = np.array([[0.0, 0.0], [0.3, 0.0], [0.1, 0.4], [0.5, 0.5]])
    fit = fit_rows(c, np.full(4, 0.05), p)
    assert not fit.ok and reason in fit.reason and fit.rows == ()
    assert np.isinf(fit.distances(c)).all() and (fit.nearest_row(c) == -1).all()
    d = fit.decide(c, np.full(4, 0.05), p)
    assert d.is_crop.tolist() == [x >= 0.5 for x in p] and not d.vetoed.any() and not d.rescued.any()


def test_the_fit_stops_when_the_next_row_has_too_little_support() -> None:
    crops = grid(2, 4)
    c = np.vstack([crops, [[0.2, 0.9], [0.6, 0.95]]])
    p = np.concatenate([np.full(8, 0.9), [0.6, 0.6]])
    fit = fit_rows(c, np.full(len(c), 0.06), p)
    assert len(fit.rows) == 2 and "below 2" in fit.stop_reason


def test_bad_input_to_fit_rows_is_one_line() -> None:
    with pytest.raises(InputError) as exc:
        fit_rows(np.zeros((3, 2)), np.ones(3), np.ones(3), max_rows=0)
    assert "\n" not in str(exc.value)
    with pytest.raises(InputError):
        fit_rows(np.full((3, 2), np.nan), np.ones(3), np.ones(3))


def test_a_row_made_by_doubtful_plants_is_no_row() -> None:
    c = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [0.3, 0.0], [0.5, 0.6]])
    p = np.array([0.6, 0.45, 0.45, 0.6, 0.1])  # one line's support is 2.1, but its crops alone give 1.2
    assert fit_row(c, np.full(len(c), 0.05), p).ok
    fit = fit_rows(c, np.full(len(c), 0.05), p)
    assert not fit.ok and "below 2" in fit.reason
    d = fit.decide(c, np.full(len(c), 0.05), p)
    assert d.is_crop.tolist() == (p >= 0.5).tolist() and (d.row == -1).all()


@pytest.mark.parametrize(("x_m", "phase", "rescued"), [
    (0.50, None, True),    # one spacing from the nearest crop: where a crop grows
    (0.50, 0.25, True),
    (0.625, None, True),   # one and a half spacings: any gap rescues without the phase check
    (0.625, 0.25, False),  # ... but no crop grows there
])
def test_the_phase_check_rescues_only_at_a_crops_place(x_m: float, phase: float | None, rescued: bool) -> None:
    xs = np.array([0.0, 0.25, 1.0, 1.25])  # rows at y = 0.2 and 0.45, 0.25 m spacing, crops at 0.5 and 0.75 missing
    c = np.vstack([np.column_stack([xs, np.full(4, 0.2)]), np.column_stack([xs, np.full(4, 0.45)]), [[x_m, 0.2]]])
    p = np.concatenate([np.full(8, 0.95), [0.15]])
    fit = fit_rows(c, np.full(len(c), 0.06), p, unit="m", direction_hint=(1.0, 0.0))
    d = fit.decide(c, np.full(len(c), 0.06), p, rescue_frac=0.4, rescue_floor=0.1, phase_frac=phase)
    assert bool(d.rescued[-1]) is rescued and bool(d.is_crop[-1]) is rescued
