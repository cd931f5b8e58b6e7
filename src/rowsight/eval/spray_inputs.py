"""Inputs of the spray evaluation: boom geometry, true poses and plants, valve events and open intervals.

Files (a run's folder): the simulator's ``poses.csv`` and ``plants.csv``, the spray app's
``valve_events.csv`` (planned ground times) and ``valve_actual.csv`` (when the valves really switched), and
the boom YAML (``nozzles.yaml``). Readers name the file and the line of anything malformed.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from rowsight.core.config import load_yaml
from rowsight.core.errors import ConfigError, InputError

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
EVENTS_HEADER = ("t_s", "frame", "nozzle", "plant_id", "action")
ACTUAL_EVENTS_FILE = "valve_actual.csv"  # beside valve_events.csv: when the valves really switched
VALVE_TIMES = ("auto", "actual", "intended")


# ----------------------------------------------------------------------------------------- inputs
class _NozzleLike(Protocol):
    index: int
    x_robot_m: float
    y_robot_m: float
    footprint_length_m: float
    footprint_width_m: float


class BoomLike(Protocol):
    """What the evaluation needs of a boom (``rowsight.act.spray.Boom`` has it)."""

    @property
    def nozzles(self) -> Sequence[_NozzleLike]: ...

    @property
    def flow_ml_per_s(self) -> float: ...


@dataclass(frozen=True, eq=False)
class BoomGeometry:
    """Nozzle footprints as arrays (all ``(N,)``; metres) plus valve timing and flow.

    Rows are in nozzle order; ``index`` maps a nozzle number in the events to a row.
    """

    index: I64
    x_m: F64
    y_m: F64
    length_m: F64
    width_m: F64
    flow_ml_per_s: float = 0.0
    min_pulse_s: float = 0.0
    min_gap_s: float = 0.0

    @staticmethod
    def of(boom: BoomLike | BoomGeometry | str | Path) -> BoomGeometry:
        """From a boom object, a :class:`BoomGeometry` or a boom YAML file."""
        if isinstance(boom, BoomGeometry):
            return boom
        if isinstance(boom, str | Path):
            return read_boom_geometry(boom)
        nz = list(boom.nozzles)
        return BoomGeometry(
            np.array([n.index for n in nz], dtype=np.int64),
            np.array([n.x_robot_m for n in nz], float), np.array([n.y_robot_m for n in nz], float),
            np.array([n.footprint_length_m for n in nz], float),
            np.array([n.footprint_width_m for n in nz], float),
            float(boom.flow_ml_per_s), float(getattr(boom, "min_pulse_s", 0.0)),
            float(getattr(boom, "min_gap_s", 0.0)),
        )

    def __len__(self) -> int:
        return len(self.index)

    def row(self, nozzle: int) -> int:
        hit = np.flatnonzero(self.index == nozzle)
        if not len(hit):
            raise InputError(None, f"a nozzle index in {self.index.tolist()}", repr(nozzle))
        return int(hit[0])


def read_boom_geometry(path: str | Path) -> BoomGeometry:
    """The footprints and flow of a boom YAML (``rowsight.act.spray.load_boom`` validates it fully)."""
    p = Path(path)
    try:
        data = load_yaml(p)
    except ConfigError as exc:
        raise InputError(p, "a readable boom YAML file", str(exc).partition(": ")[2] or str(exc)) from None
    raw = data.get("nozzles")
    if not isinstance(raw, list) or not raw:
        raise InputError(p, "key 'nozzles': a non-empty list of nozzles", repr(raw))
    keys = ("index", "x_robot_m", "y_robot_m", "footprint_length_m", "footprint_width_m")
    rows = []
    for i, n in enumerate(raw):
        try:
            rows.append([float(n[k]) for k in keys])
        except (KeyError, TypeError, ValueError):
            raise InputError(p, f"key 'nozzles[{i}]': a mapping with numbers {', '.join(keys)}", repr(n)) from None
    a = np.array(rows)

    def num(key: str) -> float:
        try:
            return float(data.get(key, 0.0))
        except (TypeError, ValueError):
            raise InputError(p, f"key {key!r}: a number", repr(data.get(key))) from None

    return BoomGeometry(a[:, 0].astype(np.int64), a[:, 1], a[:, 2], a[:, 3], a[:, 4], num("flow_ml_per_s"),
                        num("min_pulse_s"), num("min_gap_s"))


@dataclass(frozen=True, eq=False)
class PoseTrack:
    """True robot poses ``T_field_robot`` (all ``(N,)``; seconds, metres, radians), time increasing."""

    t_s: F64
    x_m: F64
    y_m: F64
    yaw_rad: F64
    frame: I64 | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, float).reshape(-1)
        if len(t) == 0:
            raise InputError(None, "at least one pose", "none")
        if np.any(np.diff(t) <= 0):
            raise InputError(None, "pose times strictly increasing", "a repeated or decreasing t_s")
        object.__setattr__(self, "t_s", t)
        for name in ("x_m", "y_m"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), float).reshape(-1))
        object.__setattr__(self, "yaw_rad", np.unwrap(np.asarray(self.yaw_rad, float).reshape(-1)))
        fr = np.arange(1, len(t) + 1) if self.frame is None else np.asarray(self.frame, np.int64)
        object.__setattr__(self, "frame", fr)

    def __len__(self) -> int:
        return len(self.t_s)

    def at(self, t_s: F64) -> tuple[F64, F64, F64]:
        """Poses interpolated linearly at times *t_s* (clamped to the track), three ``(M,)`` arrays."""
        t = np.asarray(t_s, float)
        return (np.interp(t, self.t_s, self.x_m), np.interp(t, self.t_s, self.y_m),
                np.interp(t, self.t_s, self.yaw_rad))


@dataclass(frozen=True, eq=False)
class PlantDiscs:
    """Ground-truth plants (all ``(P,)``): ids, kind (``"crop"``/``"weed"``), centre (m), radius (m)."""

    ids: I64
    kind: NDArray[np.str_]
    x_m: F64
    y_m: F64
    radius_m: F64

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def crop(self) -> NDArray[np.bool_]:
        return np.asarray(self.kind) == "crop"


@dataclass(frozen=True, eq=False)
class ValveIntervals:
    """Open intervals (all ``(M,)``): nozzle index, ground open and close times (s), plant id (-1: none)."""

    nozzle: I64
    t_open_s: F64
    t_close_s: F64
    plant_id: I64

    @staticmethod
    def empty() -> ValveIntervals:
        z = np.zeros(0)
        return ValveIntervals(z.astype(np.int64), z, z, z.astype(np.int64))

    def __len__(self) -> int:
        return len(self.nozzle)


class ValveEventRow(NamedTuple):
    """One line of ``valve_events.csv``."""

    t_s: float
    frame: int
    nozzle: int
    plant_id: int
    action: str


def _read_table(path: str | Path, columns: Sequence[str], what: str) -> tuple[Path, list[tuple[int, dict[str, str]]]]:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(p, f"a {what} CSV file", "no such file") from None
    except OSError as exc:
        raise InputError(p, f"a readable {what} CSV file", exc.strerror or str(exc)) from None
    lines = [(i, ln) for i, ln in enumerate(text.splitlines(), 1) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(p, f"a {what} CSV with the header {','.join(columns)}", "an empty file")
    header = [h.strip() for h in next(csv.reader([lines[0][1]]))]
    for c in columns:
        if c not in header:
            raise InputError(f"{p}:{lines[0][0]}", f"a header with column {c!r} ({','.join(columns)})",
                             f"columns {','.join(header)}")
    rows = []
    for (lineno, _), row in zip(lines[1:], csv.reader(t for _, t in lines[1:]), strict=True):
        if len(row) != len(header):
            raise InputError(f"{p}:{lineno}", f"{len(header)} comma-separated values like the header", str(len(row)))
        rows.append((lineno, {h: v.strip() for h, v in zip(header, row, strict=True)}))
    return p, rows


def _num(p: Path, lineno: int, row: dict[str, str], col: str, integer: bool = False) -> float:
    cell = row[col]
    try:
        v = float(cell)
    except ValueError:
        raise InputError(f"{p}:{lineno}", f"a number in column {col!r}", repr(cell)) from None
    if not math.isfinite(v) or (integer and v != round(v)):
        raise InputError(f"{p}:{lineno}", f"a finite {'integer' if integer else 'number'} in column {col!r}",
                         repr(cell))
    return v


def read_poses_csv(path: str | Path) -> PoseTrack:
    """Read a simulator ``poses.csv`` (true ``T_field_robot`` per frame).

    Raises:
        InputError: One line naming the file and line: missing column, bad number, time not increasing.
    """
    cols = ("frame", "t_s", "x_field_m", "y_field_m", "yaw_rad")
    p, rows = _read_table(path, cols, "poses")
    if not rows:
        raise InputError(p, "at least one pose row", "only a header")
    a = np.array([[_num(p, ln, r, c, c == "frame") for c in cols] for ln, r in rows])
    back = np.flatnonzero(np.diff(a[:, 1]) <= 0)
    if len(back):
        raise InputError(f"{p}:{rows[back[0] + 1][0]}", "t_s increasing from row to row", f"{a[back[0] + 1, 1]:g}")
    return PoseTrack(a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 0].astype(np.int64))


def read_plants_csv(path: str | Path) -> PlantDiscs:
    """Read a simulator ``plants.csv`` (``id,kind,x_field_m,y_field_m,radius_m[,stage]``)."""
    cols = ("id", "kind", "x_field_m", "y_field_m", "radius_m")
    p, rows = _read_table(path, cols, "plants")
    ids, kinds, vals = [], [], []
    for ln, r in rows:
        ids.append(int(_num(p, ln, r, "id", True)))
        if r["kind"] not in ("crop", "weed"):
            raise InputError(f"{p}:{ln}", "kind 'crop' or 'weed'", repr(r["kind"]))
        kinds.append(r["kind"])
        rad = _num(p, ln, r, "radius_m")
        if rad <= 0:
            raise InputError(f"{p}:{ln}", "radius_m > 0", repr(r["radius_m"]))
        vals.append((_num(p, ln, r, "x_field_m"), _num(p, ln, r, "y_field_m"), rad))
    a = np.array(vals).reshape(-1, 3)
    return PlantDiscs(np.array(ids, np.int64), np.array(kinds, dtype=str), a[:, 0], a[:, 1], a[:, 2])


def read_valve_events_csv(path: str | Path) -> list[ValveEventRow]:
    """Read ``valve_events.csv`` (``t_s,frame,nozzle,plant_id,action``; action ``open``/``close``)."""
    p, rows = _read_table(path, EVENTS_HEADER, "valve events")
    out = []
    for ln, r in rows:
        if r["action"] not in ("open", "close"):
            raise InputError(f"{p}:{ln}", "action 'open' or 'close'", repr(r["action"]))
        out.append(ValveEventRow(_num(p, ln, r, "t_s"), int(_num(p, ln, r, "frame", True)),
                                 int(_num(p, ln, r, "nozzle", True)), int(_num(p, ln, r, "plant_id", True)),
                                 r["action"]))
    return out


def valve_events_file(events_csv: str | Path, valve_times: str = "auto") -> tuple[Path, str]:
    """Which events file to score for a run whose intended events are *events_csv*.

    Args:
        events_csv: The run's ``valve_events.csv`` (the planner's intended ground times).
        valve_times: ``"actual"``: ``valve_actual.csv`` beside it (the times the valves really switched);
            ``"intended"``: *events_csv*; ``"auto"``: the actual times when that file exists.

    Returns:
        The file and ``"actual"`` or ``"intended"``.

    Raises:
        InputError: An unknown *valve_times*, or ``"actual"`` with no ``valve_actual.csv``.
    """
    if valve_times not in VALVE_TIMES:
        raise InputError("valve_times", f"one of {', '.join(VALVE_TIMES)}", repr(valve_times))
    actual = Path(events_csv).with_name(ACTUAL_EVENTS_FILE)
    if valve_times == "intended" or (valve_times == "auto" and not actual.is_file()):
        return Path(events_csv), "intended"
    if not actual.is_file():
        raise InputError(actual, "the valves' actual switching times (written by a simulated driver's run)",
                         "no such file")
    return actual, "actual"


def write_valve_events_csv(path: str | Path, rows: Iterable[ValveEventRow | tuple[float, int, int, int, str]]) -> Path:
    """Write ``valve_events.csv`` (times with 9 decimals); returns the path."""
    p = Path(path)
    lines = [",".join(EVENTS_HEADER)]
    for t, frame, nozzle, pid, action in rows:
        lines.append(f"{float(t):.9f},{int(frame)},{int(nozzle)},{int(pid)},{action}")
    p.write_text("\n".join(lines) + "\n")
    return p


def intervals_from_events(events: Iterable[ValveEventRow | tuple[float, int, int, int, str]],
                          t_end_s: float) -> ValveIntervals:
    """Pair each nozzle's ``open`` with its next ``close`` (see the module docs for the rules).

    Args:
        events: Rows ``(t_s, frame, nozzle, plant_id, action)`` in any order (stable within a nozzle).
        t_end_s: Close time of an interval still open at the end (the last pose), seconds.
    """
    by_nozzle: dict[int, list[tuple[float, int, int, str]]] = {}
    for order, (t, _f, n, pid, action) in enumerate(events):
        by_nozzle.setdefault(int(n), []).append((float(t), order, int(pid), str(action)))
    rows: list[tuple[int, float, float, int]] = []
    for n, evs in sorted(by_nozzle.items()):
        evs.sort()
        t_open, pid_open = None, -1
        for t, _o, pid, action in evs:
            if action == "open" and t_open is None:
                t_open, pid_open = t, pid
            elif action == "close" and t_open is not None:
                if t > t_open:
                    rows.append((n, t_open, t, pid_open))
                t_open = None
        if t_open is not None and t_end_s > t_open:
            rows.append((n, t_open, float(t_end_s), pid_open))
    return _intervals(rows)


def _intervals(rows: list[tuple[int, float, float, int]]) -> ValveIntervals:
    if not rows:
        return ValveIntervals.empty()
    return ValveIntervals(np.array([r[0] for r in rows], np.int64), np.array([r[1] for r in rows], float),
                          np.array([r[2] for r in rows], float), np.array([r[3] for r in rows], np.int64))
