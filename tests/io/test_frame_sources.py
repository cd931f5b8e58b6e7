"""Frame sources: video files, image folders, MOTChallenge sequences, and how bad input is handled."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.core.frame import Frame
from rowsight.io.images import (
    ImageFolderSource,
    MotSequenceSource,
    iter_image_files,
    natural_sort_key,
    read_image,
)
from rowsight.io.mot import SeqInfo, write_seqinfo
from rowsight.io.odometry import OdometryTrack, write_odometry_csv
from rowsight.io.sources import MAX_WARNINGS_PER_REASON, FrameSource, SourceStats, open_source
from rowsight.io.video import VideoSource

W, H = 64, 48


# ---------------------------------------------------------------------------------------------- builders
def tone(i: int, size: tuple[int, int] = (W, H)) -> np.ndarray:
    """A flat BGR image whose grey level encodes *i* < 32 (8 * i + 4), so order survives lossy codecs."""
    return np.full((size[1], size[0], 3), 8 * i + 4, dtype=np.uint8)


def level(frame: Frame) -> int:
    """The *i* encoded by :func:`tone`."""
    return round((float(frame.image.mean()) - 4) / 8)


def write_images(folder: Path, names: list[str], sizes: dict[str, tuple[int, int]] | None = None) -> Path:
    """Write one :func:`tone` image per name; name k gets level k."""
    folder.mkdir(parents=True, exist_ok=True)
    for k, name in enumerate(names):
        assert cv2.imwrite(str(folder / name), tone(k, (sizes or {}).get(name, (W, H))))
    return folder


def write_video(path: Path, n: int, fps: float = 10.0, fourcc: str = "mp4v") -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (W, H))
    assert writer.isOpened(), f"this OpenCV build cannot write {fourcc} to {path.suffix}"
    for i in range(n):
        writer.write(tone(i))
    writer.release()
    return path


def write_sequence(seq: Path, n: int, *, frame_rate: float = 25.0, seq_length: int | None = None) -> Path:
    write_images(seq / "img1", [f"{k:06d}.jpg" for k in range(1, n + 1)])
    info = SeqInfo(seq.name, seq_length or n, W, H, frame_rate, "img1", ".jpg")
    write_seqinfo(seq / "seqinfo.ini", info)
    return seq


def one_line_error(exc: pytest.ExceptionInfo[InputError]) -> str:
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def warnings_of(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]


# ---------------------------------------------------------------------------------------------- video
@pytest.mark.parametrize(("suffix", "fourcc"), [(".mp4", "mp4v"), (".avi", "MJPG")])
def test_video_yields_frames_in_order_with_time_stamps(tmp_path: Path, suffix: str, fourcc: str) -> None:
    path = write_video(tmp_path / f"clip{suffix}", 12, fps=10.0, fourcc=fourcc)
    with open_source(path) as src:
        assert isinstance(src, VideoSource)
        assert (src.kind, src.num_frames, src.frame_rate_hz, src.image_size) == ("video", 12, 10.0, (W, H))
        assert src.names is None and src.seqinfo is None
        frames = list(src)
    assert [f.index for f in frames] == list(range(12))
    assert [level(f) for f in frames] == list(range(12))
    assert [f.t_s for f in frames] == pytest.approx([i / 10.0 for i in range(12)])
    assert frames[3].name == f"clip{suffix}:3"
    assert all(f.image.dtype == np.uint8 and f.image.shape == (H, W, 3) for f in frames)
    assert src.stats == SourceStats(frames=12)


def test_video_frame_rate_argument_overrides_the_container(tmp_path: Path) -> None:
    src = open_source(write_video(tmp_path / "clip.mp4", 4, fps=10.0), frame_rate_hz=4.0)
    assert [f.t_s for f in src] == pytest.approx([0.0, 0.25, 0.5, 0.75])


def test_video_can_be_iterated_twice_and_closed_mid_iteration(tmp_path: Path) -> None:
    src = open_source(write_video(tmp_path / "clip.mp4", 6))
    first = [level(f) for f in src]
    assert [level(f) for f in src] == first
    it = iter(src)
    next(it)
    src.close()
    list(it)  # a closed capture ends the iteration quietly


def test_truncated_video_yields_what_it_can_and_warns(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    full = write_video(tmp_path / "full.avi", 30, fourcc="MJPG")
    cut = tmp_path / "cut.avi"
    data = full.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    src = open_source(cut)
    assert src.num_frames == 30
    with caplog.at_level(logging.WARNING):
        frames = list(src)
    assert 0 < len(frames) < 30
    assert [f.index for f in frames] == list(range(len(frames)))
    assert any(f"read {len(frames)} of 30 frames" in m and "truncated" in m for m in warnings_of(caplog))


def test_mp4_cut_before_its_index_is_an_input_error(tmp_path: Path) -> None:
    # OpenCV writes the MP4 index (moov atom) last, so half a file cannot be opened at all.
    full = write_video(tmp_path / "full.mp4", 30)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    with pytest.raises(InputError) as exc:
        open_source(cut)
    assert str(cut) in one_line_error(exc)


@pytest.mark.parametrize(
    ("name", "content", "fragment"),
    [
        ("notes.mp4", b"this is not a video", "expected a video file OpenCV can open"),
        ("data.csv", b"a,b\n1,2\n", "expected a video file OpenCV can open"),
        ("empty.avi", b"", "expected a video file OpenCV can open"),
        ("missing.mp4", None, "no such file"),
    ],
)
def test_unreadable_video_is_an_input_error_naming_the_file(
    tmp_path: Path, name: str, content: bytes | None, fragment: str
) -> None:
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError) as exc:
        open_source(path)
    msg = one_line_error(exc)
    assert str(path) in msg and fragment in msg


# ---------------------------------------------------------------------------------------------- images
def test_image_folder_natural_order_indices_and_time_stamps(tmp_path: Path) -> None:
    folder = write_images(tmp_path / "imgs", ["f1.png", "f2.png", "f10.png", "f11.png"])
    with open_source(folder, frame_rate_hz=2.0) as src:
        assert isinstance(src, ImageFolderSource)
        assert (src.kind, src.num_frames, src.frame_rate_hz) == ("images", 4, 2.0)
        assert src.names == ["f1.png", "f2.png", "f10.png", "f11.png"]
        frames = list(src)
    assert [f.name for f in frames] == src.names
    assert [level(f) for f in frames] == [0, 1, 2, 3]  # written in that order
    assert [f.index for f in frames] == [0, 1, 2, 3]
    assert [f.t_s for f in frames] == pytest.approx([0.0, 0.5, 1.0, 1.5])
    assert src.image_size == (W, H)


def test_image_folder_default_rate_is_30_hz(tmp_path: Path) -> None:
    src = open_source(write_images(tmp_path / "imgs", ["a.png", "b.png"]))
    assert [f.t_s for f in src] == pytest.approx([0.0, 1 / 30])


def test_image_extensions_are_case_insensitive(tmp_path: Path) -> None:
    names = ["a.JPG", "b.jpeg", "c.Png", "d.bmp", "e.TIF", "f.tiff"]
    src = open_source(write_images(tmp_path / "imgs", names))
    assert [f.name for f in src] == names
    assert src.stats.frames == 6 and src.stats.skipped() == 0


def test_empty_folder_is_an_input_error(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError) as exc:
        open_source(tmp_path / "empty")
    msg = one_line_error(exc)
    assert msg.startswith(str(tmp_path / "empty"))
    assert "expected image files (.jpg" in msg and msg.endswith("got none")


def test_folder_without_images_names_what_it_found(tmp_path: Path) -> None:
    folder = tmp_path / "docs"
    folder.mkdir()
    (folder / "readme.txt").write_text("hi")
    (folder / "Images").mkdir()
    with pytest.raises(InputError) as exc:
        open_source(folder)
    assert one_line_error(exc).endswith("got none (1 other file(s): readme.txt; sub-folder(s): Images)")


def test_non_image_files_are_counted_with_one_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    folder = write_images(tmp_path / "imgs", ["1.png", "2.png", "3.png"])
    for junk in ("notes.txt", "labels.csv", "._1.png"):  # ._1.png: macOS metadata, not an image
        (folder / junk).write_text("x")
    (folder / "sub").mkdir()  # sub-folders are not files: neither read nor counted
    with caplog.at_level(logging.WARNING):
        src = open_source(folder)
        frames = list(src)
    assert [f.name for f in frames] == ["1.png", "2.png", "3.png"]
    assert src.stats == SourceStats(frames=3, not_image=3)
    assert src.stats.skipped() == 3
    assert len([m for m in warnings_of(caplog) if "non-image" in m]) == 1


def test_corrupt_image_is_counted_and_skipped_with_indices_kept(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    folder = write_images(tmp_path / "imgs", ["0001.jpg", "0002.jpg", "0003.jpg", "0004.jpg"])
    (folder / "0003.jpg").write_bytes(b"\xff\xd8\xff garbage, not a JPEG")
    with caplog.at_level(logging.WARNING):
        src = open_source(folder)
        frames = list(src)
    assert [f.name for f in frames] == ["0001.jpg", "0002.jpg", "0004.jpg"]
    assert [f.index for f in frames] == [0, 1, 3]  # det.txt frame = index + 1 stays aligned with the files
    assert [level(f) for f in frames] == [0, 1, 3]
    assert src.stats == SourceStats(frames=3, undecodable=1)
    assert src.num_frames == 4
    assert any("0003.jpg" in m and "could not decode" in m for m in warnings_of(caplog))


def test_truncated_and_empty_image_files_are_undecodable(tmp_path: Path) -> None:
    folder = write_images(tmp_path / "imgs", ["a.jpg", "b.png", "c.png"])
    data = (folder / "a.jpg").read_bytes()
    (folder / "a.jpg").write_bytes(data[: len(data) // 3])
    (folder / "b.png").write_bytes(b"")
    src = open_source(folder)
    assert [f.name for f in src] == ["c.png"]
    assert src.stats.undecodable == 2


def test_images_of_another_size_are_skipped_and_counted(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    names = ["1.png", "2.png", "3.png", "4.png"]
    folder = write_images(tmp_path / "imgs", names, sizes={"2.png": (32, 24), "4.png": (W, H + 2)})
    with caplog.at_level(logging.WARNING):
        src = open_source(folder)
        frames = list(src)
    assert [f.name for f in frames] == ["1.png", "3.png"]
    assert [f.index for f in frames] == [0, 2]
    assert src.stats == SourceStats(frames=2, size_mismatch=2)
    msgs = warnings_of(caplog)
    assert any("2.png" in m and f"expected {W}x{H} px" in m and "got 32x24 px" in m for m in msgs)


def test_many_bad_files_warn_a_few_times_then_summarise(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    n_bad = MAX_WARNINGS_PER_REASON + 4
    folder = write_images(tmp_path / "imgs", ["good.png"])
    for k in range(n_bad):
        (folder / f"bad{k}.png").write_bytes(b"nope")
    with caplog.at_level(logging.WARNING):
        src = open_source(folder)
        assert len(list(src)) == 1
    msgs = warnings_of(caplog)
    assert src.stats.undecodable == n_bad
    assert len([m for m in msgs if "could not decode" in m]) == MAX_WARNINGS_PER_REASON
    assert any(f"skipped {n_bad} undecodable" in m for m in msgs)


def test_single_image_file_is_a_source_of_one_frame(tmp_path: Path) -> None:
    write_images(tmp_path, ["shot.png"])
    src = open_source(tmp_path / "shot.png")
    assert (src.kind, src.num_frames, src.names, src.image_size) == ("images", 1, ["shot.png"], (W, H))
    (frame,) = list(src)
    assert (frame.index, frame.t_s, frame.name) == (0, 0.0, "shot.png")


def test_single_undecodable_image_file_is_an_input_error(tmp_path: Path) -> None:
    path = tmp_path / "broken.jpg"
    path.write_bytes(b"not an image")
    with pytest.raises(InputError) as exc:
        open_source(path)
    assert one_line_error(exc).startswith(f"{path}: expected an image file OpenCV can decode")


def test_read_image(tmp_path: Path) -> None:
    write_images(tmp_path, ["a.png"])
    img = read_image(tmp_path / "a.png")
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    gray = tmp_path / "gray.png"
    cv2.imwrite(str(gray), np.zeros((5, 7), np.uint8))
    assert read_image(gray).shape == (5, 7, 3)


@pytest.mark.parametrize(
    ("name", "content", "got"),
    [
        ("missing.png", None, "no such file"),
        ("empty.png", b"", "an empty file"),
        ("x.png", b"abc", "undecodable"),
    ],
)
def test_read_image_errors(tmp_path: Path, name: str, content: bytes | None, got: str) -> None:
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError) as exc:
        read_image(path)
    msg = one_line_error(exc)
    assert str(path) in msg and got in msg


def test_iter_image_files_lists_images_in_natural_order(tmp_path: Path) -> None:
    for name in ("img10.png", "img2.PNG", "img1.jpg", "notes.txt"):
        (tmp_path / name).write_bytes(b"")
    (tmp_path / "dir.png").mkdir()
    assert [p.name for p in iter_image_files(tmp_path)] == ["img1.jpg", "img2.PNG", "img10.png"]
    with pytest.raises(InputError):
        list(iter_image_files(tmp_path / "nope"))


@pytest.mark.parametrize(
    ("names", "expected"),
    [
        (["10.jpg", "2.jpg", "1.jpg"], ["1.jpg", "2.jpg", "10.jpg"]),
        (["b.png", "A1.png", "a10.png", "a9.png"], ["A1.png", "a9.png", "a10.png", "b.png"]),
        (["row2_f10.png", "row10_f1.png", "row2_f9.png"], ["row2_f9.png", "row2_f10.png", "row10_f1.png"]),
        (["1.jpg", "01.jpg"], ["01.jpg", "1.jpg"]),  # ties on value fall back to the exact name
    ],
)
def test_natural_sort_key(names: list[str], expected: list[str]) -> None:
    assert sorted(names, key=natural_sort_key) == expected


# ---------------------------------------------------------------------------------------------- MOT
def test_mot_sequence_yields_frames_with_seqinfo_rate(tmp_path: Path) -> None:
    seq = write_sequence(tmp_path / "seq-01", 5, frame_rate=25.0)
    with open_source(seq) as src:
        assert isinstance(src, MotSequenceSource)
        assert src.kind == "mot" and src.seqinfo is not None
        assert (src.seqinfo.name, src.seqinfo.seq_length, src.frame_rate_hz) == ("seq-01", 5, 25.0)
        assert src.num_frames == 5 and src.names == [f"{k:06d}.jpg" for k in range(1, 6)]
        frames = list(src)
    assert [f.index for f in frames] == [0, 1, 2, 3, 4]
    assert [level(f) for f in frames] == [0, 1, 2, 3, 4]
    assert [f.t_s for f in frames] == pytest.approx([k / 25.0 for k in range(5)])
    assert src.image_size == (W, H)


def test_mot_sequence_with_missing_images_warns_and_keeps_frame_numbers(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    seq = write_sequence(tmp_path / "seq", 6)
    (seq / "img1" / "000003.jpg").unlink()
    (seq / "img1" / "000006.jpg").unlink()
    (seq / "img1" / "notes.txt").write_text("x")
    (seq / "img1" / "._000004.jpg").write_text("x")  # hidden: must not break frame-number indexing
    with caplog.at_level(logging.WARNING):
        src = open_source(seq)
        frames = list(src)
    assert [f.index for f in frames] == [0, 1, 3, 4]  # 000004.jpg is frame 4 → index 3
    assert src.stats.not_image == 2
    assert any("seqLength=6" in m and "has 4 image(s)" in m and "frame: 3" in m for m in warnings_of(caplog))


def test_mot_sequence_passed_as_its_seqinfo_file(tmp_path: Path) -> None:
    seq = write_sequence(tmp_path / "seq", 2)
    assert open_source(seq / "seqinfo.ini").kind == "mot"


@pytest.mark.parametrize("marker", ["img1", "gt", "det"])
def test_folder_that_looks_like_mot_without_seqinfo_is_an_error(tmp_path: Path, marker: str) -> None:
    seq = tmp_path / "seq"
    write_images(seq / "img1", ["000001.jpg"]) if marker == "img1" else (seq / marker).mkdir(parents=True)
    with pytest.raises(InputError) as exc:
        open_source(seq)
    msg = one_line_error(exc)
    assert str(seq / "seqinfo.ini") in msg and f"has {marker}/" in msg


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[Sequence]\nname=s\nimWidth=64\nimHeight=48\n", "seqLength"),
        ("[Sequence]\nseqLength=3\nimWidth=wide\nimHeight=48\n", "imWidth"),
        ("[Sequence]\nseqLength=3.5\nimWidth=64\nimHeight=48\n", "seqLength"),
        ("[Sequence]\nseqLength=0\nimWidth=64\nimHeight=48\n", "seqLength"),
        ("[Sequence]\nseqLength=3\nimWidth=64\nimHeight=48\nframeRate=fast\n", "frameRate"),
        ("[Seq]\nseqLength=3\nimWidth=64\nimHeight=48\n", "[Sequence]"),
        ("seqLength=3\nimWidth=64\n", "[section]"),
        ("[Sequence]\nseqLength=3\nseqLength=4\nimWidth=64\nimHeight=48\n", "seqLength"),
        ("", "[Sequence]"),
    ],
)
def test_malformed_seqinfo_is_an_input_error_naming_file_and_key(tmp_path: Path, text: str, key: str) -> None:
    seq = tmp_path / "seq"
    write_images(seq / "img1", ["000001.jpg"])
    (seq / "seqinfo.ini").write_text(text)
    with pytest.raises(InputError) as exc:
        open_source(seq)
    msg = one_line_error(exc)
    assert str(seq / "seqinfo.ini") in msg and key in msg


def test_mot_sequence_without_its_image_folder_is_an_error(tmp_path: Path) -> None:
    seq = write_sequence(tmp_path / "seq", 2)
    (seq / "seqinfo.ini").write_text("[Sequence]\nseqLength=2\nimWidth=64\nimHeight=48\nimDir=frames\n")
    with pytest.raises(InputError) as exc:
        open_source(seq)
    assert "imDir=frames" in one_line_error(exc)


def test_mot_sequence_with_images_of_another_extension_is_an_error(tmp_path: Path) -> None:
    seq = write_sequence(tmp_path / "seq", 2)
    (seq / "seqinfo.ini").write_text("[Sequence]\nseqLength=2\nimWidth=64\nimHeight=48\nimExt=png\n")
    with pytest.raises(InputError) as exc:
        open_source(seq)
    assert "ending in .png" in one_line_error(exc)


# ---------------------------------------------------------------------------------------------- detection
@pytest.mark.parametrize(
    ("build", "kind", "cls"),
    [
        (lambda d: write_video(d / "v.mp4", 3), "video", VideoSource),
        (lambda d: write_images(d / "imgs", ["a.png"]), "images", ImageFolderSource),
        (lambda d: write_images(d, ["a.png"]) / "a.png", "images", ImageFolderSource),
        (lambda d: write_sequence(d / "seq", 2), "mot", MotSequenceSource),
    ],
)
def test_open_source_detects_the_kind(tmp_path: Path, build, kind: str, cls: type[FrameSource]) -> None:
    src = open_source(build(tmp_path))
    assert src.kind == kind and isinstance(src, cls)


def test_open_source_missing_path(tmp_path: Path) -> None:
    with pytest.raises(InputError) as exc:
        open_source(tmp_path / "nowhere")
    assert one_line_error(exc) == (
        f"{tmp_path / 'nowhere'}: expected a video file, an image folder or a MOTChallenge sequence folder, "
        "got no such file or folder"
    )


@pytest.mark.parametrize("rate", [0.0, -5.0, math.nan, math.inf])
def test_bad_frame_rate_argument(tmp_path: Path, rate: float) -> None:
    folder = write_images(tmp_path / "imgs", ["a.png"])
    with pytest.raises(InputError) as exc:
        open_source(folder, frame_rate_hz=rate)
    assert "frame_rate_hz" in one_line_error(exc)


# ---------------------------------------------------------------------------------------------- odometry
def _odometry(n: int) -> OdometryTrack:
    frames = np.arange(1, n + 1)
    return OdometryTrack(frames, frames / 10.0, frames * 0.1, np.zeros(n), np.zeros(n), np.full(n, 1.0))


@pytest.mark.parametrize("as_path", [False, True])
def test_sources_attach_odometry_by_frame_index(tmp_path: Path, as_path: bool) -> None:
    folder = write_images(tmp_path / "imgs", ["1.png", "2.png", "3.png"])
    track = _odometry(2)  # no row for the third frame
    odometry: OdometryTrack | Path = track
    if as_path:
        odometry = tmp_path / "odometry.csv"
        write_odometry_csv(odometry, track)
    frames = list(open_source(folder, odometry=odometry))
    assert frames[0].odometry is not None and frames[0].odometry.T_odom_robot.x_m == pytest.approx(0.1)
    assert frames[1].odometry is not None and frames[1].odometry.speed_mps == pytest.approx(1.0)
    assert frames[2].odometry is None


def test_video_attaches_odometry(tmp_path: Path) -> None:
    frames = list(open_source(write_video(tmp_path / "v.mp4", 3), odometry=_odometry(3)))
    assert [f.odometry.T_odom_robot.x_m for f in frames if f.odometry] == pytest.approx([0.1, 0.2, 0.3])


def test_mot_sequence_does_not_attach_its_odometry_csv_by_itself(tmp_path: Path) -> None:
    seq = write_sequence(tmp_path / "seq", 2)
    write_odometry_csv(seq / "odometry.csv", _odometry(2))
    assert all(f.odometry is None for f in open_source(seq))
    assert all(f.odometry is not None for f in open_source(seq, odometry=seq / "odometry.csv"))
