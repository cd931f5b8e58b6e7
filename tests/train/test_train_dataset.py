"""rowsight train detector --dataset: a user's YOLO or COCO dataset as training samples."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.io.labels import convert_labels
from rowsight.io.yolo import write_class_names
from rowsight.train.command import DetectorTraining, gather
from rowsight.train.data import CLASS_NAMES
from rowsight.train.dataset import dataset_format, labelled_samples, onto_class_names


def yolo_dataset(root: Path, names: tuple[str, ...] = ("carrot", "weed")) -> Path:
    (root / "images").mkdir(parents=True)
    (root / "labels").mkdir()
    for k in range(2):
        img = np.full((96, 128, 3), (40, 70, 110), np.uint8)
        cv2.rectangle(img, (20, 20), (60, 70), (40, 200, 60), -1)
        cv2.imwrite(str(root / "images" / f"im{k}.png"), img)
        (root / "labels" / f"im{k}.txt").write_text(f"{k % 2} 0.3125 0.4739583 0.3203125 0.53125\n")
    write_class_names(root, names)
    return root


@pytest.mark.parametrize("fmt", ["yolo", "coco"])
def test_labelled_samples(tmp_path, fmt):
    root = yolo_dataset(tmp_path / "ds")
    path = root
    if fmt == "coco":
        path = tmp_path / "ds" / "images" / "labels.json"  # the images beside the .json
        convert_labels(root, "yolo", "coco", path)
    assert dataset_format(path) == fmt
    names, samples = labelled_samples(path)
    assert names == ("carrot", "weed")
    assert [s.class_ids.tolist() for s in samples] == [[0], [1]]
    assert np.allclose(samples[0].xyxy, [[19.5, 20.0, 60.5, 71.0]], atol=0.01)
    assert samples[0].image_bgr.shape == (96, 128, 3) and samples[0].source == "dataset"


def test_dataset_alone_keeps_its_names(tmp_path):
    root = yolo_dataset(tmp_path / "ds", ("bean", "weed"))
    samples, record, names = gather(DetectorTraining(tmp_path / "m.onnx", sim_images=0, dataset=root))
    assert names == ("bean", "weed") and len(samples) == 2
    assert record["dataset"]["class_names"] == ["bean", "weed"]


def test_dataset_with_the_shipped_classes_is_renumbered(tmp_path):
    names, samples = labelled_samples(yolo_dataset(tmp_path / "ds", ("weed", "carrot")))
    mapped = onto_class_names(names, samples)
    assert [CLASS_NAMES[int(s.class_ids[0])] for s in mapped] == ["weed", "carrot"]
    with pytest.raises(InputError, match=r"--sim-images 0.*got 'bean'"):
        onto_class_names(("bean", "weed"), samples, source="ds")


@pytest.mark.parametrize("name", ["missing", "labels.txt"])
def test_bad_dataset_paths(tmp_path, name):
    p = tmp_path / name
    if name.endswith(".txt"):
        p.write_text("")
    with pytest.raises(InputError, match=r"a YOLO dataset folder or a COCO \.json file"):
        dataset_format(p)


def test_train_on_the_dataset_alone(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    from rowsight.train.augment import AugmentConfig
    from rowsight.train.command import train_detector
    from rowsight.train.fit import TrainConfig

    cfg = TrainConfig(iterations=2, batch=2, width=8, warmup=1, threads=1, augment=AugmentConfig(crop_px=64,
                                                                                               input_px=128))
    job = DetectorTraining(tmp_path / "m.onnx", sim_images=0, dataset=yolo_dataset(tmp_path / "ds", ("bean", "weed")),
                           input_px=128, config=cfg)
    out = train_detector(job)
    meta = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"]).get_modelmeta().custom_metadata_map
    assert meta["names"] == repr({0: "bean", 1: "weed"})
    assert json.loads(meta["rowsight"])["data"]["dataset"]["images"] == 2
