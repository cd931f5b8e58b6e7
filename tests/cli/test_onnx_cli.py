"""``rowsight detect|track --detector onnx``: det.txt, detections.json, classes/ maps; bad models exit 2 in one line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowsight.apps.detect import CROP, SOIL, WEED, class_map
from rowsight.core.detections import Detections
from rowsight.io.coco import read_coco
from tests.detect.onnx_builders import constant_model, names_meta, rows, v8_output

#: Two instances over one input box [16, 24, 48, 40]: a carrot (0.9, the left half of the input) and a weed
#: (0.8, everywhere). On a 128 × 64 image (r = 0.5, 16 padding rows) the box is [32, 16, 96, 48].
BOX = [32, 32, 32, 16]


def rowsight(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rowsight", *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def case(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("onnx-cli")
    protos = np.full((1, 2, 16, 16), -10.0, np.float32)
    protos[0, 0, :, :8] = 10.0
    protos[0, 1] = 10.0
    pred = v8_output(rows([BOX, BOX], [[0.9, 0.0, 0.0], [0.0, 0.8, 0.0]], coefs=[[1.0, 0.0], [0.0, 1.0]]))
    constant_model(d / "seg.onnx", {"output0": pred, "output1": protos},
                   metadata=names_meta(["carrot", "weed", "lettuce"]))
    (d / "images").mkdir()
    rng = np.random.default_rng(0)
    for name in ("a", "b"):
        cv2.imwrite(str(d / "images" / f"{name}.png"), rng.integers(0, 255, (64, 128, 3), dtype=np.uint8))
    (d / "bad.onnx").write_text("not a model\n")
    return d


def test_detect_with_crop_and_masks_writes_det_coco_and_classes(case: Path, tmp_path: Path) -> None:
    out = rowsight("detect", case / "images", "--out", tmp_path, "--detector", "onnx", "--model", case / "seg.onnx",
                   "--crop", "carrot", "--masks")
    assert out.returncode == 0, out.stderr
    det = (tmp_path / "det.txt").read_text().splitlines()
    assert det == ["1,-1,32.00,16.00,64.00,32.00,0.9000,-1,-1,-1", "1,-1,32.00,16.00,64.00,32.00,0.8000,-1,-1,-1",
                   "2,-1,32.00,16.00,64.00,32.00,0.9000,-1,-1,-1", "2,-1,32.00,16.00,64.00,32.00,0.8000,-1,-1,-1"]
    coco = read_coco(tmp_path / "detections.json")
    assert coco.categories == {0: "crop", 1: "weed"}
    assert [im.file_name for im in coco.images] == ["a.png", "b.png"]
    assert [a.category_id for a in coco.annotations] == [0, 1, 0, 1]
    assert coco.annotations[0].bbox == (32.0, 16.0, 64.0, 32.0)
    assert all(a.segmentation is not None for a in coco.annotations)
    assert coco.annotations[0].area == 32 * 32 and coco.annotations[1].area == 64 * 32
    expected = np.zeros((64, 128), np.uint8)
    expected[16:48, 64:96] = WEED
    expected[16:48, 32:64] = CROP  # the overlap: the carrot scores higher
    for stem in ("a", "b"):
        got = cv2.imread(str(tmp_path / "classes" / f"{stem}.png"), cv2.IMREAD_UNCHANGED)
        assert got.dtype == np.uint8
        np.testing.assert_array_equal(got, expected)
        veg = cv2.imread(str(tmp_path / "masks" / f"{stem}.png"), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(veg, np.where(expected > 0, 255, 0).astype(np.uint8))


def test_detect_without_crop_keeps_the_model_classes(case: Path, tmp_path: Path) -> None:
    out = rowsight("detect", case / "images", "--out", tmp_path, "--detector", "onnx", "--model", case / "seg.onnx")
    assert out.returncode == 0, out.stderr
    doc = json.loads((tmp_path / "detections.json").read_text())
    assert [c["name"] for c in doc["categories"]] == ["carrot", "weed", "lettuce"]
    assert "segmentation" not in doc["annotations"][0] and not (tmp_path / "classes").exists()


def test_every_detector_writes_detections_json(case: Path, tmp_path: Path) -> None:
    out = rowsight("detect", case / "images", "--out", tmp_path)
    assert out.returncode == 0, out.stderr
    coco = read_coco(tmp_path / "detections.json")
    assert coco.categories == {0: "plant"} and len(coco.images) == 2


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (("--detector", "onnx", "--model", "{case}/bad.onnx"), "bad.onnx: expected an ONNX model"),
        (("--detector", "onnx", "--model", "{case}/nope.onnx"), "nope.onnx: expected an ONNX model file"),
        (("--detector", "onnx", "--model", "{case}/seg.onnx", "--crop", "potato"), "(carrot, weed, lettuce)"),
        (("--crop", "carrot"), "--crop: the 'vegetation' detector has no option 'crop'"),
        (("--detector", "crops", "--model", "{case}/seg.onnx"), "--model: the 'crops' detector has no option"),
        (("--detector", "onnx", "--model", "{case}/seg.onnx", "--threads", "0"), "threads"),
        (("--detector", "yolo",), "unknown detector 'yolo'; known: crops, onnx, vegetation"),
    ],
)
def test_bad_models_and_options_exit_2_in_one_line(case: Path, tmp_path: Path, args: tuple[str, ...],
                                                    fragment: str) -> None:
    out = rowsight("detect", case / "images", "--out", tmp_path / "o", *(a.format(case=case) for a in args))
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: "), out.stderr
    assert fragment in lines[0], lines[0]


def test_track_takes_the_onnx_detector(case: Path, tmp_path: Path) -> None:
    out = rowsight("track", case / "images", "--out", tmp_path / "t.txt", "--tracker", "sort", "--detector", "onnx",
                   "--model", case / "seg.onnx")
    assert out.returncode == 0, out.stderr
    rows_ = (tmp_path / "t.txt").read_text().splitlines()
    assert len(rows_) == 4 and rows_[0].startswith("1,1,32.00,16.00,64.00,32.00")


def test_class_map_overlaps_go_to_the_higher_score() -> None:
    masks = np.zeros((3, 4, 6), bool)
    masks[0, :, 0:4] = True  # weed, 0.5
    masks[1, :, 2:6] = True  # crop, 0.7: wins over the weed where they overlap
    masks[2, 0, :] = True  # weed, 0.9: wins everywhere in row 0
    d = Detections(np.array([[0, 0, 4, 4], [2, 0, 6, 4], [0, 0, 6, 1]], float), scores=[0.5, 0.7, 0.9],
                   class_ids=[1, 0, 1], masks=masks)
    got = class_map(d, (4, 6))
    np.testing.assert_array_equal(got, [[WEED] * 6] + [[WEED, WEED, CROP, CROP, CROP, CROP]] * 3)
    assert class_map(Detections.empty(), (2, 3)).tolist() == [[SOIL] * 3] * 2
