"""rowsight labels convert: rowsight detect's files become a YOLO dataset; bad input gives one line, exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowsight.io.coco import read_coco
from rowsight.io.yolo import dataset_names, read_yolo_labels


def rowsight(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rowsight", *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def detected(tmp_path_factory) -> tuple[Path, Path]:
    """Two images of green discs on soil and rowsight detect's output for them."""
    root = tmp_path_factory.mktemp("labels")
    images = root / "images"
    images.mkdir()
    for k in range(2):
        img = np.full((120, 160, 3), (40, 70, 110), np.uint8)
        for x in (40, 110):
            cv2.circle(img, (x, 40 + 30 * k), 14, (40, 170, 60), -1)
        cv2.imwrite(str(images / f"f{k + 1}.png"), img)
    out = rowsight("detect", images, "--out", root / "det", "--detector", "vegetation")
    assert out.returncode == 0, out.stderr
    return images, root / "det"


def test_detections_json_to_yolo(detected, tmp_path):
    images, det = detected
    out = rowsight("labels", "convert", det / "detections.json", "--from", "coco", "--to", "yolo",
                   "--images", images, "--out", tmp_path / "ds")
    assert out.returncode == 0, out.stderr
    assert "2 images" in out.stdout
    n = len(read_coco(det / "detections.json").annotations)
    labels = [read_yolo_labels(tmp_path / "ds" / "labels" / f"f{k}.txt") for k in (1, 2)]
    assert sum(len(x) for x in labels) == n >= 4
    assert (tmp_path / "ds" / "images" / "f1.png").is_file()
    assert dataset_names(tmp_path / "ds") == tuple(read_coco(det / "detections.json").categories.values())


def test_det_txt_to_coco(detected, tmp_path):
    images, det = detected
    out = rowsight("labels", "convert", det / "det.txt", "--from", "mot", "--to", "coco", "--images", images,
                   "--out", tmp_path / "d.json")
    assert out.returncode == 0, out.stderr
    coco = read_coco(tmp_path / "d.json")
    ref = read_coco(det / "detections.json")
    assert [im.file_name for im in coco.images] == [im.file_name for im in ref.images]
    assert np.allclose(sorted(a.bbox for a in coco.annotations), sorted(a.bbox for a in ref.annotations), atol=0.01)


def test_bad_label_line_is_one_line(tmp_path):
    (tmp_path / "ds" / "images").mkdir(parents=True)
    (tmp_path / "ds" / "labels").mkdir()
    cv2.imwrite(str(tmp_path / "ds" / "images" / "a.jpg"), np.zeros((8, 8, 3), np.uint8))
    (tmp_path / "ds" / "labels" / "a.txt").write_text("0 0.5 0.5 0.1 0.1\n0 0.5 0.5\n")
    (tmp_path / "ds" / "classes.txt").write_text("plant\n")
    out = rowsight("labels", "convert", tmp_path / "ds", "--from", "yolo", "--to", "coco", "--out", tmp_path / "x.json")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "a.txt:2: expected 5 values" in lines[0]
