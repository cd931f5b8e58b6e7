"""YOLO label files and dataset folders; COCO ↔ YOLO and MOT → COCO conversions."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.io.coco import CocoImage, polygon_mask, read_coco, rle_decode, write_coco
from rowsight.io.labels import coco_to_yolo, convert_labels, mot_to_coco, yolo_to_coco
from rowsight.io.mot import MotRecords, SeqInfo, write_mot, write_seqinfo
from rowsight.io.yolo import (
    dataset_items,
    dataset_names,
    format_yolo_labels,
    parse_yolo_labels,
    read_class_names,
    read_yolo_labels,
    write_class_names,
)

W, H = 64, 48


def write_images(folder: Path, names: list[str], size: tuple[int, int] = (W, H)) -> Path:
    for n in names:
        (folder / n).parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(folder / n), np.full((size[1], size[0], 3), 90, np.uint8))
    return folder


def dets(boxes: list[list[float]], classes: list[int], scores: list[float] | None = None,
         masks: np.ndarray | None = None) -> Detections:
    return Detections(np.array(boxes, dtype=np.float64).reshape(-1, 4), scores=np.array(scores or [1.0] * len(boxes)),
                      class_ids=np.array(classes, dtype=np.int64), masks=masks)


def coco_file(tmp_path: Path, masks: bool = False) -> Path:
    d1 = dets([[2.0, 3.0, 20.5, 17.25], [30.0, 10.0, 60.0, 40.0]], [0, 1], [0.9, 0.4])
    if masks:
        m = np.zeros((2, H, W), bool)
        m[0, 3:17, 2:20] = True
        m[1, 10:40, 30:60] = True
        m[1, 10:20, 30:40] = False  # not a rectangle
        d1 = dets([[2, 3, 20, 17], [30, 10, 60, 40]], [0, 1], [0.9, 0.4], m)
    d2 = dets([], [])
    images = [CocoImage(1, "a.jpg", W, H), CocoImage(2, "b.jpg", W, H)]
    return write_coco(tmp_path / "detections.json", images, [d1, d2], ["crop", "weed"])


@pytest.mark.parametrize(("text", "classes", "boxes"), [
    ("0 0.5 0.5 0.2 0.4\n", [0], [[0.5, 0.5, 0.2, 0.4]]),
    ("# comment\n\n3 0.1 0.2 0.1 0.2\n1 0.5 0.5 1 1\n", [3, 1], [[0.1, 0.2, 0.1, 0.2], [0.5, 0.5, 1, 1]]),
    ("2 0.1 0.1 0.5 0.1 0.5 0.3\n", [2], [[0.3, 0.2, 0.4, 0.2]]),  # a polygon: its box is its extent
    ("0 1.005 0.5 0.2 0.2\n", [0], [[1.0, 0.5, 0.2, 0.2]]),  # rounding slack is clipped
])
def test_parse_lines(text, classes, boxes):
    labels = parse_yolo_labels(text, "a.txt")
    assert labels.class_ids.tolist() == classes
    assert np.allclose(labels.cxcywh, boxes)


@pytest.mark.parametrize(("text", "match"), [
    ("0 0.5 0.5 0.2\n", r"a.txt:1: expected 5 values .*, got 4"),
    ("0 0.5 0.5 0.2 0.2\n0 0.1 0.1 0.2 0.2 0.3 0.3 0.4\n", r"a.txt:2: expected 5 values"),
    ("x 0.5 0.5 0.2 0.2\n", r"a.txt:1: expected numbers, got 'x'"),
    ("1.5 0.5 0.5 0.2 0.2\n", r"a.txt:1: expected an integer class id"),
    ("0 12 0.5 0.2 0.2\n", r"a.txt:1: expected normalised coordinates in 0..1"),
    ("0 0.5 0.5 0 0.2\n", r"a.txt:1: expected a box of positive width and height"),
    ("0 nan 0.5 0.2 0.2\n", r"a.txt:1: expected normalised coordinates"),
    ("\n\n5 0.5 0.5 0.2 0.2\n", r"a.txt:3: expected a class id in 0..1 \(the dataset's 2 names\), got 5"),
])
def test_bad_lines_name_file_and_line(text, match):
    with pytest.raises(InputError, match=match):
        parse_yolo_labels(text, "a.txt", n_classes=2)


def test_format_then_read_keeps_boxes_and_polygons(tmp_path):
    xyxy = np.array([[2.0, 3.0, 20.5, 17.25], [30.0, 10.0, 70.0, 40.0]])  # the second is clipped to the image
    poly = np.array([[10.0, 10.0], [20.0, 10.0], [15.0, 30.0]])
    text = format_yolo_labels([1, 0], xyxy, (W, H), [None, poly])
    (tmp_path / "a.txt").write_text(text)
    labels = read_yolo_labels(tmp_path / "a.txt")
    assert labels.class_ids.tolist() == [1, 0]
    assert np.allclose(labels.xyxy_px(W, H)[0], xyxy[0], atol=1e-3)
    assert labels.polygons[0] is None
    assert np.allclose(labels.polygons[1] * [W, H], poly, atol=1e-3)


@pytest.mark.parametrize(("name", "text", "names"), [
    ("data.yaml", "names: [crop, weed]\n", ("crop", "weed")),
    ("data.yaml", "path: .\nnames:\n  0: crop\n  1: weed\n", ("crop", "weed")),
    ("classes.txt", "crop\n\nweed\n", ("crop", "weed")),
])
def test_class_names(tmp_path, name, text, names):
    (tmp_path / name).write_text(text)
    assert read_class_names(tmp_path / name) == names
    assert dataset_names(tmp_path) == names


@pytest.mark.parametrize(("text", "match"), [
    ("nc: 2\n", "expected a 'names' key"),
    ("names: {0: crop, 2: weed}\n", "ids 0..N-1"),
    ("names: []\n", "a non-empty list"),
])
def test_bad_names(tmp_path, text, match):
    (tmp_path / "data.yaml").write_text(text)
    with pytest.raises(InputError, match=match):
        read_class_names(tmp_path / "data.yaml")


def test_dataset_layout_with_splits(tmp_path):
    root = tmp_path / "ds"
    write_images(root / "images", ["train/img2.jpg", "train/img10.jpg", "val/v1.png"])
    (root / "labels" / "train").mkdir(parents=True)
    (root / "labels" / "train" / "img2.txt").write_text("1 0.5 0.5 0.25 0.5\n")
    write_class_names(root, ["crop", "weed"])
    items = dataset_items(root)
    assert [i.name for i in items] == ["train/img2.jpg", "train/img10.jpg", "val/v1.png"]
    coco = yolo_to_coco(root)
    assert [im.file_name for im in coco.images] == ["train/img2.jpg", "train/img10.jpg", "val/v1.png"]
    assert len(coco.annotations) == 1 and coco.annotations[0].category_id == 1
    assert np.allclose(coco.annotations[0].bbox, [24.0, 12.0, 16.0, 24.0])
    (root / "labels" / "val" / "orphan.txt").parent.mkdir(parents=True)
    (root / "labels" / "val" / "orphan.txt").write_text("")
    with pytest.raises(InputError, match=r"orphan\.txt: expected an image images/val/orphan"):
        dataset_items(root)


@pytest.mark.parametrize("what", ["no images/", "no names"])
def test_dataset_refusals(tmp_path, what):
    if what == "no names":
        write_images(tmp_path / "images", ["a.jpg"])
        with pytest.raises(InputError, match=r"data\.yaml or classes\.txt"):
            yolo_to_coco(tmp_path)
    else:
        with pytest.raises(InputError, match="no images/ folder"):
            dataset_items(tmp_path)


def test_coco_yolo_coco_round_trip(tmp_path):
    src = coco_file(tmp_path)
    write_images(tmp_path / "imgs", ["a.jpg", "b.jpg"])
    res = convert_labels(src, "coco", "yolo", tmp_path / "ds", images=tmp_path / "imgs")
    assert (res.images, res.objects, res.names) == (2, 2, ("crop", "weed"))
    assert sorted(p.name for p in (tmp_path / "ds" / "images").iterdir()) == ["a.jpg", "b.jpg"]
    assert (tmp_path / "ds" / "labels" / "b.txt").read_text() == ""  # a background image keeps its empty file
    convert_labels(tmp_path / "ds", "yolo", "coco", tmp_path / "back.json")
    a, b = read_coco(src), read_coco(tmp_path / "back.json")
    assert b.categories == a.categories == {0: "crop", 1: "weed"}
    assert [(im.file_name, im.width, im.height) for im in b.images] == [("a.jpg", W, H), ("b.jpg", W, H)]
    assert [x.category_id for x in b.annotations] == [x.category_id for x in a.annotations]
    assert np.allclose([x.bbox for x in b.annotations], [x.bbox for x in a.annotations], atol=1e-3)


def test_min_score_and_renumbered_categories(tmp_path):
    images = [CocoImage(1, "a.jpg", W, H)]
    src = write_coco(tmp_path / "d.json", images, [dets([[0, 0, 10, 10], [5, 5, 20, 20]], [0, 2], [0.9, 0.2])],
                     ["crop", "x", "weed"])
    res = coco_to_yolo(read_coco(src), tmp_path / "ds", min_score=0.5)
    assert res.objects == 1 and res.names == ("crop", "x", "weed")
    assert (tmp_path / "ds" / "labels" / "a.txt").read_text().split()[0] == "0"


def test_masks_become_polygons_and_back(tmp_path):
    src = coco_file(tmp_path, masks=True)
    convert_labels(src, "coco", "yolo", tmp_path / "ds")
    line = (tmp_path / "ds" / "labels" / "a.txt").read_text().splitlines()[1]
    assert len(line.split()) > 5  # a polygon, not a box
    write_images(tmp_path / "ds" / "images", ["a.jpg", "b.jpg"])
    back = yolo_to_coco(tmp_path / "ds")
    for a, b in zip(read_coco(src).annotations, back.annotations, strict=True):
        ma, mb = rle_decode(a.segmentation), rle_decode(b.segmentation)
        assert (ma & mb).sum() / (ma | mb).sum() > 0.85


def test_polygon_mask_covers_pixel_centres():
    m = polygon_mask(np.array([[2.0, 2.0], [6.0, 2.0], [6.0, 5.0], [2.0, 5.0]]), (8, 8))
    assert m.sum() == 12 and m[2:5, 2:6].all()


def mot_sequence(tmp_path: Path, frames: int = 3) -> Path:
    seq = tmp_path / "seq"
    write_images(seq / "img1", [f"{k:06d}.jpg" for k in range(1, frames + 1)])
    write_seqinfo(seq / "seqinfo.ini", SeqInfo("seq", frames, W, H))
    rec = MotRecords(np.array([1, 3]), np.array([-1, -1]), np.array([[1.0, 2, 11, 12], [5, 5, 25, 35]]),
                     np.array([0.8, 0.6]))
    (seq / "det").mkdir()
    write_mot(seq / "det" / "det.txt", rec, kind="det")
    return seq


def test_mot_with_seqinfo(tmp_path):
    seq = mot_sequence(tmp_path)
    coco = mot_to_coco(seq / "det" / "det.txt")
    assert [im.file_name for im in coco.images] == ["img1/000001.jpg", "img1/000002.jpg", "img1/000003.jpg"]
    assert [(a.image_id, a.category_id) for a in coco.annotations] == [(1, 0), (3, 0)]
    assert coco.categories == {0: "plant"}
    assert np.allclose(coco.annotations[1].bbox, [5, 5, 20, 30])


def test_mot_with_an_image_folder(tmp_path):
    seq = mot_sequence(tmp_path)
    det = tmp_path / "det.txt"
    det.write_text((seq / "det" / "det.txt").read_text())
    res = convert_labels(det, "mot", "yolo", tmp_path / "ds", images=seq / "img1")
    assert res.objects == 2 and len(list((tmp_path / "ds" / "images").iterdir())) == 3
    with pytest.raises(InputError, match=r"--images DIR .* or a MOTChallenge sequence"):
        mot_to_coco(det)
    with pytest.raises(InputError, match=r"frame numbers up to 2 \(one per image: 2 images\), got frame 3"):
        mot_to_coco(det, write_images(tmp_path / "two", ["a.jpg", "b.jpg"]))


@pytest.mark.parametrize(("args", "match"), [
    (("coco", "voc"), "--to: expected coco or yolo"),
    (("pascal", "yolo"), "--from: expected coco or yolo or mot"),
])
def test_bad_formats(tmp_path, args, match):
    with pytest.raises(InputError, match=match):
        convert_labels(coco_file(tmp_path), *args, tmp_path / "out")


def test_labelling_tool_coco_with_polygons_to_yolo(tmp_path):
    """CVAT / Label Studio COCO: 1-based categories, polygon segmentations, [] for a box-only object."""
    doc = {"images": [{"id": 1, "file_name": "a.jpg", "width": W, "height": H}],
           "categories": [{"id": 1, "name": "crop"}, {"id": 2, "name": "weed"}],
           "annotations": [
               {"id": 1, "image_id": 1, "category_id": 2, "bbox": [10, 10, 20, 10], "area": 200, "iscrowd": 0,
                "segmentation": [[10, 10, 30, 10, 30, 20, 10, 20]]},
               {"id": 2, "image_id": 1, "category_id": 1, "bbox": [40, 5, 10, 10], "area": 100, "iscrowd": 0,
                "segmentation": []}]}
    src = tmp_path / "gt.json"
    src.write_text(json.dumps(doc))
    coco = read_coco(src)
    assert rle_decode(coco.annotations[0].segmentation).sum() == 200 and coco.annotations[1].segmentation is None
    res = convert_labels(src, "coco", "yolo", tmp_path / "ds")
    assert res.names == ("crop", "weed")
    lines = (tmp_path / "ds" / "labels" / "a.txt").read_text().splitlines()
    assert lines[0].split()[0] == "1" and len(lines[0].split()) > 5  # weed, a polygon
    assert lines[1].split() == ["0", "0.703125", "0.208333", "0.15625", "0.208333"]  # crop, a box


def test_bad_coco_polygon_is_one_line(tmp_path):
    doc = {"images": [{"id": 1, "file_name": "a.jpg", "width": W, "height": H}], "categories": [{"id": 0, "name": "c"}],
           "annotations": [{"id": 1, "image_id": 1, "category_id": 0, "bbox": [0, 0, 1, 1],
                            "segmentation": [[1, 2, 3, "x", 5, 6]]}]}
    (tmp_path / "gt.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"annotations\[0\]\.segmentation as an RLE object .* or polygons"):
        read_coco(tmp_path / "gt.json")
