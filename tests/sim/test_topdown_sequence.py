"""Writing a run as a MOTChallenge folder, and reading it back with rowsight.io."""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.io.calibration import load_camera
from rowsight.io.mot import read_mot, read_seqinfo
from rowsight.io.odometry import read_odometry_csv
from rowsight.sim.topdown import gt_records, write_sequence
from tests.sim.conftest import small_sim


def test_written_sequence_is_complete_and_reads_back(tmp_path: Path) -> None:
    run = small_sim().run("back-and-forth", seed=2, frames=12)
    calls: list[int] = []
    out = write_sequence(run, tmp_path / "BF-sim", progress=calls.append)
    assert calls == list(range(1, 13))
    names = sorted(p.name for p in (out / "img1").iterdir())
    assert names == [f"{k:06d}.jpg" for k in range(1, 13)]
    img = cv2.imread(str(out / "img1" / "000001.jpg"))
    assert img.shape == (270, 202, 3)
    assert np.abs(img.astype(int) - run.render(0).astype(int)).mean() < 4  # JPEG ≈ the rendered frame

    info = read_seqinfo(out)
    assert (info.seq_length, info.width_px, info.height_px, info.frame_rate_hz) == (12, 202, 270, 30.0)
    assert info.name == "BF-sim" and info.im_dir == "img1" and info.im_ext == ".jpg"

    gt = read_mot(out / "gt" / "gt.txt")
    assert len(gt) > 0 and set(gt.frame.tolist()) <= set(range(1, 13))
    assert np.all(gt.classes == 1) and np.all((gt.visibility > 0) & (gt.visibility <= 1))
    t = run.truth(3).crops()
    rows = gt.frame == 4
    np.testing.assert_array_equal(gt.ids[rows], t.ids)
    np.testing.assert_allclose(gt.xyxy[rows], t.xyxy, atol=0.011)

    with open(out / "plants.csv") as fh:
        plants = list(csv.DictReader(fh))
    assert list(plants[0]) == ["id", "kind", "x_field_m", "y_field_m", "radius_m", "stage"]
    crop_ids = {int(p["id"]) for p in plants if p["kind"] == "crop"}
    assert set(gt.ids.tolist()) <= crop_ids  # gt.txt lists crops only
    assert any(p["kind"] == "weed" for p in plants)

    with open(out / "poses.csv") as fh:
        poses = list(csv.DictReader(fh))
    assert len(poses) == 12 and poses[0]["frame"] == "1"
    assert float(poses[5]["x_field_m"]) == pytest.approx(run.trajectory.x_m[5], abs=1e-6)

    odo = read_odometry_csv(out / "odometry.csv")
    assert len(odo) == 12 and odo.frame[0] == 1
    assert odo.at_frame(4).T_odom_robot.x_m == pytest.approx(run.odometry.x_m[4], rel=1e-10)  # type: ignore[union-attr]

    cam = load_camera(out / "calib.yaml")
    assert cam.intrinsics == run.camera.intrinsics
    np.testing.assert_allclose(cam.T_robot_camera.matrix(), run.camera.T_robot_camera.matrix(), atol=1e-9)
    assert (out / "sim.yaml").is_file()


def test_run_write_is_write_sequence(tmp_path: Path) -> None:
    run = small_sim().run("straight", seed=1, frames=3)
    out = run.write(tmp_path / "s", jpeg_quality=80, name="custom")
    assert read_seqinfo(out).name == "custom"


@pytest.mark.parametrize("min_visibility", [0.0, 0.3, 0.75, 1.0])
def test_gt_leaves_out_crops_below_the_visibility_threshold(min_visibility: float) -> None:
    run = small_sim().run("straight", seed=3, frames=15)
    full, kept = gt_records(run), gt_records(run, min_visibility)
    expect = full.visibility >= min_visibility
    assert len(kept) == int(expect.sum()) and (min_visibility > 0) == (len(kept) < len(full))
    np.testing.assert_array_equal(kept.ids, full.ids[expect])
    np.testing.assert_array_equal(kept.visibility, full.visibility[expect])  # column 9 stays the fraction
    np.testing.assert_array_equal(kept.xyxy, full.xyxy[expect])


def test_write_sequence_applies_and_records_the_visibility_threshold(tmp_path: Path) -> None:
    import yaml

    run = small_sim().run("straight", seed=3, frames=6)
    out = write_sequence(run, tmp_path / "s", min_visibility=0.3, extra_meta={"look_seed": 7})
    gt = read_mot(out / "gt" / "gt.txt")
    assert len(gt) == len(gt_records(run, 0.3)) and gt.visibility.min() >= 0.3
    meta = yaml.safe_load((out / "sim.yaml").read_text())
    assert meta["min_visibility"] == 0.3 and meta["look_seed"] == 7 and "config" in meta
    bare = write_sequence(run, tmp_path / "bare", write_images=False)
    assert not any((bare / "img1").iterdir()) and (bare / "gt" / "gt.txt").is_file()


@pytest.mark.parametrize("bad", [-0.1, 1.5])
def test_bad_visibility_thresholds_are_input_errors(bad: float, tmp_path: Path) -> None:
    run = small_sim().run("straight", seed=3, frames=2)
    with pytest.raises(InputError):
        gt_records(run, bad)
    with pytest.raises(InputError):
        write_sequence(run, tmp_path / "x", min_visibility=bad)
