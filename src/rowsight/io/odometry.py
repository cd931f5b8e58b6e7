"""Odometry CSV files: one robot pose per frame, in the odometry frame.

The file has a header line and one row per frame::

    frame,t_s,x_odom_m,y_odom_m,yaw_odom_rad,speed_mps
    1,0.000,0.0000,0.0000,0.00000,0.50
    2,0.033,0.0167,0.0000,0.00000,0.50

``frame`` is 1-based like MOTChallenge files (frame ``k`` is the source's ``index = k - 1``);
``speed_mps`` is optional (signed: negative when reversing; empty or ``nan`` when unknown). Columns may
come in any order; extra columns are ignored. Rows need not be sorted, but each frame appears once.

A MOTChallenge sequence folder may hold an ``odometry.csv``; frame sources do not attach it on their own
(pass it as ``odometry=`` to :func:`rowsight.io.sources.open_source`). Trackers that run on detection
files without images can use :class:`OdometryTrack` directly.
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.arrays import frozen
from rowsight.core.errors import InputError
from rowsight.core.frame import Odometry
from rowsight.core.transforms import Pose2D

log = logging.getLogger(__name__)

#: Columns every odometry CSV must have.
REQUIRED_COLUMNS: tuple[str, ...] = ("frame", "t_s", "x_odom_m", "y_odom_m", "yaw_odom_rad")
#: Optional columns.
OPTIONAL_COLUMNS: tuple[str, ...] = ("speed_mps",)
_HEADER_HINT = "frame,t_s,x_odom_m,y_odom_m,yaw_odom_rad[,speed_mps]"

#: Fastest plausible ground speed of a field robot, m/s (from the positions or the speed column).
MAX_SPEED_MPS = 10.0
#: Fastest plausible heading change, rad/s (about 170°/s). Yaw written in degrees exceeds it at once.
MAX_YAW_RATE_RAD_S = 3.0
#: Longest plausible time between two consecutive frames, seconds (a longer one: t_s not in seconds).
MAX_FRAME_INTERVAL_S = 10.0



@dataclass(frozen=True, eq=False)
class OdometryTrack:
    """Odometry of a sequence as struct-of-arrays, sorted by frame (read-only arrays, length N).

    Attributes:
        frame: ``(N,)`` int64 1-based frame numbers, strictly increasing.
        t_s: ``(N,)`` float64 time stamps in seconds.
        x_odom_m: ``(N,)`` float64 robot x in the odometry frame, metres.
        y_odom_m: ``(N,)`` float64 robot y in the odometry frame, metres.
        yaw_odom_rad: ``(N,)`` float64 robot heading in the odometry frame, radians.
        speed_mps: ``(N,)`` float64 signed forward speed in m/s, NaN where unknown.

    Raises:
        InputError: Arrays of different lengths, frames < 1 or repeated, non-finite poses or times.
    """

    frame: NDArray[np.int64]
    t_s: NDArray[np.float64]
    x_odom_m: NDArray[np.float64]
    y_odom_m: NDArray[np.float64]
    yaw_odom_rad: NDArray[np.float64]
    speed_mps: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        frame_f = np.asarray(self.frame, dtype=np.float64).reshape(-1)
        n = len(frame_f)
        if not np.all(np.isfinite(frame_f)) or np.any(frame_f < 1) or np.any(frame_f != np.round(frame_f)):
            raise InputError(None, "OdometryTrack.frame: 1-based integer frame numbers", "other values")
        frame = frame_f.astype(np.int64)
        cols: dict[str, NDArray[np.float64]] = {}
        for name in ("t_s", "x_odom_m", "y_odom_m", "yaw_odom_rad", "speed_mps"):
            raw = getattr(self, name)
            arr = np.full(n, np.nan) if raw is None else np.array(raw, dtype=np.float64).reshape(-1)
            if arr.shape != (n,):
                raise InputError(None, f"OdometryTrack.{name} of length {n}", str(len(arr)))
            if name != "speed_mps" and not np.all(np.isfinite(arr)):
                raise InputError(None, f"finite OdometryTrack.{name}", "NaN or inf")
            if name == "speed_mps" and np.any(np.isinf(arr)):
                raise InputError(None, "finite (or NaN) OdometryTrack.speed_mps", "inf")
            cols[name] = arr
        order = np.argsort(frame, kind="stable")
        frame = frame[order]
        if n > 1 and np.any(np.diff(frame) == 0):
            dup = int(frame[np.flatnonzero(np.diff(frame) == 0)[0]])
            raise InputError(None, "OdometryTrack.frame: each frame once", f"frame {dup} repeated")
        object.__setattr__(self, "frame", frozen(frame))
        for name, arr in cols.items():
            object.__setattr__(self, name, frozen(arr[order]))

    @staticmethod
    def empty() -> OdometryTrack:
        z = np.zeros(0)
        return OdometryTrack(np.zeros(0, np.int64), z, z, z, z, z)

    @staticmethod
    def from_poses(
        frames: ArrayLike, t_s: ArrayLike, poses: list[Pose2D], speed_mps: ArrayLike | None = None
    ) -> OdometryTrack:
        """Build from 1-based frame numbers, time stamps and ``T_odom_robot`` poses (one per frame)."""
        xyyaw = np.array([p.as_tuple() for p in poses], dtype=np.float64).reshape(-1, 3)
        return OdometryTrack(
            np.asarray(frames), np.asarray(t_s), xyyaw[:, 0], xyyaw[:, 1], xyyaw[:, 2],
            None if speed_mps is None else np.asarray(speed_mps),
        )

    def __len__(self) -> int:
        return len(self.frame)

    def _row(self, index0: int) -> int | None:
        k = int(index0) + 1
        i = int(np.searchsorted(self.frame, k))
        return i if i < len(self.frame) and self.frame[i] == k else None

    def at_frame(self, index0: int) -> Odometry | None:
        """Odometry at the frame with 0-based *index0* (file frame ``index0 + 1``), or ``None`` if absent."""
        i = self._row(index0)
        if i is None:
            return None
        assert self.speed_mps is not None  # set by __post_init__
        return Odometry(
            Pose2D(float(self.x_odom_m[i]), float(self.y_odom_m[i]), float(self.yaw_odom_rad[i])),
            float(self.speed_mps[i]),
        )

    def t_at_frame(self, index0: int) -> float | None:
        """Time stamp (s) of the frame with 0-based *index0*, or ``None`` if absent."""
        i = self._row(index0)
        return None if i is None else float(self.t_s[i])


def _number(p: Path, lineno: int, column: str, cell: str, *, allow_nan: bool = False) -> float:
    text = cell.strip()
    if allow_nan and text == "":
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{p}:{lineno}", f"a number in column {column!r}", repr(cell)) from None
    if math.isinf(value) or (math.isnan(value) and not allow_nan):
        raise InputError(f"{p}:{lineno}", f"a finite number in column {column!r}", repr(cell))
    return value


def read_odometry_csv(path: str | Path) -> OdometryTrack:
    """Read an odometry CSV (see the module docs for the format).

    Blank lines and lines starting with ``#`` are skipped.

    Raises:
        InputError: One line naming the file, line and column: a missing file, a header without a
            required column (``odo.csv:1: expected a header with column 'yaw_odom_rad' …``), a row with
            the wrong number of values, a non-numeric or non-finite value
            (``odo.csv:7: expected a number in column 'x_odom_m', got 'abc'``), a frame number that is
            not a positive integer, or a frame listed twice; or values that fail :func:`check_odometry`
            (time going backwards, yaw in degrees, implausible speeds).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig", errors="replace")
    except FileNotFoundError:
        raise InputError(p, "an odometry CSV file", "no such file") from None
    except OSError as exc:
        raise InputError(p, "a readable odometry CSV file", exc.strerror or str(exc)) from None
    lines = [(i, line) for i, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise InputError(p, f"an odometry CSV with the header {_HEADER_HINT}", "an empty file")
    header_line, header_text = lines[0]
    header = [h.strip() for h in next(csv.reader([header_text]))]
    for name in REQUIRED_COLUMNS:
        if name not in header:
            raise InputError(f"{p}:{header_line}", f"a header with column {name!r} ({_HEADER_HINT})",
                             f"columns {','.join(header)}")
    col = {name: header.index(name) for name in (*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS) if name in header}
    rows: list[tuple[float, ...]] = []
    row_lines: list[int] = []
    first_line: dict[int, int] = {}
    for lineno, row in zip((i for i, _ in lines[1:]), csv.reader(t for _, t in lines[1:]), strict=True):
        if len(row) != len(header):
            raise InputError(f"{p}:{lineno}", f"{len(header)} comma-separated values like the header",
                             str(len(row)))
        f = _number(p, lineno, "frame", row[col["frame"]])
        if f < 1 or f != round(f):
            raise InputError(f"{p}:{lineno}", "a 1-based integer in column 'frame'", repr(row[col["frame"]]))
        frame = int(f)
        if frame in first_line:
            raise InputError(f"{p}:{lineno}", "each frame once",
                             f"frame {frame} again (first on line {first_line[frame]})")
        first_line[frame] = lineno
        values = [float(frame)]
        values += [_number(p, lineno, name, row[col[name]]) for name in REQUIRED_COLUMNS[1:]]
        values.append(_number(p, lineno, "speed_mps", row[col["speed_mps"]], allow_nan=True)
                      if "speed_mps" in col else math.nan)
        rows.append(tuple(values))
        row_lines.append(lineno)
    if not rows:
        return OdometryTrack.empty()
    a = np.asarray(rows, dtype=np.float64)
    track = OdometryTrack(a[:, 0].astype(np.int64), a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5])
    line_of = dict(zip(a[:, 0].astype(np.int64).tolist(), row_lines, strict=True))
    check_odometry(track, p, [line_of[int(f)] for f in track.frame])
    return track


def check_odometry(track: OdometryTrack, source: str | Path | None = None,
                   lines: list[int] | None = None) -> None:
    """Refuse odometry whose times, units or ranges are implausible (checked between consecutive frames).

    * ``t_s`` must increase with the frame number (time going backwards or standing still is a broken
      log), by at most :data:`MAX_FRAME_INTERVAL_S` per frame (``t_s`` in milliseconds or nanoseconds);
    * the speed from the positions and the ``speed_mps`` column must stay within :data:`MAX_SPEED_MPS`
      (positions in millimetres, or a jump);
    * the heading may change by at most :data:`MAX_YAW_RATE_RAD_S` (after wrapping the step to ±π):
      a yaw written in degrees fails here at the first turn or jitter, and would otherwise move every plant
      in the tracker's map (and spray it twice).

    Args:
        track: The odometry, sorted by frame.
        source: The file (named in messages).
        lines: The file's line of each row of *track* (named in messages), or ``None``.

    Raises:
        InputError: One line naming the file and line, what was expected and what came.
    """
    n = len(track)
    if n == 0:
        return
    frame = track.frame

    def where(i: int) -> str | None:
        if lines is not None:
            return f"{source}:{lines[i]}" if source is not None else f"line {lines[i]}"
        return f"{source} (frame {frame[i]})" if source is not None else f"odometry frame {frame[i]}"

    assert track.speed_mps is not None  # set by __post_init__
    fast = np.flatnonzero(np.abs(np.nan_to_num(track.speed_mps)) > MAX_SPEED_MPS)
    if len(fast):
        i = int(fast[0])
        raise InputError(where(i), f"speed_mps within ±{MAX_SPEED_MPS:g} m/s", f"{track.speed_mps[i]:g}")
    if n < 2:
        return
    dt = np.diff(track.t_s)
    bad = np.flatnonzero(dt <= 0)
    if len(bad):
        i = int(bad[0]) + 1
        prev = f"line {lines[i - 1]}" if lines is not None else f"frame {frame[i - 1]}"
        verb = "going backwards" if dt[i - 1] < 0 else "standing still"
        raise InputError(where(i), f"t_s increasing with the frame number (frame {frame[i]} after frame "
                         f"{frame[i - 1]})", f"t_s={track.t_s[i]:g} after t_s={track.t_s[i - 1]:g} on {prev}: "
                         f"time {verb}")
    per_frame = dt / np.diff(frame)
    slow = np.flatnonzero(per_frame > MAX_FRAME_INTERVAL_S)
    if len(slow):
        i = int(slow[0]) + 1
        raise InputError(where(i), f"t_s in seconds (at most {MAX_FRAME_INTERVAL_S:g} s per frame)",
                         f"{per_frame[i - 1]:g} s per frame")
    speed = np.hypot(np.diff(track.x_odom_m), np.diff(track.y_odom_m)) / dt
    fast = np.flatnonzero(speed > MAX_SPEED_MPS)
    if len(fast):
        i = int(fast[0]) + 1
        raise InputError(where(i), f"positions in metres moving at most {MAX_SPEED_MPS:g} m/s",
                         f"{speed[i - 1]:.3g} m/s since the previous frame")
    step = np.diff(track.yaw_odom_rad)
    wrapped = (step + math.pi) % (2 * math.pi) - math.pi
    rate = np.abs(wrapped) / dt
    spin = np.flatnonzero(rate > MAX_YAW_RATE_RAD_S)
    if len(spin):
        i = int(spin[0]) + 1
        hint = " (yaw in degrees? the column is yaw_odom_rad)" if abs(math.radians(step[i - 1])) / dt[i - 1] \
            <= MAX_YAW_RATE_RAD_S else ""
        raise InputError(where(i), f"yaw_odom_rad in radians turning at most {MAX_YAW_RATE_RAD_S:g} rad/s",
                         f"a step of {step[i - 1]:g} in {dt[i - 1]:.3g} s{hint}")


def write_odometry_csv(path: str | Path, track: OdometryTrack) -> None:
    """Write *track* as an odometry CSV (with the ``speed_mps`` column; ``nan`` where unknown)."""
    assert track.speed_mps is not None  # set by __post_init__
    lines = [",".join((*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS))]
    for i in range(len(track)):
        lines.append(
            f"{track.frame[i]},{track.t_s[i]:.12g},{track.x_odom_m[i]:.12g},{track.y_odom_m[i]:.12g},"
            f"{track.yaw_odom_rad[i]:.12g},{track.speed_mps[i]:.12g}"
        )
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("\n".join(lines) + "\n")
