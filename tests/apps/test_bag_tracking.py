"""Done when: a ROS 2 bag of the simulator's frames tracks (and detects) identically to the same frames from a folder.

A short simulated top-down sequence is written into ROS 2 bags — MCAP storage with the folder's JPEG files as
``CompressedImage``, sqlite3 storage with the decoded pixels as ``Image`` (``bgr8``) — beside its camera as
``CameraInfo`` and ``/tf_static`` (``base_footprint`` → the optical frame). ``rowsight track`` (with
``--camera`` and with the bag's own camera), ``detect``, ``vo`` and ``rows`` on the folder and on each bag must
write byte-identical files; ``spray`` acts on the bag's camera and refuses a bag whose CameraInfo has no mounting;
a missing topic is exit code 2 and one line.

The sequence runs at the simulator's default 30 Hz, whose 33 333 333.3 ns frame step is no whole number of
nanoseconds: the bag is stamped ``t0 + round(i · 1e9 / rate)`` ns, and a folder's frames are timed in whole
nanoseconds the same way (:func:`rowsight.core.frame.frame_time_s`), so both give the trackers the same
``t_s`` to the last bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rowsight.cli.main import main
from rowsight.io.calibration import load_camera
from rowsight.io.images import iter_image_files, read_image
from rowsight.io.mot import read_seqinfo
from rowsight.sim.topdown import TopDownSimulator, write_sequence
from tests.io.bag_builders import T0_NS, BagBuilder

FRAMES = 16
RATE_HZ = 30.0
TOPIC = "/camera/color/image_raw"


def cli(*args: object) -> int:
    """``rowsight ARGS`` in this process; its exit code."""
    try:
        main([str(a) for a in args])
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


@pytest.fixture(scope="module")
def seq(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("bagtrack") / "seq"
    write_sequence(TopDownSimulator(frame_rate_hz=RATE_HZ).run("straight", seed=1, frames=FRAMES), d)
    return d


def _bag(seq: Path, dest: Path, storage: str, tf: bool = True) -> Path:
    """The sequence's frames, camera and (with *tf*) its mounting as a ROS 2 bag (*storage*: ``mcap`` or
    ``sqlite3``)."""
    rate = read_seqinfo(seq).frame_rate_hz
    assert rate == RATE_HZ
    cam = load_camera(seq / "calib.yaml")
    b = BagBuilder()
    if tf:
        b.tf_static(T0_NS, [("base_footprint", "base_link", np.eye(4)),
                            ("base_link", "camera_color_optical_frame", cam.T_robot_camera.matrix())])
    b.camera_info("/camera/color/camera_info", T0_NS, cam.intrinsics.K, cam.intrinsics.size,
                  cam.intrinsics.dist, frame_id="camera_color_optical_frame")
    for i, f in enumerate(iter_image_files(seq / "img1")):
        t_ns = T0_NS + round(i * 1e9 / rate)
        if storage == "mcap":
            b.compressed(TOPIC + "/compressed", t_ns, f.read_bytes())
        else:
            b.image(TOPIC, t_ns, read_image(f), "bgr8", frame_id="camera_color_optical_frame")
    return b.write(dest, storage)


@pytest.fixture(scope="module")
def bags(seq: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return {storage: _bag(seq, tmp_path_factory.mktemp("bag") / f"seq_{storage}", storage)
            for storage in ("mcap", "sqlite3")}


# command → (its arguments after SOURCE, given the folder and the output path; the file it writes). The
# folder's image-folder commands (vo, rows) are told its rate: an image folder has no clock of its own.
COMMANDS = {
    "track --camera": (lambda seq, out: ["track", "--out", out, "--camera", seq / "calib.yaml"], ""),
    "track, bag's CameraInfo": (lambda seq, out: ["track", "--out", out], ""),
    "detect": (lambda seq, out: ["detect", "--out", out], "det.txt"),
    "vo": (lambda seq, out: ["vo", "--out", out, "--camera", seq / "calib.yaml"], ""),
    "rows": (lambda seq, out: ["rows", "--out", out.with_suffix(".csv"), "--camera", seq / "calib.yaml"], ""),
}
_FOLDER_OUTPUTS: dict[str, bytes] = {}


def _run(command: str, source: Path, seq: Path, out: Path, *extra: object) -> bytes:
    args, name = COMMANDS[command]
    argv = args(seq, out)
    assert cli(argv[0], source, *argv[1:], *extra) == 0
    written = argv[argv.index("--out") + 1]
    return (written / name if name else written).read_bytes()


def _folder_output(command: str, seq: Path, tmp_path: Path) -> bytes:
    if command not in _FOLDER_OUTPUTS:
        images = command in ("vo", "rows")
        extra = ["--fps", RATE_HZ] if images else []
        _FOLDER_OUTPUTS[command] = _run(command, seq / "img1" if images else seq, seq, tmp_path / "folder", *extra)
    return _FOLDER_OUTPUTS[command]


@pytest.mark.parametrize(("storage", "command"), [("mcap", c) for c in COMMANDS] + [
    ("sqlite3", "track --camera"), ("sqlite3", "detect")])
def test_a_bag_gives_what_its_folder_gives_byte_for_byte(seq: Path, bags: dict[str, Path], tmp_path: Path,
                                                         storage: str, command: str,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    folder = _folder_output(command, seq, tmp_path)
    assert folder.count(b"\n") >= FRAMES  # a line per frame at least (tracks and detections: several)
    capsys.readouterr()
    assert _run(command, bags[storage], seq, tmp_path / "bag") == folder
    assert "no camera calibration" not in capsys.readouterr().err  # the bag's own camera, not the reference rig


def test_spray_acts_on_a_bags_camera_and_refuses_one_without_its_mounting(seq: Path, tmp_path: Path,
                                                                          capsys: pytest.CaptureFixture[str]) -> None:
    bag = _bag(seq, tmp_path / "bag", "mcap")
    assert cli("spray", bag, "--ledger", f"sqlite:///{tmp_path / 'l.db'}", "--out", tmp_path / "o") == 0
    assert f"{FRAMES} frames" in capsys.readouterr().out
    bare = _bag(seq, tmp_path / "bare", "mcap", tf=False)
    assert cli("spray", bare, "--ledger", f"sqlite:///{tmp_path / 'l2.db'}", "--out", tmp_path / "o2") == 2
    err = capsys.readouterr().err
    assert "no chain from base_footprint" in err  # the warning says why the bag gave no camera
    last = err.strip().splitlines()[-1]
    assert last.startswith("error: ") and "never acts on guessed geometry" in last


@pytest.mark.parametrize("command", ["track", "detect"])
def test_a_missing_topic_is_one_line_and_exit_code_2(bags: dict[str, Path], tmp_path: Path, command: str,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    bag = bags["mcap"]
    capsys.readouterr()
    assert cli(command, bag, "--topic", "/nope", "--out", tmp_path / "out") == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("error: ")
    assert "/nope" in err and "sensor_msgs/msg/" in err and str(bag) in err


def test_a_topic_for_a_folder_is_refused(seq: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    assert cli("track", seq, "--topic", TOPIC, "--out", tmp_path / "t.txt") == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "a ROS bag for --topic" in err
