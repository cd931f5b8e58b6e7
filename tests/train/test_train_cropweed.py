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


# ------------------------------------------------------------------------------ simulated weeding scenes
@pytest.mark.parametrize(("text", "seeds"), [("1000-1003", (1000, 1001, 1002, 1003)), ("3,5,9", (3, 5, 9)),
                                             ("0-2,7", (0, 1, 2, 7)), ("4,4", (4,))])
def test_seed_lists_and_ranges(text: str, seeds: tuple[int, ...]) -> None:
    from rowsight.train.cropweed import parse_seeds

    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "a-b", "5-2", "-3", "1.5"])
def test_bad_seed_lists_are_one_line(text: str) -> None:
    from rowsight.train.cropweed import parse_seeds

    with pytest.raises(InputError) as exc:
        parse_seeds(text)
    assert "\n" not in str(exc.value)


def test_parts_are_labelled_by_their_majority_instance() -> None:
    from rowsight.train.cropweed import part_labels

    parts = np.array([[1, 1, 1, 2, 2, 3], [1, 1, 0, 2, 2, 3]])
    inst = np.array([[7, 7, 8, 8, 0, 0], [0, 8, 0, 8, 9, 0]])  # part 1: 7,7,8,8 → tie → lowest id 7; part 3: none
    assert part_labels(parts, inst, np.array([7, 9])).tolist() == [1, 0, 0]
    assert part_labels(parts, inst, np.array([8])).tolist() == [0, 1, 0]


def test_real_sets_are_carrot_only() -> None:
    with pytest.raises(InputError, match="carrot"):
        CropClassifierTraining(Path("x.onnx"), cwfid=Path("cwfid"), crop="lettuce")


def test_a_classifier_trained_on_simulated_scenes_names_its_crop(tmp_path: Path) -> None:
    pytest.importorskip("sklearn")
    pytest.importorskip("skl2onnx")
    pytest.importorskip("rowsight.sim.weeding")
    from rowsight.detect.cropweed import CropWeedClassifier
    from rowsight.train.cropweed import train_crop_classifier

    out = train_crop_classifier(CropClassifierTraining(tmp_path / "l.onnx", sim_weeding=(1000,), crop="lettuce",
                                                       jitter_copies=0, max_iter=5, max_depth=2), "test")
    clf = CropWeedClassifier(out)
    assert clf.info.crop == "lettuce"
    assert clf.info.provenance["data"]["sim_weeding"]["seeds"] == "1000-1000"
