"""Hard-negative mining for the corridor segmenter: the frames a network wrongly calls blocked (no torch needed)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rowsight.nav.corridor_seg import INPUT_SIZE


def classifier_saying(name: str):
    """A stand-in for ``SegObstructionDetector.classify`` that calls every pixel the class *name*."""
    from rowsight.nav.obstruction import CLASSES

    def classify(self, image_bgr):
        shape = (image_bgr.shape[0] // 4, image_bgr.shape[1] // 4)
        return np.full(shape, CLASSES.index(name), np.uint8), np.ones(shape, np.float32)

    return classify


@pytest.mark.parametrize(("says", "kept"), [("obstacle", 2), ("ground", 0)])
def test_hard_negatives_are_the_frames_the_model_wrongly_calls_blocked(tmp_path, monkeypatch, says: str,
                                                                       kept: int) -> None:
    """A model that calls every pixel an obstacle is wrong on every frame of an obstacle-free corridor (at most
    *keep* kept per seed, spread over the hits); one that sees only soil is never wrong: nothing is kept."""
    import cv2

    from rowsight.nav.obstruction_seg import SegObstructionDetector, shipped_seg_model
    from rowsight.train.corridor_seg import hard_negative_frames

    model = shipped_seg_model()
    assert model is not None

    monkeypatch.setattr(SegObstructionDetector, "classify", classifier_saying(says))
    pairs = hard_negative_frames([401], model, tmp_path / "cache", scan=3, keep=2)
    assert len(pairs) == kept and all(a.is_file() and b.is_file() for a, b in pairs)
    done = json.loads(next((tmp_path / "cache").glob("hardneg_seed401_*/done.json")).read_text())
    assert done["scanned"] == 3 and len(done["hits"]) == (3 if says == "obstacle" else 0)
    assert len(done["model_sha256"]) == 64
    if kept:
        assert done["kept"] == [done["hits"][0], done["hits"][-1]]  # spread over the hits
        assert cv2.imread(str(pairs[0][0])).shape[:2] == INPUT_SIZE[::-1]
        assert hard_negative_frames([401], model, tmp_path / "cache", scan=3, keep=2) == pairs  # cached
