"""The one frame feed: every kind of source, detections from a file or an injected detector, resume."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.core.frame import Frame
from rowsight.io.feed import MAX_FEED_FRAMES, FeedItem, FrameFeed
from rowsight.io.odometry import read_odometry_csv
from tests.apps.conftest import FRAMES, detections_only, sim_seq  # noqa: F401  (fixture)


class CountingDetector:
    def __init__(self) -> None:
        self.frames: list[int] = []

    def detect(self, frame: Frame) -> Detections:
        self.frames.append(frame.index)
        return Detections(np.array([[1.0, 2.0, 3.0, 4.0]]))


@pytest.fixture(scope="module")
def bare(sim_seq: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:  # noqa: F811
    return detections_only(sim_seq, tmp_path_factory.mktemp("feed") / "bare")


def test_images_with_an_injected_detector(sim_seq):  # noqa: F811
    det = CountingDetector()
    feed = FrameFeed(sim_seq, detector=det, detections=None)
    # a simulated sequence has no det/det.txt: the detector runs on every image
    items = list(feed.iter_from(FRAMES - 4))
    assert [it.frame for it in items] == list(range(FRAMES - 4, FRAMES + 1))
    assert det.frames == [f - 1 for f in range(FRAMES - 4, FRAMES + 1)]  # earlier images were not decoded
    assert all(isinstance(it, FeedItem) and it.image is not None and len(it.detections) == 1 for it in items)
    assert items[0].depth is None and items[0].odometry is None
    assert feed.total_frames == FRAMES and feed.frame_rate_hz == 30.0 and feed.stats.frames == 5
    assert feed.image_size == (feed.seqinfo.width_px, feed.seqinfo.height_px)


def test_detections_only_with_odometry_and_resume(bare):
    odo = read_odometry_csv(bare / "odometry.csv")
    feed = FrameFeed(bare, odometry=odo)
    assert not feed.has_images and not feed.reads_images and not feed.needs_detector
    assert feed.total_frames == FRAMES
    all_items = list(feed)
    assert [it.frame for it in all_items] == list(range(1, FRAMES + 1))
    assert all(it.frame_obj is None and it.odometry is not None for it in all_items)
    resumed = list(feed.iter_from(30))
    assert [it.frame for it in resumed] == list(range(30, FRAMES + 1))
    assert [it.t_s for it in resumed] == [it.t_s for it in all_items[29:]]
    assert np.array_equal(resumed[0].detections.xyxy, all_items[29].detections.xyxy)


def test_images_with_a_detection_file_decodes_only_when_asked(sim_seq, bare, tmp_path):  # noqa: F811
    det = bare / "det" / "det.txt"
    with_images = FrameFeed(sim_seq, detections=det)
    without = FrameFeed(sim_seq, detections=det, use_images=False)
    assert with_images.reads_images and not without.reads_images
    a, b = next(iter(with_images)), next(iter(without))
    assert a.image is not None and b.image is None
    assert np.array_equal(a.detections.xyxy, b.detections.xyxy)


@pytest.mark.parametrize("case, fragment", [
    ("nothing", "images, a det/det.txt"),
    ("past seqLength", "seqLength"),
    ("huge frame", "frame numbers up to"),
    ("missing", "no such path"),
])
def test_bad_sources_are_one_line_errors(bare, tmp_path, case, fragment):
    src = tmp_path / "src"
    if case == "nothing":
        src.mkdir()
    elif case == "past seqLength":
        (src / "det").mkdir(parents=True)
        (src / "seqinfo.ini").write_text((bare / "seqinfo.ini").read_text())
        (src / "det" / "det.txt").write_text("1,-1,1,1,5,5,1,-1,-1,-1\n5000,-1,1,1,5,5,1,-1,-1,-1\n")
    elif case == "huge frame":  # no seqinfo.ini: bounded by MAX_FEED_FRAMES, never 100 M empty frames
        (src / "det").mkdir(parents=True)
        (src / "det" / "det.txt").write_text(f"1,-1,1,1,5,5,1,-1,-1,-1\n{MAX_FEED_FRAMES + 1},-1,1,1,5,5,1,-1,-1,-1\n")
    with pytest.raises(InputError, match=fragment) as err:
        FrameFeed(src)
    assert "\n" not in str(err.value)


def test_a_source_that_needs_a_detector_says_so_when_iterated(sim_seq):  # noqa: F811
    feed = FrameFeed(sim_seq)
    assert feed.needs_detector
    with pytest.raises(InputError, match="a detector"):
        next(iter(feed))


class FailingDetector:
    def detect(self, frame: Frame) -> Detections:
        if frame.index == 3:
            raise InputError(frame.name, "a colour image", "a bad one")
        return Detections.empty()


def test_prefetching_gives_the_same_items_and_raises_the_workers_errors(sim_seq):  # noqa: F811
    plain = [(it.frame, it.t_s, len(it.detections)) for it in FrameFeed(sim_seq, detector=CountingDetector())]
    ahead = FrameFeed(sim_seq, detector=CountingDetector(), prefetch=3)
    assert [(it.frame, it.t_s, len(it.detections)) for it in ahead] == plain
    with pytest.raises(InputError, match="a colour image"):
        list(FrameFeed(sim_seq, detector=FailingDetector(), prefetch=2))
    it = iter(FrameFeed(sim_seq, detector=CountingDetector(), prefetch=2))
    next(it)
    it.close()  # stopping early stops the worker thread
    import threading

    assert not any(t.name == "rowsight-feed" and t.is_alive() for t in threading.enumerate())


@pytest.mark.parametrize("prefetch", [-1, 1.5, True, 1000])
def test_a_bad_prefetch_is_refused(sim_seq, prefetch):  # noqa: F811
    with pytest.raises(InputError, match="prefetch"):
        FrameFeed(sim_seq, detector=CountingDetector(), prefetch=prefetch)
