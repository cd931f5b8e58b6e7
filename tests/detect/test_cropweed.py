"""The crop/weed classifier: the shipped one, one trained here, bad models, and the onnx detector using it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rowsight.core.errors import ConfigError, InputError
from rowsight.core.frame import Frame
from rowsight.detect.cropweed import CropWeedClassifier, shipped_classifier
from rowsight.detect.onnx import OnnxDetector
from rowsight.vision.plant_features import FEATURE_NAMES, FEATURES_VERSION, PlantFeatures
from tests.detect.onnx_builders import v8_model

NAMES = ["carrot", "weed", "lettuce"]
BOXES = [[32, 32, 32, 16], [12, 28, 8, 8]]


def features(n: int, seed: int = 0) -> PlantFeatures:
    rng = np.random.default_rng(seed)
    return PlantFeatures(rng.normal(size=(n, len(FEATURE_NAMES))).astype(np.float32), np.ones(n, np.int64))


def frame() -> Frame:
    img = np.full((50, 100, 3), (60, 80, 110), np.uint8)
    img[15:35, 30:70] = (40, 160, 60)
    img[15:22, 12:22] = (40, 150, 70)
    return Frame(img, 0, 0.0)


def trained(path: Path, crop: str = "carrot") -> tuple[Path, object]:
    """A classifier trained here on synthetic features (crop = first feature positive)."""
    pytest.importorskip("sklearn")
    pytest.importorskip("skl2onnx")
    from rowsight.train.cropweed import CropClassifierTraining, export_classifier, fit_classifier

    f = features(400)
    y = (f.values[:, 0] > 0).astype(np.int64)
    clf = fit_classifier(f.values, y, CropClassifierTraining(path, max_iter=20, max_depth=2))
    return export_classifier(clf, path, crop, {"command": "test"}), clf


def test_the_shipped_classifier_names_carrot_and_this_rowsights_features() -> None:
    assert shipped_classifier() is not None
    clf = CropWeedClassifier()
    assert clf.info.crop == "carrot" and clf.info.features == FEATURE_NAMES
    assert clf.info.features_version == FEATURES_VERSION and clf.info.provenance.get("command")
    p = clf.probabilities(features(5))
    assert p.shape == (5,) and ((p >= 0) & (p <= 1)).all()
    assert clf.probabilities(features(0)).shape == (0,)


def test_a_trained_classifier_runs_as_scikit_learn_predicts(tmp_path: Path) -> None:
    path, sk = trained(tmp_path / "c.onnx")
    clf = CropWeedClassifier(path)
    f = features(50, seed=1)
    np.testing.assert_allclose(clf.probabilities(f), sk.predict_proba(f.values)[:, 1], atol=1e-5)
    assert clf.info.provenance == {"command": "test"}


def test_a_yolo_model_is_not_a_classifier(tmp_path: Path) -> None:
    m = v8_model(tmp_path / "m.onnx", BOXES, [[0.9, 0, 0], [0, 0.8, 0]], names=NAMES)
    with pytest.raises(InputError, match="kind 'crop_weed'") as exc:
        CropWeedClassifier(m)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("change", [{"features_version": FEATURES_VERSION + 1}, {"features": ["a", "b"]},
                                    {"kind": "other"}, {"crop": None, "features": None}])
def test_a_classifier_of_other_features_is_refused(tmp_path: Path, change: dict[str, object]) -> None:
    onnx = pytest.importorskip("onnx")
    path, _ = trained(tmp_path / "c.onnx")
    model = onnx.load(str(path))
    entry = next(p for p in model.metadata_props if p.key == "rowsight")
    meta = json.loads(entry.value) | change
    entry.value = json.dumps(meta)
    onnx.save(model, str(path))
    with pytest.raises(InputError) as exc:
        CropWeedClassifier(path)
    assert "\n" not in str(exc.value) and str(path) in str(exc.value)


def test_a_missing_classifier_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        CropWeedClassifier(tmp_path / "none.onnx")


def test_the_detector_decides_with_a_classifier_when_given(tmp_path: Path) -> None:
    m = v8_model(tmp_path / "m.onnx", BOXES, [[0.9, 0, 0], [0, 0.8, 0]], names=NAMES)
    path, _ = trained(tmp_path / "c.onnx")
    plain = OnnxDetector(m, crop="carrot")  # a model of one's own keeps its decisions ("auto")
    assert plain.classifier is None
    d0 = plain.detect(frame())
    assert d0.class_ids.tolist() == [0, 1] and "p_crop" not in d0.data
    np.testing.assert_allclose(d0.data["crop_confidence"], d0.scores)
    det = OnnxDetector(m, crop="carrot", crop_classifier=str(path), row_prior=True)
    d = det.detect(frame())
    p = d.data["p_crop"]
    assert p.shape == (2,) and ((p >= 0) & (p <= 1)).all()
    decided = np.where(d.data["row_rescued"], True, np.where(d.data["row_vetoed"], False, p >= 0.5))
    assert d.class_ids.tolist() == np.where(decided, 0, 1).tolist()
    np.testing.assert_allclose(d.data["crop_confidence"], np.where(decided, p, 1 - p))
    assert d.data["model_class"].tolist() == [0, 1]


def test_empty_detections_carry_the_classifier_columns(tmp_path: Path) -> None:
    m = v8_model(tmp_path / "m.onnx", BOXES, [[0.1, 0, 0], [0, 0.1, 0]], names=NAMES)
    path, _ = trained(tmp_path / "c.onnx")
    d = OnnxDetector(m, crop="carrot", crop_classifier=str(path), row_prior=True).detect(frame())
    assert len(d) == 0
    assert set(d.data) == {"model_class", "crop_confidence", "p_crop", "row_vetoed", "row_rescued"}


def test_a_classifier_for_another_crop_is_refused(tmp_path: Path) -> None:
    m = v8_model(tmp_path / "m.onnx", BOXES, [[0.9, 0, 0], [0, 0.8, 0]], names=NAMES)
    path, _ = trained(tmp_path / "c.onnx", crop="lettuce")
    with pytest.raises(InputError, match="trained for the crop 'carrot'"):
        OnnxDetector(m, crop="carrot", crop_classifier=str(path))


def test_the_shipped_model_uses_the_shipped_classifier_for_its_crop_only() -> None:
    assert OnnxDetector(crop="carrot").classifier is not None
    assert OnnxDetector(crop="lettuce").classifier is None
    assert OnnxDetector(crop="carrot", crop_classifier="none").classifier is None


@pytest.mark.parametrize("kwargs", [{"row_prior": True}, {"crop_classifier": "c.onnx"}])
def test_classifier_options_need_a_crop(kwargs: dict[str, object]) -> None:
    with pytest.raises(ConfigError, match="--crop NAME"):
        OnnxDetector(**kwargs)  # type: ignore[arg-type]
