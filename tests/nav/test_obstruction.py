"""Leaf obstruction on rendered corridor frames with known answers: a leaf over the lens, a crate ahead, a stalk
lodged across the corridor, clear.

The frames come from corridor seeds outside every split (training 200-259 and 300-379, tuning 100-119, report
0-29); each case first checks that the rule applied to the rendered labels gives the expected answer, then that
every registered detector with its shipped model does (the forest misses lodged stalks: only the segnet is held
to that case).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rowsight
from rowsight.core.errors import InputError
from rowsight.core.transforms import Pose2D
from rowsight.nav.obstruction import (
    LeafObstructionConfig,
    LeafObstructionDetector,
    ObstructionDetector,
    corridor_roi,
    decide,
    load_obstruction_detectors,
)
from rowsight.nav.obstruction_model import (
    CLASSES,
    PAPER_CLASS,
    SIM_LABEL_CLASS,
    LeafClassifier,
    fast_slic_available,
    shipped_model,
)
from rowsight.nav.obstruction_seg import SegObstructionDetector, shipped_seg_model
from rowsight.sim.corridor import CorridorConfig, CorridorWorld

SIM_CLASS = np.array([0, 1, 2, 2, 2, 3], np.uint8)  # sim labels → CLASSES, written out

pytestmark = pytest.mark.skipif(shipped_model() is None or shipped_seg_model() is None,
                                reason="no shipped obstruction model installed")
#: The rule applied to the rendered labels, as bench/sim_obstruction.py's truth.
TRUTH = LeafObstructionConfig(blocked_fraction=0.2, blocked_span=0.6, leaf_fraction=0.5)
#: A seed outside every split whose obstacle is a lodged stalk.
LODGED_SEED = 421


def centre_pose(world: CorridorWorld, s_m: float) -> Pose2D:
    (xy,), (yaw,) = world.line.at([s_m])
    return Pose2D(float(xy[0]), float(xy[1]), float(yaw))


def _shipped() -> list[str]:
    path = shipped_model()
    if path is None:
        return []
    names = [p.name for p in (path.with_name("leaf_rf.onnx"), path.with_name("leaf_rf_fastslic.onnx")) if p.is_file()]
    names = [n for n in names if n == "leaf_rf.onnx" or fast_slic_available()]
    return names + (["segnet"] if shipped_seg_model() is not None else [])


@pytest.fixture(scope="module", params=_shipped())
def detector(request) -> ObstructionDetector:
    """Each shipped model this install can run: the segmentation network, and the forests (the scikit-image
    one; the Fast-SLIC one where fast-slic is)."""
    if request.param == "segnet":
        return SegObstructionDetector()
    return LeafObstructionDetector(shipped_model().with_name(request.param))


def test_sim_label_map_is_the_documented_one():
    assert SIM_LABEL_CLASS.tolist() == SIM_CLASS.tolist()


def test_every_registered_obstruction_detector_is_covered():
    reg = load_obstruction_detectors()
    assert reg.names() == ["forest", "segnet"]  # the fixture's detectors are their shipped models
    assert isinstance(reg.build("forest"), LeafObstructionDetector)
    assert isinstance(reg.build("segnet", {"upsample": 1}), SegObstructionDetector)


@pytest.fixture(scope="module")
def frames() -> dict[str, tuple[np.ndarray, np.ndarray, object]]:
    """``name → (image_bgr, labels, camera)`` for the known-answer cases."""
    leafy = CorridorWorld.generate(403, CorridorConfig(intruding_leaf_rate=0.5, growth_stage=(1.0, 1.0)))
    crate = CorridorWorld.generate(413, CorridorConfig(obstacle_probability=1.0))
    assert crate.obstacle is not None and crate.obstacle.kind == "crate"
    lodged = CorridorWorld.generate(LODGED_SEED, CorridorConfig(obstacle_probability=1.0))
    assert lodged.obstacle is not None and lodged.obstacle.kind == "lodged_stalk"
    poses = {"leaf": (leafy, centre_pose(leafy, leafy.entrance_s_m + 7.4)),  # a hanging leaf over the lens
             "blocked": (crate, centre_pose(crate, crate.obstacle.s_m - 1.0)),  # the crate 1 m ahead
             "lodged": (lodged, centre_pose(lodged, lodged.obstacle.s_m - 1.2)),  # a stalk across, 1.2 m ahead
             "clear": (crate, centre_pose(crate, crate.obstacle.s_m - 7.0))}  # far behind it
    out = {}
    for name, (world, pose) in poses.items():
        f = world.render(pose)
        out[name] = (f.image_bgr, f.labels, world.camera)
    return out


@pytest.mark.parametrize("case", ["leaf", "blocked", "lodged", "clear"])
def test_known_answers(detector, frames, case):
    image, labels, camera = frames[case]
    want = "blocked" if case == "lodged" else case
    truth = SIM_CLASS[labels]
    roi = corridor_roi(truth.shape, TRUTH, camera)
    assert decide(truth, np.ones(truth.shape, np.float32), roi, (640, 480), TRUTH).decision == want
    if case == "lodged" and not isinstance(detector, SegObstructionDetector):
        pytest.skip("the superpixel forest does not find stalks lodged across the corridor (bench: blocked 38 %)")
    r = detector.detect(image, camera)
    assert r.decision == want, r.reason
    assert r.drive_on == (want != "blocked")


def test_leaf_over_the_lens_is_leaf_without_a_camera_too(detector, frames):
    image, _, _ = frames["leaf"]
    r = detector.detect(image)
    assert r.decision == "leaf" and r.fractions["leaf"] > 0.6


@pytest.mark.parametrize("case", ["leaf", "blocked", "clear"])
def test_pixels_mostly_right(detector, frames, case):
    image, labels, camera = frames[case]
    paper = np.asarray(PAPER_CLASS, np.int8)
    truth = paper[SIM_CLASS[labels]]
    pred = detector.detect(image, camera).paper_class_map()
    valid = truth >= 0
    assert ((pred == truth) & valid).sum() / valid.sum() > 0.8


def test_result_contract_on_a_rendered_frame(detector, frames):
    image, labels, camera = frames["blocked"]
    r = detector.detect(image, camera)
    h, w = r.class_map.shape
    want_w = (detector.config.input_width_px if isinstance(detector, SegObstructionDetector)  # half, upsampled 2x
              else detector.segmentation.work_width_px)
    assert w == want_w and abs(h - w * 3 / 4) <= 1
    assert r.full_class_map().shape == labels.shape and r.image_size == (640, 480)
    assert set(r.fractions) == set(CLASSES) and sum(r.fractions.values()) == pytest.approx(1.0)
    assert sum(r.roi_fractions.values()) == pytest.approx(1.0) and r.roi_fractions["obstacle"] > 0.2
    assert 0.0 < r.confidence <= 1.0 and "obstacle" in r.reason
    assert not r.class_map.flags.writeable


def test_the_shipped_model_matches_the_installed_superpixels():
    path = shipped_model()
    info = LeafClassifier(path).info
    assert info.classes == CLASSES
    assert info.trained_with["superpixel_backend"] == ("fast_slic" if fast_slic_available() and
                                                      path.name == "leaf_rf_fastslic.onnx" else "skimage")


def test_without_fast_slic_the_scikit_image_model_is_used(monkeypatch):
    import rowsight.nav.obstruction_model as m

    monkeypatch.setattr(m, "fast_slic_available", lambda: False)
    path = m.shipped_model()
    assert path is not None and path.name == "leaf_rf.onnx"
    assert LeafClassifier(path).info.trained_with["superpixel_backend"] == "skimage"


def test_bad_model_and_bad_image_are_input_errors(detector, tmp_path):
    with pytest.raises(InputError):
        detector.detect(np.zeros((48, 64), np.uint8))
    with pytest.raises(InputError, match="no such file"):
        LeafObstructionDetector(tmp_path / "missing.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(InputError):
        LeafObstructionDetector(junk)
    foreign = Path(rowsight.__file__).parent / "models" / "cropweed.onnx"  # a model of another kind
    if foreign.is_file():
        with pytest.raises(InputError, match="leaf_obstruction"):
            LeafObstructionDetector(foreign)
        with pytest.raises(InputError, match="corridor segmenter"):
            SegObstructionDetector(foreign)
    with pytest.raises(InputError, match="no such file"):
        SegObstructionDetector(tmp_path / "missing.onnx")


def test_segnet_probabilities_sum_the_simulator_classes(frames):
    det = SegObstructionDetector(upsample=1)
    image = frames["blocked"][0]
    logits = det.segmenter.logits(image)
    e = np.exp(logits - logits.max(axis=0))
    sim = e / e.sum(axis=0)
    p = det.probabilities(image)
    assert p.shape == (len(CLASSES), *logits.shape[1:])
    np.testing.assert_allclose(p[CLASSES.index("leaf")], sim[2] + sim[3] + sim[4], atol=1e-5)
    np.testing.assert_allclose(p[CLASSES.index("ground")], sim[1], atol=1e-5)
    np.testing.assert_allclose(p.sum(axis=0), 1.0, atol=1e-5)
    up = SegObstructionDetector(upsample=2).probabilities(image)
    assert up.shape == (len(CLASSES), 2 * logits.shape[1], 2 * logits.shape[2])
    plain = SegObstructionDetector(upsample=1, obstacle_min_probability=0.0)
    cmap, top = plain.classify(image)
    assert cmap.dtype == np.uint8 and np.array_equal(cmap, np.argmax(p, axis=0))
    np.testing.assert_allclose(top, p.max(axis=0), atol=1e-6)
    assert p.shape[2] == det.config.input_width_px // 2  # the network's output is half its input
    at_meta = SegObstructionDetector(upsample=1, input_width_px=0).probabilities(image)
    assert at_meta.shape[2] == det.segmenter.info["input_size"][0] // 2  # 0: the width in its metadata
    other = SegObstructionDetector(upsample=1, input_width_px=352).probabilities(image)
    assert other.shape[1:] == (132, 176)  # any width: the network is fully convolutional
    strict, _ = SegObstructionDetector(upsample=1, obstacle_min_probability=0.99).classify(image)
    ob = CLASSES.index("obstacle")
    assert (strict == ob).sum() < (cmap == ob).sum()  # unsure obstacle pixels fall to their next class
    assert np.all(p[ob][strict == ob] >= 0.99) and np.array_equal(strict[cmap != ob], cmap[cmap != ob])
