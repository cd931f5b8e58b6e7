"""Small simulated sequences for the application tests: one with images, one with detections only."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from rowsight.act.drivers.base import DriverResult
from rowsight.io.mot import MotRecords, read_mot, write_mot
from rowsight.sim.topdown import TopDownSimulator, write_sequence

FRAMES = 60  # straight: four plants reach the boom (valves open near frames 25, 27, 50 and 52)


@pytest.fixture(scope="session")
def sim_seq(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A straight-run sequence with images, ground truth, calibration and odometry."""
    seq = tmp_path_factory.mktemp("apps") / "seq"
    write_sequence(TopDownSimulator().run("straight", seed=1, frames=FRAMES), seq)
    return seq


def detections_only(seq: Path, dest: Path, with_calib: bool = True, with_seqinfo: bool = True) -> Path:
    """A folder with *seq*'s ground truth as ``det/det.txt`` and no images (fast to track and spray)."""
    (dest / "det").mkdir(parents=True, exist_ok=True)
    names = ["odometry.csv"] + (["seqinfo.ini"] if with_seqinfo else []) + (["calib.yaml"] if with_calib else [])
    for name in names:
        shutil.copy(seq / name, dest / name)
    gt = read_mot(seq / "gt" / "gt.txt")
    write_mot(dest / "det" / "det.txt", MotRecords(gt.frame, np.full(len(gt), -1), gt.xyxy, np.ones(len(gt))),
              kind="det")
    return dest


@pytest.fixture(scope="session")
def det_seq(sim_seq: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """*sim_seq* as detections only (seqinfo.ini, calib.yaml, det/det.txt, odometry.csv)."""
    return detections_only(sim_seq, tmp_path_factory.mktemp("apps") / "bare")


class FakeRelayBoard:
    """A relay board that only records its relays (``True``: valve open), for exit-path tests.

    Attributes:
        state: Nozzle → relay state now.
        ever_open: Nozzles that were ever open.
        closed: :meth:`close` was called.
    """

    def __init__(self, nozzles: tuple[int, ...] = (0, 1, 2, 3)) -> None:
        self.state = dict.fromkeys(nozzles, False)
        self.ever_open: set[int] = set()
        self.closed = False

    @property
    def nozzles(self) -> tuple[int, ...]:
        return tuple(self.state)

    @property
    def open_valves(self) -> list[int]:
        return [n for n, v in self.state.items() if v]

    def set(self, nozzle: int, open: bool, t_s: float) -> DriverResult:
        if self.closed:
            return DriverResult.failure("driver closed", nozzle, t_s)
        if nozzle not in self.state:
            return DriverResult.failure(f"unknown nozzle {nozzle}", nozzle, t_s)
        self.state[nozzle] = bool(open)
        if open:
            self.ever_open.add(nozzle)
        return DriverResult.success(nozzle, t_s)

    def close_all(self, t_s: float) -> DriverResult:
        if self.closed:
            return DriverResult.failure("driver closed", None, t_s)
        self.state = dict.fromkeys(self.state, False)
        return DriverResult.success(None, t_s)

    def close(self) -> None:
        self.state = dict.fromkeys(self.state, False)
        self.closed = True
