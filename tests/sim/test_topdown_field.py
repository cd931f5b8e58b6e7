"""The field: rows, spacing, sizes, weeds, and a field that depends on the seed only."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.sim.topdown import CROP, WEED, RowLayout
from rowsight.sim.topdown.field import make_field
from tests.sim.conftest import small_sim


def _field(**kw: object):
    args = {"seed": 3, **kw}
    return make_field(RowLayout(), (0.0, 10.0), (-0.6, 0.6), **args)  # type: ignore[arg-type]


def test_crops_sit_on_the_rows_at_the_configured_spacing() -> None:
    f = _field(missing_rate=0.0)
    crops = f.class_ids == CROP
    for r, y in enumerate(RowLayout().rows_y_m):
        in_row = crops & (f.row == r)
        assert np.all(np.abs(f.y_field_m[in_row] - y) <= 2 * 0.015 + 1e-9)
        gaps = np.diff(np.sort(f.x_field_m[in_row]))
        assert 0.30 <= np.median(gaps) <= 0.35
        assert gaps.min() >= 0.30 - 4 * 0.015 and gaps.max() <= 0.35 + 4 * 0.015
    assert set(f.stage[crops].tolist()) <= {1, 2, 3, 4} and len(set(f.stage[crops].tolist())) >= 2


def test_missing_plants_and_weed_density() -> None:
    full, holes = _field(missing_rate=0.0), _field(missing_rate=0.2)
    n_full, n_holes = int((full.class_ids == CROP).sum()), int((holes.class_ids == CROP).sum())
    assert 0.7 * n_full < n_holes < 0.9 * n_full
    weeds = int((_field(weed_density_per_m2=8.0).class_ids == WEED).sum())
    assert 0.6 * 8.0 * 12.0 < weeds < 1.25 * 8.0 * 12.0  # a few land under crops and are dropped
    assert int((_field(weed_density_per_m2=0.0).class_ids == WEED).sum()) == 0


def test_cabbage_is_larger_than_lettuce() -> None:
    let, cab = _field(crop="lettuce"), _field(crop="cabbage")
    assert np.median(cab.radius_m[cab.class_ids == CROP]) > 1.2 * np.median(
        let.radius_m[let.class_ids == CROP]
    )
    assert set(cab.species[cab.class_ids == CROP].tolist()) == {"cabbage"}
    with pytest.raises(ValueError, match="known: lettuce, cabbage"):
        _field(crop="tomato")


def test_one_seed_is_one_field_whatever_the_scenario() -> None:
    a = small_sim().run("straight", seed=9)
    b = small_sim().run("back-and-forth", seed=9)

    def crops_between(run, lo: float, hi: float) -> set[tuple[float, float]]:
        p = run.plants
        sel = (p.class_ids == CROP) & (p.x_field_m > lo) & (p.x_field_m < hi)
        return set(zip(p.x_field_m[sel].round(9), p.y_field_m[sel].round(9), strict=True))

    assert crops_between(a, 0.5, 2.5) == crops_between(b, 0.5, 2.5)
    assert len(crops_between(a, 0.5, 2.5)) >= 8
    c = small_sim().run("straight", seed=10)
    assert crops_between(a, 0.5, 2.5) != crops_between(c, 0.5, 2.5)
