"""Spray boom geometry: nozzles, their ground footprints, valve timing; YAML load and save.

Each nozzle wets a **rectangle** on the ground, centred on the nozzle's robot-frame position
``(x_robot_m, y_robot_m)`` and aligned with the robot frame (REP-103: x forward, y left):
``footprint_length_m`` along robot x, ``footprint_width_m`` along robot y. A flat-fan nozzle pointed
straight down gives such a strip. Neighbouring footprints of a boom should tile across (touch without
overlapping, ``|Δy| = width``): overlapping strips spray the ground under the overlap twice, which the spray
evaluation counts as a double spray when it lands on a plant.

The file format (``configs/nozzles.yaml`` ships the default boom)::

    valve_open_latency_s: 0.03     # command → spray reaches the ground
    valve_close_latency_s: 0.02    # command → spray stops on the ground
    min_pulse_s: 0.04              # shortest open time the valve can do
    min_gap_s: 0.04                # shortest closed time between two pulses
    flow_ml_per_s: 5.0             # flow of one open nozzle
    nozzles:
      - {index: 0, x_robot_m: -0.9, y_robot_m: 0.45, footprint_length_m: 0.05, footprint_width_m: 0.3}
      - ...

Unknown keys are rejected (``rowsight.core.config.from_mapping``); every error is one line naming the file,
the key, what was expected and what came.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from rowsight.core.config import from_mapping, load_yaml, to_mapping
from rowsight.core.errors import ConfigError, InputError

DEFAULT_BOOM_FILE = "nozzles.yaml"


#: Largest valve latency, seconds (a larger one is milliseconds written as seconds).
MAX_LATENCY_S = 2.0
#: Largest minimum pulse or gap, seconds.
MAX_PULSE_S = 5.0
#: Largest nozzle footprint side, metres.
MAX_FOOTPRINT_M = 10.0
#: Farthest nozzle from the robot origin along either axis, metres.
MAX_NOZZLE_OFFSET_M = 20.0
#: Largest flow of one nozzle, millilitres per second.
MAX_FLOW_ML_PER_S = 10_000.0


def _finite(name: str, value: float, *, positive: bool = False, nonneg: bool = False,
            limit: float | None = None, unit: str = "") -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v) or (positive and v <= 0) or (nonneg and v < 0):
        what = "a number > 0" if positive else "a number >= 0" if nonneg else "a finite number"
        raise InputError(None, f"{name}: {what}", repr(value))
    if limit is not None and abs(v) > limit:
        what = f"a number up to {limit:g}" if positive or nonneg else f"a number within ±{limit:g}"
        raise InputError(None, f"{name}: {what}{' ' + unit if unit else ''}", repr(value))
    return v


@dataclass(frozen=True)
class Nozzle:
    """One nozzle and its rectangular ground footprint.

    Attributes:
        index: Valve number (unique on the boom, >= 0); drivers map it to a pin or relay channel.
        x_robot_m: Footprint centre along robot x (forward), metres; negative behind the robot origin.
        y_robot_m: Footprint centre along robot y (left), metres.
        footprint_length_m: Footprint extent along robot x, metres (> 0). A longer footprint keeps every
            ground point wet for longer (``length / speed`` seconds) and tolerates more timing error.
        footprint_width_m: Footprint extent along robot y, metres (> 0).
    """

    index: int
    x_robot_m: float
    y_robot_m: float
    footprint_length_m: float
    footprint_width_m: float

    def __post_init__(self) -> None:
        if isinstance(self.index, bool) or int(self.index) != self.index or self.index < 0:
            raise InputError(None, "index: a non-negative integer", repr(self.index))
        object.__setattr__(self, "index", int(self.index))
        for name in ("x_robot_m", "y_robot_m"):
            object.__setattr__(self, name, _finite(name, getattr(self, name), limit=MAX_NOZZLE_OFFSET_M, unit="m"))
        for name in ("footprint_length_m", "footprint_width_m"):
            object.__setattr__(self, name, _finite(name, getattr(self, name), positive=True,
                                                   limit=MAX_FOOTPRINT_M, unit="m"))

    def footprint_corners_robot_m(self) -> NDArray[np.float64]:
        """The footprint's corners ``(4, 2)`` in the robot frame (metres), counter-clockwise."""
        hl, hw = 0.5 * self.footprint_length_m, 0.5 * self.footprint_width_m
        x, y = self.x_robot_m, self.y_robot_m
        return np.array([[x - hl, y - hw], [x + hl, y - hw], [x + hl, y + hw], [x - hl, y + hw]])


@dataclass(frozen=True)
class Boom:
    """A row of nozzles and the timing of their valves.

    Attributes:
        nozzles: The nozzles, sorted by ``index`` (indices unique).
        valve_open_latency_s: Time from an open command until spray reaches the ground, seconds (>= 0).
            The planner sends open commands this much earlier.
        valve_close_latency_s: Time from a close command until spray stops on the ground, seconds (>= 0).
        min_pulse_s: Shortest open time the valve supports, seconds (>= 0); shorter pulses are lengthened.
        min_gap_s: Shortest closed time between two pulses of one valve, seconds (>= 0); shorter gaps are
            bridged (the pulses merge).
        flow_ml_per_s: Liquid flow of one open nozzle, millilitres per second (>= 0).
    """

    nozzles: tuple[Nozzle, ...]
    valve_open_latency_s: float = 0.03
    valve_close_latency_s: float = 0.02
    min_pulse_s: float = 0.04
    min_gap_s: float = 0.04
    flow_ml_per_s: float = 5.0

    def __post_init__(self) -> None:
        nozzles = tuple(self.nozzles)
        if not nozzles:
            raise InputError(None, "nozzles: a non-empty list", "an empty list")
        for i, n in enumerate(nozzles):
            if not isinstance(n, Nozzle):
                raise InputError(None, f"nozzles[{i}]: a Nozzle", type(n).__name__)
        idx = [n.index for n in nozzles]
        if len(set(idx)) != len(idx):
            dup = sorted({i for i in idx if idx.count(i) > 1})
            raise InputError(None, "nozzles: unique nozzle indices", f"index {dup[0]} twice")
        object.__setattr__(self, "nozzles", tuple(sorted(nozzles, key=lambda n: n.index)))
        limits = {"valve_open_latency_s": (MAX_LATENCY_S, "s"), "valve_close_latency_s": (MAX_LATENCY_S, "s"),
                  "min_pulse_s": (MAX_PULSE_S, "s"), "min_gap_s": (MAX_PULSE_S, "s"),
                  "flow_ml_per_s": (MAX_FLOW_ML_PER_S, "ml/s")}
        for name, (limit, unit) in limits.items():
            object.__setattr__(self, name, _finite(name, getattr(self, name), nonneg=True, limit=limit, unit=unit))

    def __len__(self) -> int:
        return len(self.nozzles)

    @property
    def indices(self) -> tuple[int, ...]:
        """Nozzle indices in boom order."""
        return tuple(n.index for n in self.nozzles)

    def nozzle(self, index: int) -> Nozzle:
        """The nozzle with valve number *index*."""
        for n in self.nozzles:
            if n.index == index:
                return n
        raise InputError(None, f"a nozzle index in {list(self.indices)}", repr(index))

    def geometry(self) -> NDArray[np.float64]:
        """``(N, 4)`` float64 rows ``x_robot_m, y_robot_m, footprint_length_m, footprint_width_m``."""
        return np.array(
            [[n.x_robot_m, n.y_robot_m, n.footprint_length_m, n.footprint_width_m] for n in self.nozzles]
        )

    def extent_robot_m(self) -> tuple[float, float, float, float]:
        """Bounding box ``(x_min, x_max, y_min, y_max)`` of all footprints in the robot frame, metres."""
        c = np.concatenate([n.footprint_corners_robot_m() for n in self.nozzles])
        return (float(c[:, 0].min()), float(c[:, 0].max()), float(c[:, 1].min()), float(c[:, 1].max()))

    def latency_s(self, open_: bool) -> float:
        """Valve latency of an open (``True``) or close (``False``) command, seconds."""
        return self.valve_open_latency_s if open_ else self.valve_close_latency_s

    def check_camera_footprint(
        self,
        footprint_robot_m: ArrayLike,
        *,
        reaction_distance_m: float = 0.0,
        source: str | Path | None = None,
    ) -> None:
        """Refuse a boom whose nozzles a plant reaches before the camera has seen it (or never passes).

        The robot drives forward (+x): a plant enters the camera footprint at its front edge and moves
        backwards through the robot frame. A nozzle can spray it only if the nozzle's footprint starts at
        least *reaction_distance_m* behind the camera footprint's front edge (time to detect, confirm and
        open the valve at the robot's speed), and only if it overlaps the camera footprint across the rows
        (a plant outside the camera's width is never seen). A boom that fails either sprays nothing there,
        silently; this check makes it one line instead.

        Args:
            footprint_robot_m: The camera footprint on the ground, ``(N, 2)`` robot-frame metres (e.g.
                ``camera.footprint_robot_m()``; NaN vertices, rays above the horizon, are ignored).
            reaction_distance_m: Ground distance a plant travels between entering the image and the
                valve's spray reaching the ground, metres (>= 0): e.g. ``max_speed_mps × (frames to
                confirm / frame rate + valve_open_latency_s)``.
            source: The boom file, named in messages.

        Raises:
            InputError: A nozzle ahead of the camera footprint's front edge (less *reaction_distance_m*),
                or beside it, e.g. ``boom.yaml: expected nozzle 0 behind the camera's view (its footprint's
                front edge at most 0.635 m ahead of the robot origin), got 1.2 m``.
        """
        fp = np.asarray(footprint_robot_m, dtype=np.float64).reshape(-1, 2)
        fp = fp[np.isfinite(fp).all(axis=1)]
        if len(fp) < 3:
            raise InputError(source, "a camera footprint on the ground (at least 3 finite vertices)",
                             f"{len(fp)} vertices")
        reaction = _finite("reaction_distance_m", reaction_distance_m, nonneg=True)
        front = float(fp[:, 0].max()) - reaction
        y_lo, y_hi = float(fp[:, 1].min()), float(fp[:, 1].max())
        for n in self.nozzles:
            lead = n.x_robot_m + 0.5 * n.footprint_length_m
            if lead > front:
                how = f" less the reaction distance {reaction:g} m" if reaction else ""
                raise InputError(
                    source, f"nozzle {n.index} behind the camera's view (its footprint's front edge at most "
                    f"{front:.3g} m ahead of the robot origin: the camera footprint's front edge{how}; a plant "
                    "reaches a nozzle ahead of that before it is seen)", f"{lead:.3g} m",
                )
            a, b = n.y_robot_m - 0.5 * n.footprint_width_m, n.y_robot_m + 0.5 * n.footprint_width_m
            if b <= y_lo or a >= y_hi:
                raise InputError(
                    source, f"nozzle {n.index} across the camera's view (y from {y_lo:.3g} to {y_hi:.3g} m): "
                    "plants beside the view are never seen", f"its footprint at y {a:.3g} to {b:.3g} m",
                )


def _split_config_error(message: str) -> tuple[str, str | None]:
    """Turn ``"where: expected X, got Y"`` into ``("where: X", "Y")`` for an :class:`InputError`."""
    head, sep, rest = message.partition(": expected ")
    if sep:
        exp, sep2, got = rest.rpartition(", got ")
        return (f"key {head!r}: {exp}", got) if sep2 else (f"key {head!r}: {rest}", None)
    return message, None


def boom_from_mapping(data: Any, source: str | Path | None = None) -> Boom:
    """Build a :class:`Boom` from a mapping like the YAML file's.

    Raises:
        InputError: One line naming *source*, the key, what was expected and what came.
    """
    if not isinstance(data, dict):
        raise InputError(source, "a mapping with keys nozzles, valve_open_latency_s, …", type(data).__name__)
    known = ("nozzles", "valve_open_latency_s", "valve_close_latency_s", "min_pulse_s", "min_gap_s",
             "flow_ml_per_s")
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise InputError(source, f"only the keys {', '.join(known)}", f"unknown key {unknown[0]!r}")
    if "nozzles" not in data:
        raise InputError(source, "key 'nozzles': a list of nozzles", "no such key")
    raw = data["nozzles"]
    if not isinstance(raw, list) or not raw:
        raise InputError(source, "key 'nozzles': a non-empty list of nozzles", repr(raw))
    nozzles = []
    fields = ("index", "x_robot_m", "y_robot_m", "footprint_length_m", "footprint_width_m")
    for i, item in enumerate(raw):
        where = f"nozzles[{i}]"
        if not isinstance(item, dict):
            raise InputError(source, f"key {where!r}: a mapping with keys {', '.join(fields)}", repr(item))
        missing = [f for f in fields if f not in item]
        if missing:
            raise InputError(source, f"key '{where}.{missing[0]}' (a nozzle needs {', '.join(fields)})",
                             "no such key")
        nozzles.append(_build(Nozzle, item, where, source))
    rest = {k: v for k, v in data.items() if k != "nozzles"}
    return _build(Boom, {**rest, "nozzles": tuple(nozzles)}, "", source)


def _build(cls: Any, mapping: dict[str, Any], where: str, source: str | Path | None) -> Any:
    try:
        return from_mapping(cls, mapping, where=where)
    except ConfigError as exc:
        msg = str(exc)
        if "unknown key" in msg:
            tail = msg.partition("unknown key ")[2]
            key, _, known = tail.partition(" for ")
            known = known.partition("known: ")[2]
            raise InputError(source, f"in {where or 'the boom'} only the keys {known}",
                             f"unknown key {key}") from None
        expected, got = _split_config_error(msg)
        raise InputError(source, expected, got) from None
    except InputError as exc:
        prefix = f"{where}." if where else ""
        key, sep, desc = exc.expected.partition(": ")
        expected = f"key '{prefix}{key}': {desc}" if sep else exc.expected
        raise InputError(source, expected, exc.got) from None


def load_boom(path: str | Path) -> Boom:
    """Read a boom YAML file (format in the module docs).

    Raises:
        InputError: One line naming the file, the key, what was expected and what came (a missing file,
            bad YAML, an unknown or missing key, a value of the wrong type or out of range).
    """
    p = Path(path)
    try:
        data = load_yaml(p)
    except ConfigError as exc:
        raise InputError(p, "a readable boom YAML file", str(exc).partition(": ")[2] or str(exc)) from None
    return boom_from_mapping(data, p)


def boom_to_mapping(boom: Boom) -> dict[str, Any]:
    """A plain ``dict`` of *boom* in the file's layout (timing first, then the nozzles)."""
    m = to_mapping(boom)
    nozzles = m.pop("nozzles")
    return {**m, "nozzles": nozzles}


def save_boom(boom: Boom, path: str | Path) -> Path:
    """Write *boom* as YAML (readable by :func:`load_boom`); returns the path."""
    p = Path(path)
    m = boom_to_mapping(boom)
    head = {k: v for k, v in m.items() if k != "nozzles"}
    lines = ["# rowsight spray boom: footprints are rectangles centred on (x_robot_m, y_robot_m),",
             "# length along robot x (forward), width along robot y (left); metres and seconds.",
             yaml.safe_dump(head, sort_keys=False).rstrip(), "nozzles:"]
    for n in m["nozzles"]:
        lines.append("  - {" + ", ".join(f"{k}: {v!r}" for k, v in n.items()) + "}")
    p.write_text("\n".join(lines) + "\n")
    return p


def default_boom() -> Boom:
    """The boom shipped in ``rowsight/configs/nozzles.yaml`` (4 nozzles 0.9 m behind the camera)."""
    ref = resources.files("rowsight") / "configs" / DEFAULT_BOOM_FILE
    with resources.as_file(ref) as p:
        return load_boom(p)
