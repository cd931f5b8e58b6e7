"""``rowsight train radius``: a tiny run writes a model the characterizer loads; bench seeds are refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("sklearn")
pytest.importorskip("skl2onnx")

from rowsight.core.errors import InputError
from rowsight.detect.radius_model import RADIUS_FEATURES, RadiusModel
from rowsight.train.radius import RadiusTraining, train_radius


def test_a_tiny_training_run_writes_a_loadable_model_with_its_cross_validation(tmp_path):
    job = RadiusTraining(tmp_path / "r.onnx", seeds=(300, 301), work=tmp_path / "scenes", frames=1, trees=5,
                         folds=2, min_samples=5)
    seen = []
    path = train_radius(job, "rowsight train radius --test", lambda what, i, n: seen.append(what))
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["features"] == list(RADIUS_FEATURES) and meta["seeds"] == "300-301"
    assert meta["samples"] >= 5 and meta["command"] == "rowsight train radius --test"
    cv = meta["cross_validation"]
    assert cv["by"] == "whole scenes" and cv["before"]["e_R_pct"] > 0 and cv["after"]["e_R_pct"] > 0
    assert "scenes" in seen and "folds" in seen
    model = RadiusModel(path)
    k = model.ratio(np.ones((3, len(RADIUS_FEATURES)), np.float32))
    assert np.all(np.abs(k - 1) <= job.max_change + 1e-12)
    assert (tmp_path / "scenes" / "strips300" / "scene.json").is_file()  # reused by a second run


@pytest.mark.parametrize("seeds", [(5,), (100, 300), (119,)])
def test_report_and_tuning_seeds_are_never_training_data(tmp_path, seeds):
    with pytest.raises(InputError, match="seeds"):
        train_radius(RadiusTraining(tmp_path / "r.onnx", seeds=seeds, work=tmp_path), "x")
    assert not (tmp_path / "r.onnx").exists()
