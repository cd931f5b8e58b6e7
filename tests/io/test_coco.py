"""COCO-style ``detections.json``: RLE masks, the writer/reader round trip, ``[x, y, w, h]`` boxes, validation."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.io.coco import CocoImage, CocoWriter, read_coco, rle_decode, rle_encode, write_coco


@pytest.mark.parametrize(
    ("mask", "counts"),
    [
        ([[0, 0], [0, 0]], [4]),
        ([[1, 1], [1, 1]], [0, 4]),
        ([[0, 1], [0, 1]], [2, 2]),  # column-major: the first column (0, 0), then (1, 1)
        ([[1, 0], [0, 0]], [0, 1, 3]),
        ([[0, 1, 1], [1, 0, 0]], [1, 2, 1, 1, 1]),  # columns (0, 1), (1, 0), (1, 0): 0 11 0 1 0
    ],
)
def test_rle_is_column_major_and_starts_with_zeros(mask, counts) -> None:
    m = np.array(mask, bool)
    rle = rle_encode(m)
    assert rle == {"size": list(m.shape), "counts": counts}
    np.testing.assert_array_equal(rle_decode(rle), m)


def test_rle_round_trip_random() -> None:
    rng = np.random.default_rng(0)
    for shape in [(1, 1), (7, 3), (50, 100), (31, 17)]:
        m = rng.random(shape) > 0.6
        np.testing.assert_array_equal(rle_decode(rle_encode(m)), m)


@pytest.mark.parametrize(
    ("rle", "fragment"),
    [
        ({"size": [2, 2], "counts": [3]}, "summing to 2x2 = 4"),
        ({"size": [2, 2], "counts": [5, -1]}, "non-negative"),
        ({"size": [2], "counts": [2]}, "size as [height, width]"),
        ({"size": [2, 2], "counts": "abc"}, "compressed string"),
    ],
)
def test_bad_rle(rle, fragment) -> None:
    with pytest.raises(InputError, match=re.escape(fragment)):
        rle_decode(rle, "d.json")


def _detections(masks: bool) -> Detections:
    xyxy = np.array([[10.0, 5.0, 30.5, 25.0], [0.0, 0.0, 4.0, 2.0]])
    m = None
    if masks:
        m = np.zeros((2, 40, 60), bool)
        m[0, 5:25, 10:30] = True
        m[1, 0:2, 0:4] = True
    return Detections(xyxy, scores=[0.9, 0.4], class_ids=[0, 1], masks=m)


@pytest.mark.parametrize("masks", [False, True])
def test_round_trip(tmp_path: Path, masks: bool) -> None:
    images = [CocoImage(1, "a.png", 60, 40), CocoImage(2, "b.png", 60, 40)]
    dets = [_detections(masks), Detections.empty((40, 60) if masks else None)]
    path = write_coco(tmp_path / "detections.json", images, dets, ["crop", "weed"])
    doc = json.loads(path.read_text())
    assert [c["name"] for c in doc["categories"]] == ["crop", "weed"]
    ann = doc["annotations"][0]
    assert ann["bbox"] == [10.0, 5.0, 20.5, 20.0]  # [x, y, w, h]
    assert ann["category_id"] == 0 and ann["iscrowd"] == 0 and ann["image_id"] == 1 and ann["id"] == 1
    assert ann["area"] == (400.0 if masks else 20.5 * 20.0)
    assert ("segmentation" in ann) == masks
    got = read_coco(path)
    assert got.images == tuple(images) and got.categories == {0: "crop", 1: "weed"}
    d = got.to_detections(1)
    np.testing.assert_allclose(d.xyxy, dets[0].xyxy)
    np.testing.assert_allclose(d.scores, dets[0].scores)
    assert d.class_ids.tolist() == [0, 1]
    if masks:
        np.testing.assert_array_equal(d.masks, dets[0].masks)
    else:
        assert d.masks is None
    assert len(got.to_detections(2)) == 0


def test_writer_refuses_unnamed_classes_and_repeated_images() -> None:
    w = CocoWriter(["plant"])
    with pytest.raises(InputError, match="class id 1"):
        w.add(CocoImage(1, "a.png", 60, 40), _detections(False))
    w.add(CocoImage(1, "a.png", 60, 40), Detections.empty())
    with pytest.raises(InputError, match="image id 1 twice"):
        w.add(CocoImage(1, "a.png", 60, 40), Detections.empty())


def _good() -> dict:
    return {"images": [{"id": 1, "file_name": "a.png", "width": 4, "height": 2}],
            "annotations": [{"id": 1, "image_id": 1, "bbox": [0, 0, 2, 1], "area": 2, "score": 0.5,
                             "category_id": 0, "iscrowd": 0, "segmentation": {"size": [2, 4], "counts": [8]}}],
            "categories": [{"id": 0, "name": "plant"}]}


def _set(doc: dict, path: str, value: object) -> dict:
    keys = path.split(".")
    node = doc
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    if value is _DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return doc


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "fragment"),
    [
        ("images", {}, "a list under 'images'"),
        ("images.0.width", 0, "images[0].width as a size"),
        ("images.0.id", "1", "images[0].id as an integer id"),
        ("annotations.0.bbox", [0, 0, 2], "annotations[0].bbox as [x, y, width, height]"),
        ("annotations.0.bbox", [0, 0, -2, 1], "annotations[0].bbox"),
        ("annotations.0.bbox", [0, 0, float("nan"), 1], "annotations[0].bbox"),
        ("annotations.0.image_id", 7, "annotations[0].image_id as the id of an image"),
        ("annotations.0.category_id", 3, "annotations[0].category_id as the id of a category"),
        ("annotations.0.score", 1.5, "annotations[0].score as a score in [0, 1]"),
        ("annotations.0.iscrowd", 2, "annotations[0].iscrowd as 0 or 1"),
        ("annotations.0.segmentation", [[0, 0, 1, 1]], "annotations[0].segmentation as an RLE object"),
        ("annotations.0.segmentation", {"size": [3, 4], "counts": [12]}, "[2, 4] (its image's)"),
        ("categories.0.name", "", "categories[0].name as a name"),
        ("categories", None, "a list under 'categories'"),
        ("annotations.0.id", _DELETE, "annotations[0].id"),
    ],
)
def test_reader_refuses_malformed_files_in_one_line(tmp_path: Path, path: str, value: object, fragment: str) -> None:
    p = tmp_path / "d.json"
    p.write_text(json.dumps(_set(_good(), path, value)))
    with pytest.raises(InputError) as exc:
        read_coco(p)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{p}: expected") and fragment in msg, msg


@pytest.mark.parametrize(("text", "fragment"), [("{", "valid JSON"), ("[]", "a JSON object")])
def test_reader_refuses_non_coco_json(tmp_path: Path, text: str, fragment: str) -> None:
    p = tmp_path / "d.json"
    p.write_text(text)
    with pytest.raises(InputError, match=fragment):
        read_coco(p)


def test_reader_defaults_for_ground_truth_files(tmp_path: Path) -> None:
    doc = _good()
    for key in ("score", "area", "iscrowd", "segmentation"):
        del doc["annotations"][0][key]
    p = tmp_path / "gt.json"
    p.write_text(json.dumps(doc))
    ann = read_coco(p).annotations[0]
    assert ann.score == 1.0 and ann.area == 2.0 and ann.segmentation is None


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_coco(tmp_path / "nope.json")
