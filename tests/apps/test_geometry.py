"""No silent geometry: a malformed calibration stops track and spray; without one, spray refuses unless a
camera is assumed explicitly, and track warns visibly."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rowsight.apps.common import parse_assume_camera
from rowsight.apps.spray import run_spray
from rowsight.apps.track import run_track
from rowsight.core.errors import ConfigError, InputError
from tests.apps.conftest import detections_only


def _cli(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rowsight", *map(str, args)], capture_output=True, text=True)


@pytest.fixture
def uncalibrated(sim_seq: Path, tmp_path: Path) -> Path:
    return detections_only(sim_seq, tmp_path / "nocal", with_calib=False)


@pytest.mark.parametrize("bad", ["camera_matrix: [1, 2\n", "just a string\n", "T_robot_camera: 3\n"])
@pytest.mark.parametrize("cmd", ["track", "spray"])
def test_a_malformed_calib_yaml_is_one_line_and_exit_2_before_anything_is_sprayed(uncalibrated, tmp_path, bad, cmd):
    (uncalibrated / "calib.yaml").write_text(bad)
    args = ["--out", tmp_path / "o.txt"] if cmd == "track" else ["--ledger", f"sqlite:///{tmp_path / 'l.db'}",
                                                                  "--out", tmp_path / "o"]
    out = _cli(cmd, uncalibrated, *args)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "calib.yaml" in lines[0], out.stderr
    assert not (tmp_path / "l.db").exists()  # refused before the ledger was even opened


def test_a_malformed_camera_option_is_refused(uncalibrated, tmp_path):
    (tmp_path / "cam.yaml").write_text("image_width: [\n")
    with pytest.raises(InputError, match=r"cam\.yaml"):
        run_track(uncalibrated, None, camera=tmp_path / "cam.yaml")


def test_spray_without_calibration_refuses_unless_a_camera_is_assumed(uncalibrated, tmp_path):
    url = f"sqlite:///{tmp_path / 'l.db'}"
    with pytest.raises(InputError, match="--assume-camera"):
        run_spray(uncalibrated, url, tmp_path / "o")
    warnings: list[str] = []
    res = run_spray(uncalibrated, url, tmp_path / "o", assume_camera="1.5,1280", warn=warnings.append)
    assert res.frames > 0
    assert len(warnings) == 1 and "assuming a downward camera at 1.5 m" in warnings[0]


def test_an_assumed_camera_needs_the_image_size(sim_seq, tmp_path):
    src = detections_only(sim_seq, tmp_path / "nosize", with_calib=False, with_seqinfo=False)
    with pytest.raises(InputError, match=r"seqinfo\.ini"):
        run_spray(src, f"sqlite:///{tmp_path / 'l.db'}", tmp_path / "o", assume_camera="1.5,1280")


def test_track_without_calibration_warns_visibly_and_proceeds(uncalibrated, tmp_path):
    out = _cli("track", uncalibrated, "--out", tmp_path / "t.txt")
    assert out.returncode == 0, out.stderr
    assert "warning: " in out.stderr and "no camera calibration" in out.stderr
    assert (tmp_path / "t.txt").read_text().strip()


@pytest.mark.parametrize("text", ["1.5", "a,b", "0,1280", "1.5,-3", "inf,1280", "1.5,1280,3", "1e9,1280"])
def test_bad_assumed_cameras_are_refused(text):
    with pytest.raises(InputError, match="--assume-camera"):
        parse_assume_camera(text)


@pytest.mark.parametrize("tracker", ["sort", "lettucetrack"])
def test_spray_refuses_a_tracker_that_cannot_resume_or_has_no_field_pose(sim_seq, tmp_path, tracker):
    with pytest.raises(ConfigError, match="field pose and resuming") as err:
        run_spray(sim_seq, f"sqlite:///{tmp_path / 'l.db'}", tmp_path / "o", tracker=tracker)
    assert "use fieldmap" in str(err.value)
    out = _cli("spray", sim_seq, "--tracker", tracker, "--ledger", f"sqlite:///{tmp_path / 'c.db'}", "--out",
               tmp_path / "o")
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and "Traceback" not in out.stderr, out.stderr


@pytest.mark.parametrize("args, fragment", [
    (("--driver-option", "bogus=1"), "unknown key 'bogus'"),
    (("--driver-option", "novalue"), "KEY=VALUE"),
    (("--port", "/dev/ttyUSB0"), "has no port"),
    (("--driver", "serial", "--driver-option", "baudrate=fast"), "baudrate"),
    (("--commit-frames", "0"), "max_frames"),
])
def test_bad_driver_options_are_one_line(sim_seq, tmp_path, args, fragment):
    out = _cli("spray", sim_seq, "--ledger", f"sqlite:///{tmp_path / 'l.db'}", "--out", tmp_path / "o", *args)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and fragment in lines[0], out.stderr


def _calibrated(sim_seq: Path, dest: Path, width_px: int, height_px: int) -> Path:
    from rowsight.core.camera import Camera
    from rowsight.io.calibration import save_opencv_yaml
    from rowsight.io.mot import read_seqinfo

    src = detections_only(sim_seq, dest, with_calib=False)
    info = read_seqinfo(src)
    scale = width_px / info.width_px
    save_opencv_yaml(Camera.nadir(width_px=width_px, height_px=height_px, fx_px=1280.0 * scale), src / "calib.yaml")
    return src


def test_a_calibration_of_another_aspect_ratio_is_refused(sim_seq, tmp_path):
    src = _calibrated(sim_seq, tmp_path / "other", 640, 480)
    with pytest.raises(InputError, match=r"640x480"):
        run_spray(src, f"sqlite:///{tmp_path / 'l.db'}", tmp_path / "o")
    with pytest.raises(InputError, match=r"640x480"):
        run_track(src, None)
    assert not (tmp_path / "l.db").exists()


def test_a_calibration_of_a_resized_view_is_scaled_with_a_visible_warning(sim_seq, tmp_path):
    from rowsight.io.mot import read_seqinfo

    info = read_seqinfo(sim_seq)
    src = _calibrated(sim_seq, tmp_path / "half", info.width_px * 2, info.height_px * 2)
    warnings: list[str] = []
    full = run_spray(detections_only(sim_seq, tmp_path / "full"), f"sqlite:///{tmp_path / 'a.db'}", tmp_path / "a")
    half = run_spray(src, f"sqlite:///{tmp_path / 'b.db'}", tmp_path / "b", warn=warnings.append)
    assert len(warnings) == 1 and "scale the calibration by 0.5" in warnings[0]
    assert half.claimed == full.claimed > 0  # the scaled camera gives the same geometry


def test_a_boom_ahead_of_the_camera_is_refused_before_anything_is_sprayed(sim_seq, tmp_path):
    from rowsight.act.spray import boom_from_mapping, boom_to_mapping, default_boom

    doc = boom_to_mapping(default_boom())
    for nozzle in doc["nozzles"]:
        nozzle["x_robot_m"] = 1.5  # in front of the camera's view: plants pass it before they are seen
    with pytest.raises(InputError, match=r"behind the camera"):
        run_spray(detections_only(sim_seq, tmp_path / "s"), f"sqlite:///{tmp_path / 'l.db'}", tmp_path / "o",
                  nozzles=boom_from_mapping(doc))
    assert not (tmp_path / "l.db").exists()
