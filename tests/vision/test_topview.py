"""Top-view instances: vegetation points rasterised on a metric grid and split at their necks."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.vision.topview import largest_part_per_label, topview_instances


def disc_points(cx: float, cy: float, r: float, spacing: float = 0.003) -> np.ndarray:
    g = np.arange(-r, r + spacing, spacing)
    xx, yy = np.meshgrid(g, g)
    keep = xx ** 2 + yy ** 2 <= r ** 2
    return np.column_stack([xx[keep] + cx, yy[keep] + cy])


@pytest.mark.parametrize(("discs", "n"), [
    ([(0.0, 0.0, 0.15)], 1),
    ([(0.0, 0.0, 0.15), (0.28, 0.0, 0.15)], 2),            # overlapping canopies: a neck between them
    ([(0.0, 0.0, 0.15), (0.5, 0.0, 0.10)], 2),             # apart
    ([(0.0, 0.0, 0.15), (0.17, 0.0, 0.008)], 1),           # a speck beside a plant is no seed
])
def test_discs_are_counted(discs: list[tuple[float, float, float]], n: int) -> None:
    pts = np.vstack([disc_points(*d) for d in discs])
    tv = topview_instances(pts)
    assert tv.n == n
    first = disc_points(*discs[0])
    assert np.all(tv.point_labels[: len(first)][np.hypot(*first.T) < 0.1] == tv.point_labels[0])


def test_thin_attachment_is_opened_away() -> None:
    plant = disc_points(0.0, 0.0, 0.15)
    strip = np.column_stack([np.linspace(0.15, 0.30, 60), np.zeros(60)])  # a 1-point-wide weed leaf
    tv = topview_instances(np.vstack([plant, strip]), open_m=0.025)
    assert tv.n == 1 and np.all(tv.point_labels[len(plant) + 20:] == 0)


def test_nan_points_get_no_label_and_bad_input_is_refused() -> None:
    pts = np.vstack([disc_points(0.0, 0.0, 0.1), [[np.nan, np.nan]]])
    tv = topview_instances(pts)
    assert tv.point_labels[-1] == 0 and tv.n == 1
    assert topview_instances(np.full((3, 2), np.nan)).n == 0
    with pytest.raises(InputError):
        topview_instances(np.zeros((3, 3)))
    with pytest.raises(InputError, match="cells"):
        topview_instances(np.array([[0.0, 0.0], [1e4, 1e4]]))


def test_largest_part_per_label() -> None:
    lab = np.zeros((20, 20), np.int32)
    lab[2:10, 2:10] = 1
    lab[15:17, 15:17] = 1   # a stray part of label 1
    lab[2:10, 12:18] = 2
    out = largest_part_per_label(lab, 2)
    assert np.all(out[15:17, 15:17] == 0)
    assert (out == 1).sum() > 30 and (out == 2).sum() > 20
