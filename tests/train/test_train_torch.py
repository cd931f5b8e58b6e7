"""A tiny end-to-end training run and its ONNX export (only where PyTorch is installed: the train extra)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rowsight.train.augment import AugmentConfig
from rowsight.train.data import CLASS_NAMES
from rowsight.train.fit import TrainConfig, export_onnx, train
from rowsight.train.model import STRIDES
from tests.train.test_train_data import make_sample

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")


def test_train_and_export_yolov8_layout(tmp_path: Path) -> None:
    samples = [make_sample([(20, 30, 80, 90), (150, 100, 200, 150)]), make_sample([(40, 40, 120, 110)])]
    cfg = TrainConfig(iterations=3, batch=2, width=8, warmup=1, threads=1,
                      augment=AugmentConfig(crop_px=64, input_px=128))
    model = train(samples, CLASS_NAMES, cfg)
    out = export_onnx(model, CLASS_NAMES, tmp_path / "m.onnx", input_px=128, provenance={"command": "test"})
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    (inp,) = sess.get_inputs()
    assert inp.name == "images" and list(inp.shape) == [1, 3, 128, 128]
    n = sum((128 // s) ** 2 for s in STRIDES)
    (y,) = sess.run(None, {"images": np.zeros((1, 3, 128, 128), np.float32)})
    assert y.shape == (1, 4 + len(CLASS_NAMES), n)
    assert np.isfinite(y).all() and (y[0, 4:] >= 0).all() and (y[0, 4:] <= 1).all()
    assert (y[0, 2:4] > 0).all()  # widths and heights
    meta = sess.get_modelmeta().custom_metadata_map
    assert meta["names"] == repr(dict(enumerate(CLASS_NAMES)))
    assert json.loads(meta["imgsz"]) == [128, 128]
    assert json.loads(meta["rowsight"])["command"] == "test"
    # the same model in PyTorch gives the same outputs (the export is exact)
    from rowsight.train.model import export_wrapper

    x = np.random.default_rng(0).random((1, 3, 128, 128), dtype=np.float32)
    ref = export_wrapper(model)(torch.from_numpy(x)).detach().numpy()
    (got,) = sess.run(None, {"images": x})
    np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-3)
