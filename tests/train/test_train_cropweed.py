"""Training the crop/weed classifier: weights, jitter, options, and no data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.train.cropweed import CropClassifierTraining, balanced_weights, jitter_boxes


def test_balanced_weights_give_each_kind_of_each_set_the_same_weight() -> None:
    y = np.array([1, 0, 0, 0, 1, 1, 0])
    g = np.array(["a", "a", "a", "a", "b", "b", "b"])
    w = balanced_weights(y, g)
    cells = [w[(g == s) & (y == c)].sum() for s in "ab" for c in (0, 1)]
    np.testing.assert_allclose(cells, cells[0])
    assert w.mean() == pytest.approx(1.0)


@pytest.mark.parametrize("seed", range(4))
def test_jittered_boxes_stay_near_the_plant_and_inside_the_image(seed: int) -> None:
    xyxy = np.array([[10.0, 10, 50, 30], [0, 0, 20, 20], [80, 40, 100, 60]])
    out = jitter_boxes(xyxy, np.random.default_rng(seed), (60, 100))
    assert (out[:, [0, 2]] >= 0).all() and (out[:, [0, 2]] <= 100).all()
    assert (out[:, [1, 3]] >= 0).all() and (out[:, [1, 3]] <= 60).all()
    centre_shift = np.abs((out[:, :2] + out[:, 2:]) / 2 - (xyxy[:, :2] + xyxy[:, 2:]) / 2)
    assert (centre_shift <= 0.25 * (xyxy[:, 2:] - xyxy[:, :2]) + 1e-9).all()


@pytest.mark.parametrize("kwargs", [{"hold_out_fold": 2}, {"jitter_copies": -1}, {"max_iter": 0},
                                    {"learning_rate": 0.0}])
def test_bad_options_are_refused(kwargs: dict[str, object]) -> None:
    with pytest.raises(InputError):
        CropClassifierTraining(Path("x.onnx"), **kwargs)  # type: ignore[arg-type]


def test_no_data_is_one_line(tmp_path: Path) -> None:
    pytest.importorskip("sklearn")
    pytest.importorskip("skl2onnx")
    from rowsight.train.cropweed import train_crop_classifier

    with pytest.raises(InputError, match="training plants"):
        train_crop_classifier(CropClassifierTraining(tmp_path / "c.onnx"))
