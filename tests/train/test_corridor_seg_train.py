"""``rowsight train corridor-seg``: targets, augmentation, the network, the ONNX round trip and a tiny run."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from rowsight.nav.corridor_rows import CorridorRowDetector  # noqa: E402
from rowsight.nav.corridor_seg import CLASSES, INPUT_SIZE, OUTPUT_SIZE, CorridorSegmenter  # noqa: E402
from rowsight.train.corridor_seg import (  # noqa: E402
    TRAIN_SEEDS,
    augment,
    build_segmenter,
    export_segmenter,
    label_shares,
    train_corridor_seg,
)


def test_training_seeds_are_off_the_bench_seeds() -> None:
    assert not set(TRAIN_SEEDS) & (set(range(0, 30)) | set(range(100, 120)))


@pytest.mark.parametrize("size", [OUTPUT_SIZE, (200, 150), (128, 96)])
def test_label_shares_at_any_output_size(size: tuple[int, int]) -> None:
    labels = np.zeros((480, 640), np.uint8)
    labels[:, 320:] = CLASSES.index("stalk")
    s = label_shares(labels, size)
    assert s.shape == (len(CLASSES), size[1], size[0])
    np.testing.assert_allclose(s.sum(axis=0), 1.0, atol=1e-5)
    assert s[CLASSES.index("stalk")].mean() == pytest.approx(0.5, abs=1e-5)


def test_label_shares_are_area_fractions() -> None:
    labels = np.zeros((480, 640), np.uint8)
    labels[:, 1::4] = CLASSES.index("stalk")  # one column in four
    labels[240:, ::4] = CLASSES.index("soil")
    s = label_shares(labels)
    assert s.shape == (len(CLASSES), OUTPUT_SIZE[1], OUTPUT_SIZE[0])
    np.testing.assert_allclose(s.sum(axis=0), 1.0, atol=1e-5)
    assert s[CLASSES.index("stalk")].mean() == pytest.approx(0.25, abs=1e-5)
    assert s[CLASSES.index("soil"), 60:].mean() == pytest.approx(0.25, abs=1e-5)


def test_augment_crops_image_and_targets_together() -> None:
    rng = np.random.default_rng(0)
    img = np.full((INPUT_SIZE[1], INPUT_SIZE[0], 3), 120, np.uint8)
    tgt = np.zeros((len(CLASSES), OUTPUT_SIZE[1], OUTPUT_SIZE[0]), np.float32)
    tgt[1] = 1.0
    x, t = augment(img, tgt, rng, crop=(144, 192))
    assert x.shape == (3, 144, 192) and t.shape == (len(CLASSES), 72, 96)
    assert x.dtype == np.float32 and 0.0 <= x.min() and x.max() <= 255.0
    np.testing.assert_allclose(t.sum(axis=0), 1.0)


@pytest.mark.parametrize("width_px", [192, 320, 480])
def test_augment_reduces_image_and_targets_to_one_scale(width_px: int) -> None:
    """Multi-scale training: a full-resolution frame and its targets are reduced to the drawn width together,
    so a label keeps its place (the left half soil, the right half stalk, whatever the scale)."""
    img = np.zeros((480, 640, 3), np.uint8)
    img[:, 320:] = 200
    tgt = np.zeros((len(CLASSES), 240, 320), np.float32)
    tgt[CLASSES.index("soil"), :, :160] = 1.0
    tgt[CLASSES.index("stalk"), :, 160:] = 1.0
    x, t = augment(img, tgt, np.random.default_rng(0), crop=None, width_px=width_px)
    h = width_px * 3 // 4
    assert x.shape == (3, h, width_px) and t.shape == (len(CLASSES), h // 2, width_px // 2)
    np.testing.assert_allclose(t.sum(axis=0), 1.0, atol=1e-5)
    flipped = t[CLASSES.index("stalk"), :, 0].mean() > 0.5  # augment mirrors half of the copies
    q = width_px // 8  # a quarter of the target's width
    stalk_side = t[CLASSES.index("stalk")][:, :q] if flipped else t[CLASSES.index("stalk")][:, -q:]
    assert stalk_side.min() == pytest.approx(1.0)


def test_multi_scale_training_rejects_widths_out_of_range(tmp_path) -> None:
    from rowsight.core.errors import ConfigError

    with pytest.raises(ConfigError, match="input_widths"):
        train_corridor_seg(tmp_path / "m.onnx", seeds=range(300, 301), epochs=1, input_widths=(100, 200),
                           cache=tmp_path / "cache")


def test_network_is_small_and_onnx_matches_torch(tmp_path) -> None:
    net = build_segmenter().eval()
    assert sum(p.numel() for p in net.parameters()) <= 100_000
    out = export_segmenter(net, tmp_path / "seg.onnx", {"note": "test"})
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["classes"] == list(CLASSES) and meta["note"] == "test"
    seg = CorridorSegmenter(out)
    img = np.random.default_rng(1).integers(0, 255, (INPUT_SIZE[1], INPUT_SIZE[0], 3), dtype=np.uint8)
    x = torch.from_numpy(img.transpose(2, 0, 1)[None].astype(np.float32))
    with torch.no_grad():
        ref = net(x)[0].numpy()
    assert ref.shape == (len(CLASSES), OUTPUT_SIZE[1], OUTPUT_SIZE[0])
    got = seg.segment(img)
    assert np.array_equal(got.labels, ref.argmax(axis=0)) or np.mean(got.labels == ref.argmax(axis=0)) > 0.999
    e = np.exp(ref - ref.max(axis=0))
    np.testing.assert_allclose(got.stalk_prob, e[2] / e.sum(axis=0), atol=1e-4)


def test_tiny_training_run_writes_a_usable_model(tmp_path) -> None:
    out = tmp_path / "tiny.onnx"
    r = train_corridor_seg(out, seeds=range(300, 301), epochs=1, frames_per_seed=2, batch=2, width=4,
                           cache=tmp_path / "cache")
    assert r["ok"] and r["frames"] == 2 and out.is_file() and out.with_suffix(".json").is_file()
    assert json.loads(out.with_suffix(".json").read_text())["seeds"] == "300-300"
    det = CorridorRowDetector(segmenter="cnn", seg_model=str(out))
    assert det.segmenter == "cnn"
    res = det.detect_detailed(np.full((480, 640, 3), 100, np.uint8), None)
    assert res.segmentation is not None and res.segmentation.labels.shape == (120, 160)


def test_tiny_obstruction_training_adds_obstacle_frames_and_runs_as_segnet(tmp_path) -> None:
    from rowsight.nav.obstruction_seg import SegObstructionDetector
    from rowsight.train.corridor_seg import OBSTACLE_RECIPE, obstruction_frames
    from rowsight.train.leaf import FrameRecipe

    small = FrameRecipe(random_frames=1, obstacle_frames=1, scan_frames=1, obstacle_share=1.0)
    pairs = obstruction_frames([401], tmp_path / "cache", small)
    assert len(pairs) == 3 and all(a.is_file() and b.is_file() for a, b in pairs)
    assert obstruction_frames([401], tmp_path / "cache", small) == pairs  # cached, not rendered again
    import cv2

    assert cv2.imread(str(pairs[0][0])).shape[:2] == INPUT_SIZE[::-1]  # the network's input size
    assert (cv2.imread(str(pairs[1][1]), cv2.IMREAD_UNCHANGED) == CLASSES.index("obstacle")).any()
    assert OBSTACLE_RECIPE.obstacle_share == 1.0 and OBSTACLE_RECIPE.obstacle_frames > 0
    out = tmp_path / "obs.onnx"
    r = train_corridor_seg(out, seeds=range(300, 301), epochs=1, frames_per_seed=1, batch=2, width=4,
                           cache=tmp_path / "cache", obstacle_seeds=[402], obstacle_weight=3.0, command="test")
    assert r["ok"] and r["frames"] == 1 + OBSTACLE_RECIPE.random_frames + OBSTACLE_RECIPE.obstacle_frames
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["obstacle_seeds"] == "402-402" and meta["obstacle_weight"] == 3.0 and meta["command"] == "test"
    det = SegObstructionDetector(out, upsample=1, input_width_px=0)  # at the width it was trained at
    res = det.detect(np.full((480, 640, 3), 100, np.uint8))
    assert res.class_map.shape == (120, 160) and res.decision in ("clear", "leaf", "blocked")


def test_tiny_multi_scale_training_runs_at_the_middle_width(tmp_path) -> None:
    """``--input-widths``: full-resolution frames in the cache, the middle width recorded as the model's input
    size, and the detector runs the model there unless told otherwise."""
    import cv2

    from rowsight.nav.obstruction_seg import SegObstructionDetector

    out = tmp_path / "ms.onnx"
    r = train_corridor_seg(out, seeds=range(300, 301), epochs=1, frames_per_seed=1, batch=1, width=4,
                           cache=tmp_path / "cache", input_widths=(208, 240), val_seeds=[301], command="test")
    # validated at the middle width, 224 x 168: a height the network's input is padded to 176 for
    assert r["ok"] and r["frames"] == 1 and 0.0 <= r["validation"]["pixel_accuracy"] <= 1.0
    stored = next((tmp_path / "cache").glob("seed300_n1_full/*[0-9].png"))
    assert cv2.imread(str(stored)).shape[:2] == (480, 640)  # kept at full resolution
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["input_size"] == [224, 168] and meta["input_widths"] == [208, 240]
    res = SegObstructionDetector(out, upsample=1, input_width_px=0).detect(np.full((480, 640, 3), 100, np.uint8))
    assert res.class_map.shape == (84, 112)


def test_training_adds_the_hard_negatives_and_records_their_provenance(tmp_path, monkeypatch) -> None:
    from rowsight.nav.obstruction_seg import SegObstructionDetector, shipped_seg_model
    from tests.train.test_hard_negatives import classifier_saying

    # every frame of an obstacle-free corridor wrongly blocked
    monkeypatch.setattr(SegObstructionDetector, "classify", classifier_saying("obstacle"))
    model = shipped_seg_model()
    out = tmp_path / "hn.onnx"
    r = train_corridor_seg(out, seeds=range(300, 301), epochs=1, frames_per_seed=1, batch=2, width=4,
                           cache=tmp_path / "cache", hard_negatives=model, hard_negative_seeds=[401],
                           hard_negative_keep=2, command="test")
    assert r["ok"] and r["frames"] == 1 + 2
    meta = json.loads(out.with_suffix(".json").read_text())["hard_negatives"]
    assert meta["frames"] == 2 and meta["keep_per_seed"] == 2 and meta["seeds"] == "401-401"
    assert len(meta["model_sha256"]) == 64
