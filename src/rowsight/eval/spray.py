"""Spray evaluation of simulator runs: coverage, double sprays, misses and chemical use.

Inputs (one run's folder): the simulator's ``poses.csv`` (``frame,t_s,x_field_m,y_field_m,yaw_rad``: true
``T_field_robot`` per frame; further columns ignored) and ``plants.csv``
(``id,kind,x_field_m,y_field_m,radius_m,stage``, kind ``crop``/``weed``), the spray app's
``valve_events.csv`` (``t_s,frame,nozzle,plant_id,action``: ``t_s`` is when the spray starts or stops on
the ground, action ``open``/``close``) and a copy of the boom YAML (``nozzles.yaml``).

Definitions
    * **Open interval**: one ``open`` of a nozzle up to its next ``close``. Repeated opens (or closes) are
      ignored; an interval still open at the end closes at the last pose.
    * **Swept footprint**: the union of the nozzle's ground rectangle over the interval along the *true*
      trajectory (poses interpolated linearly in time; the rectangle sampled at least every quarter of its
      shorter side, always at both ends, so the union is exact up to slivers of that step's rotation).
    * **Coverage** of a plant: fraction of its disc (``radius_m`` around its position; rasterised on
      ``cell_m`` cells, at most 2 mm) inside the union of all swept footprints. Per plant also
      ``sprays`` (open intervals whose swept footprint touches the disc) and the **double-sprayed** area:
      cells covered by two or more different *applications*; the plant is *double sprayed* when that
      exceeds ``double_tolerance`` (2 %) of its area. An application is a set of intervals of different
      nozzles that overlap in time: adjacent nozzles spraying one plant in one pass are one application even
      where their swept strips overlap (they do when the robot turns); a later pass, or a valve that reopens
      over a part it already sprayed, is a second one.
    * **Eligible** plants (crops only): those the boom *could* have covered completely after the plant was
      first seen: the union of every nozzle's footprint over the trajectory after ``t_seen + min_lead_s``
      covers at least ``eligible_coverage`` (99 %) of the disc. ``t_seen`` is the first pose whose camera
      footprint (``camera_footprint_m``, robot frame) contains the plant's centre, or the first pose when no
      footprint is given. A plant that the boom never passes completely (the robot stopped over it and
      reversed, or reversed before reaching it) cannot be sprayed and is not held against the planner.
    * **Miss**: an open interval whose swept footprint meets no plant disc at all (crop or weed);
      ``sprays_on_weeds_only`` counts those meeting weeds but no crop.
    * **Chemical**: open nozzle-seconds × ``flow_ml_per_s``. **Blanket**: every nozzle open whenever the
      robot moves (true speed above ``moving_speed_mps``). The **every-detection baseline**
      (:func:`baseline_intervals_every_detection`) opens a nozzle whenever any earlier detection's disc is
      under it, on every pass (no tracking, no memory of what was treated), with ideal timing along the
      true trajectory; the spray planner's ``treat_once=False`` mode gives the same behaviour in the app.

Floors the spray app aims for on back-and-forth and stop-and-go runs (:meth:`SprayEval.floors_met`):
coverage ≥ 95 % for ≥ 99 % of the eligible crops, no double spray, no spray missing every plant.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from rowsight.core.config import load_yaml
from rowsight.core.errors import ConfigError, InputError

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
EVENTS_HEADER = ("t_s", "frame", "nozzle", "plant_id", "action")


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



# ------------------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class PlantSprayResult:
    """One plant's outcome (see the module docs for the definitions)."""

    id: int
    kind: str
    coverage: float
    sprays: int
    double_fraction: float
    double_sprayed: bool
    eligible: bool


@dataclass(frozen=True)
class SprayEval:
    """The spray evaluation of one run.

    Attributes:
        crops: Crop plants in the run.
        eligible: Crops the boom could have covered after seeing them.
        covered_95: Eligible crops with coverage ≥ 95 %.
        covered_95_fraction: ``covered_95 / eligible`` (1.0 with no eligible crop).
        mean_coverage: Mean coverage of the eligible crops (0–1).
        double_sprayed: Crops (eligible or not) with a double-sprayed area above the tolerance.
        sprays: Open intervals in the run.
        sprays_missing: Open intervals meeting no plant disc at all (those cut short by the end of the
            recording are counted apart, in ``sprays_cut_at_end``).
        sprays_on_weeds_only: Open intervals meeting weeds but no crop.
        sprays_cut_at_end: Open intervals still open at the last pose that met no plant before it.
        open_nozzle_s: Sum of the open intervals' lengths, nozzle-seconds.
        chemical_ml: ``open_nozzle_s × flow``, millilitres.
        blanket_nozzle_s: Every nozzle open whenever the robot moves, nozzle-seconds.
        blanket_ml: Chemical of blanket spraying, millilitres.
        plants: Per-crop results.
    """

    crops: int
    eligible: int
    covered_95: int
    covered_95_fraction: float
    mean_coverage: float
    double_sprayed: int
    sprays: int
    sprays_missing: int
    sprays_on_weeds_only: int
    sprays_cut_at_end: int
    open_nozzle_s: float
    chemical_ml: float
    blanket_nozzle_s: float
    blanket_ml: float
    plants: tuple[PlantSprayResult, ...] = field(default_factory=tuple)

    @property
    def chemical_vs_blanket(self) -> float:
        """Chemical used as a fraction of blanket spraying (``nan`` when the robot never moved)."""
        return self.chemical_ml / self.blanket_ml if self.blanket_ml > 0 else math.nan

    def floors_met(self, min_coverage_fraction: float = 0.99) -> bool:
        """Coverage ≥ 95 % on ≥ *min_coverage_fraction* of eligible crops, no double spray, no miss."""
        return (self.covered_95_fraction >= min_coverage_fraction and self.double_sprayed == 0
                and self.sprays_missing == 0)

    def as_dict(self, per_plant: bool = True) -> dict[str, Any]:
        """JSON-ready ``dict`` (``chemical_vs_blanket`` is ``None`` when undefined)."""
        d: dict[str, Any] = {k: getattr(self, k) for k in (
            "crops", "eligible", "covered_95", "covered_95_fraction", "mean_coverage", "double_sprayed",
            "sprays", "sprays_missing", "sprays_on_weeds_only", "sprays_cut_at_end", "open_nozzle_s", "chemical_ml",
            "blanket_nozzle_s", "blanket_ml")}
        r = self.chemical_vs_blanket
        d["chemical_vs_blanket"] = None if math.isnan(r) else r
        d["floors_met"] = self.floors_met()
        if per_plant:
            d["plants"] = [p.__dict__.copy() for p in self.plants]
        return d


# ------------------------------------------------------------------------------------------ geometry
def _disc_cells(radius_m: float, cell_m: float) -> F64:
    """Centres ``(C, 2)`` of the *cell_m* cells whose centre lies inside a disc of *radius_m* at the origin."""
    n = max(1, math.ceil(radius_m / cell_m))
    c = (np.arange(-n, n) + 0.5) * cell_m
    xx, yy = np.meshgrid(c, c, indexing="ij")
    keep = xx * xx + yy * yy <= radius_m * radius_m
    if not keep.any():
        return np.zeros((1, 2))
    return np.column_stack([xx[keep], yy[keep]])


def _sample_times(poses: PoseTrack, t0: float, t1: float, geo: BoomGeometry) -> F64:
    """Times in ``[t0, t1]`` (both included) at which every footprint moves less than a quarter of its
    shorter side between samples."""
    step = 0.25 * float(np.min(np.minimum(geo.length_m, geo.width_m)))
    inner = poses.t_s[(poses.t_s > t0) & (poses.t_s < t1)]
    ts = np.concatenate([[t0], inner, [t1]])
    x, y, yaw = poses.at(ts)
    reach = float(np.max(np.hypot(np.abs(geo.x_m) + geo.length_m, np.abs(geo.y_m) + geo.width_m)))
    seg = np.hypot(np.diff(x), np.diff(y)) + np.abs(np.diff(yaw)) * reach
    out = [ts[:1]]
    for i, d in enumerate(seg):
        n = max(1, math.ceil(d / step))
        out.append(np.linspace(ts[i], ts[i + 1], n + 1)[1:])
    return np.concatenate(out)


def _covered(cx: F64, cy: F64, px: float, py: float, r: float, x: F64, y: F64, yaw: F64, geo: BoomGeometry,
             j: int) -> NDArray[np.bool_]:
    """``(C,)``: disc cells (field centres *cx*, *cy*; disc at *px*, *py* of radius *r*) inside nozzle *j*'s
    footprint at any of the poses *x*, *y*, *yaw* (``(S,)`` each)."""
    c, s = np.cos(yaw), np.sin(yaw)
    fx = x + c * geo.x_m[j] - s * geo.y_m[j]
    fy = y + s * geo.x_m[j] + c * geo.y_m[j]
    near = np.hypot(fx - px, fy - py) <= r + 0.5 * math.hypot(geo.length_m[j], geo.width_m[j]) + 1e-9
    out = np.zeros(len(cx), dtype=bool)
    idx = np.flatnonzero(near)
    for a in range(0, len(idx), 64):
        k = idx[a:a + 64]
        dx, dy = cx[None, :] - fx[k, None], cy[None, :] - fy[k, None]
        rx, ry = c[k, None] * dx + s[k, None] * dy, -s[k, None] * dx + c[k, None] * dy
        out |= ((np.abs(rx) <= 0.5 * geo.length_m[j]) & (np.abs(ry) <= 0.5 * geo.width_m[j])).any(axis=0)
    return out


def _footprint_meets_discs(x: F64, y: F64, yaw: F64, geo: BoomGeometry, j: int, plants: PlantDiscs,
                           margin_m: float = 0.0) -> NDArray[np.bool_]:
    """``(S, P)``: nozzle *j*'s footprint at the *S* poses meets each plant disc (radius + *margin_m*)."""
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    dx, dy = plants.x_m[None, :] - x[:, None], plants.y_m[None, :] - y[:, None]
    rx, ry = c * dx + s * dy, -s * dx + c * dy
    u = np.maximum(np.abs(rx - geo.x_m[j]) - 0.5 * geo.length_m[j], 0.0)
    v = np.maximum(np.abs(ry - geo.y_m[j]) - 0.5 * geo.width_m[j], 0.0)
    r = plants.radius_m[None, :] + margin_m
    return u * u + v * v <= r * r


def _seen_times(poses: PoseTrack, plants: PlantDiscs, footprint: tuple[float, float, float, float] | None) -> F64:
    if footprint is None:
        return np.full(len(plants), poses.t_s[0])
    x0, x1, y0, y1 = footprint
    c, s = np.cos(poses.yaw_rad)[:, None], np.sin(poses.yaw_rad)[:, None]
    dx, dy = plants.x_m[None, :] - poses.x_m[:, None], plants.y_m[None, :] - poses.y_m[:, None]
    rx, ry = c * dx + s * dy, -s * dx + c * dy
    inside = (rx >= x0) & (rx <= x1) & (ry >= y0) & (ry <= y1)  # (N, P)
    first = np.argmax(inside, axis=0)
    return np.where(inside.any(axis=0), poses.t_s[first], np.inf)


def _near_spans(poses: PoseTrack, px: float, py: float, reach: float, t_from: float) -> list[tuple[float, float]]:
    """Time spans (after *t_from*) when a point is within *reach* of the robot origin."""
    d = np.hypot(poses.x_m - px, poses.y_m - py)
    near = (d <= reach) & (poses.t_s >= t_from)
    spans = []
    idx = np.flatnonzero(np.diff(np.concatenate([[0], near.astype(np.int8), [0]])))
    for a, b in zip(idx[::2], idx[1::2], strict=True):
        t0 = max(poses.t_s[max(a - 1, 0)], t_from)
        t1 = poses.t_s[min(b, len(poses) - 1)]
        if t1 > t0:
            spans.append((float(t0), float(t1)))
    return spans


def _applications(hits: list[tuple[float, float, NDArray[np.bool_], int]]) -> list[NDArray[np.bool_]]:
    """Union of the covered cells of each application: intervals ``(t_open, t_close, cells, nozzle)`` of
    different nozzles that overlap in time are joined (union-find)."""
    group = list(range(len(hits)))

    def root(a: int) -> int:
        while group[a] != a:
            group[a] = group[group[a]]
            a = group[a]
        return a

    for a in range(len(hits)):
        for b in range(a + 1, len(hits)):
            if hits[a][3] != hits[b][3] and hits[b][0] < hits[a][1] and hits[a][0] < hits[b][1]:
                group[root(b)] = root(a)
    apps: dict[int, NDArray[np.bool_]] = {}
    for a, (_, _, cov, _) in enumerate(hits):
        g = root(a)
        apps[g] = apps[g] | cov if g in apps else cov.copy()
    return list(apps.values())


# ------------------------------------------------------------------------------------------ evaluation
def evaluate_spray_arrays(
    poses: PoseTrack,
    plants: PlantDiscs,
    intervals: ValveIntervals,
    boom: BoomLike | BoomGeometry | str | Path,
    *,
    camera_footprint_m: tuple[float, float, float, float] | None = None,
    min_lead_s: float = 0.5,
    eligible_coverage: float = 0.99,
    double_tolerance: float = 0.02,
    cell_m: float | None = None,
    moving_speed_mps: float = 0.05,
) -> SprayEval:
    """Evaluate open intervals against the true trajectory and plants (definitions in the module docs).

    Args:
        poses: True robot poses.
        plants: Ground-truth plants (crops are scored; weeds count for misses).
        intervals: Open intervals (ground times).
        boom: Boom object, :class:`BoomGeometry` or boom YAML path.
        camera_footprint_m: ``(x_min, x_max, y_min, y_max)`` of the camera's ground view in the robot frame,
            metres, for eligibility; ``None``: every plant counts as seen at the first pose.
        min_lead_s: A plant is eligible only for boom passes at least this long after it was first seen.
        eligible_coverage: Least fraction of the disc the boom must be able to cover for eligibility.
        double_tolerance: Largest double-sprayed fraction of a disc that does not count as a double spray.
        cell_m: Raster cell size, metres; ``None``: 1/40 of each plant's radius, at most 2 mm (≈ 5000 cells a
            disc, coverage right to about 1 %). Smaller is more exact (error ≈ cell / radius) and slower.
        moving_speed_mps: Blanket spraying runs while the true speed is above this.
    """
    geo = BoomGeometry.of(boom)
    crops = np.flatnonzero(plants.crop)
    reach = float(np.max(np.hypot(np.abs(geo.x_m) + 0.5 * geo.length_m, np.abs(geo.y_m) + 0.5 * geo.width_m)))

    # sample every interval once
    samples: list[tuple[int, F64, F64, F64]] = []
    for m in range(len(intervals)):
        j = geo.row(int(intervals.nozzle[m]))
        ts = _sample_times(poses, float(intervals.t_open_s[m]), float(intervals.t_close_s[m]), geo)
        x, y, yaw = poses.at(ts)
        samples.append((j, x, y, yaw))

    # misses
    crop_mask = plants.crop
    missing = weeds_only = cut_at_end = 0
    t_last = float(poses.t_s[-1]) if len(poses) else 0.0
    for m, (j, x, y, yaw) in enumerate(samples):
        hit = _footprint_meets_discs(x, y, yaw, geo, j, plants).any(axis=0) if len(plants) else np.zeros(0, bool)
        if not hit.any():
            # a pulse the end of the recording cut short never had the chance to reach its plant
            if float(intervals.t_close_s[m]) >= t_last - 1e-6:
                cut_at_end += 1
            else:
                missing += 1
        elif not hit[crop_mask].any():
            weeds_only += 1

    t_seen = _seen_times(poses, plants, camera_footprint_m)
    results = []
    for i in crops:
        px, py, r = float(plants.x_m[i]), float(plants.y_m[i]), float(plants.radius_m[i])
        cells = _disc_cells(r, min(0.002, r / 40.0) if cell_m is None else cell_m)
        cx, cy = cells[:, 0] + px, cells[:, 1] + py
        layers = np.zeros(len(cells), dtype=np.int32)
        touched = 0
        hits: list[tuple[float, float, NDArray[np.bool_], int]] = []
        for m, (j, x, y, yaw) in enumerate(samples):
            if np.hypot(x - px, y - py).min() > reach + r:
                continue
            cov = _covered(cx, cy, px, py, r, x, y, yaw, geo, j)
            if cov.any():
                touched += 1
                hits.append((float(intervals.t_open_s[m]), float(intervals.t_close_s[m]), cov, j))
        # One application = intervals of *different* nozzles that overlap in time (adjacent nozzles of one
        # pass, whose swept strips may overlap a little when the robot turns). A valve that reopens, or a
        # later pass, is a second application: where it covers the same ground the plant is sprayed twice.
        apps = _applications(hits)
        for cov in apps:
            layers += cov
        coverage = float(np.mean(layers > 0))
        dbl = float(np.mean(layers >= 2))
        # eligibility: the whole boom's sweep after the plant was seen
        eligible = False
        if math.isfinite(t_seen[i]):
            potential = np.zeros(len(cells), dtype=bool)
            for t0, t1 in _near_spans(poses, px, py, reach + r + 0.05, float(t_seen[i]) + min_lead_s):
                ts = _sample_times(poses, t0, t1, geo)
                x, y, yaw = poses.at(ts)
                for j in range(len(geo)):
                    potential |= _covered(cx, cy, px, py, r, x, y, yaw, geo, j)
            eligible = bool(np.mean(potential) >= eligible_coverage)
        results.append(PlantSprayResult(int(plants.ids[i]), str(plants.kind[i]), coverage, touched, dbl,
                                        dbl > double_tolerance, eligible))

    open_s = float(np.sum(intervals.t_close_s - intervals.t_open_s)) if len(intervals) else 0.0
    dt = np.diff(poses.t_s)
    speed = np.hypot(np.diff(poses.x_m), np.diff(poses.y_m)) / dt if len(poses) > 1 else np.zeros(0)
    moving_s = float(np.sum(dt[speed > moving_speed_mps])) if len(poses) > 1 else 0.0
    el = [p for p in results if p.eligible]
    c95 = sum(p.coverage >= 0.95 for p in el)
    return SprayEval(
        crops=len(crops), eligible=len(el), covered_95=c95, covered_95_fraction=c95 / len(el) if el else 1.0,
        mean_coverage=float(np.mean([p.coverage for p in el])) if el else math.nan,
        double_sprayed=sum(p.double_sprayed for p in results), sprays=len(intervals),
        sprays_missing=missing, sprays_cut_at_end=cut_at_end, sprays_on_weeds_only=weeds_only, open_nozzle_s=open_s,
        chemical_ml=open_s * geo.flow_ml_per_s, blanket_nozzle_s=len(geo) * moving_s,
        blanket_ml=len(geo) * moving_s * geo.flow_ml_per_s, plants=tuple(results),
    )


def evaluate_spray(
    poses_csv: str | Path,
    plants_csv: str | Path,
    events_csv: str | Path,
    boom: BoomLike | BoomGeometry | str | Path | None = None,
    **kwargs: Any,
) -> SprayEval:
    """Evaluate a simulator run's ``valve_events.csv`` (see :func:`evaluate_spray_arrays` for *kwargs*).

    Args:
        poses_csv: The simulator's ``poses.csv``.
        plants_csv: The simulator's ``plants.csv``.
        events_csv: The spray app's ``valve_events.csv``.
        boom: Boom object or YAML path; ``None`` reads ``nozzles.yaml`` next to *events_csv*.

    Raises:
        InputError: A file is missing or malformed (one line naming the file and line).
    """
    poses = read_poses_csv(poses_csv)
    plants = read_plants_csv(plants_csv)
    events = read_valve_events_csv(events_csv)
    geo = BoomGeometry.of(Path(events_csv).with_name("nozzles.yaml") if boom is None else boom)
    for e in events:
        geo.row(e.nozzle)
    intervals = intervals_from_events(events, float(poses.t_s[-1]))
    return evaluate_spray_arrays(poses, plants, intervals, geo, **kwargs)


# ------------------------------------------------------------------------------------------ baseline
@dataclass(frozen=True, eq=False)
class FieldDetections:
    """Detections mapped into the field (all ``(M,)``): time seen (s), centre (m), radius (m)."""

    t_s: F64
    x_m: F64
    y_m: F64
    radius_m: F64

    def __len__(self) -> int:
        return len(self.t_s)


def detections_in_view(poses: PoseTrack, plants: PlantDiscs,
                       camera_footprint_m: tuple[float, float, float, float],
                       kinds: Sequence[str] = ("crop",)) -> FieldDetections:
    """Perfect per-frame detections: every plant of *kinds* whose centre is in the camera's view, per pose."""
    sel = np.isin(plants.kind, list(kinds))
    x0, x1, y0, y1 = camera_footprint_m
    c, s = np.cos(poses.yaw_rad)[:, None], np.sin(poses.yaw_rad)[:, None]
    dx, dy = plants.x_m[sel][None, :] - poses.x_m[:, None], plants.y_m[sel][None, :] - poses.y_m[:, None]
    rx, ry = c * dx + s * dy, -s * dx + c * dy
    f, p = np.nonzero((rx >= x0) & (rx <= x1) & (ry >= y0) & (ry <= y1))
    return FieldDetections(poses.t_s[f], plants.x_m[sel][p], plants.y_m[sel][p], plants.radius_m[sel][p])


def baseline_intervals_every_detection(
    detections: FieldDetections,
    poses: PoseTrack,
    boom: BoomLike | BoomGeometry | str | Path,
    *,
    margin_m: float = 0.01,
    resolution_s: float = 0.002,
    moving_speed_mps: float = 0.05,
) -> ValveIntervals:
    """Open intervals of a sprayer without tracking: every detection sprayed on every pass.

    A nozzle is open while the robot moves and the disc (radius + *margin_m*) of any detection made at or
    before that time meets its footprint, along the true trajectory (ideal timing: this baseline's only
    fault is having no memory of what it treated). Gaps shorter than the boom's ``min_gap_s`` are bridged
    and pulses shorter than ``min_pulse_s`` lengthened.

    Args:
        detections: Field positions of each frame's detections (:func:`detections_in_view`, or a detector's
            boxes projected to the ground).
        poses: True robot poses.
        boom: Boom object, :class:`BoomGeometry` or boom YAML path.
        margin_m: Added to every radius, metres.
        resolution_s: Time step of the open/closed decision, seconds.
        moving_speed_mps: Valves stay closed below this true speed.
    """
    geo = BoomGeometry.of(boom)
    t = np.arange(poses.t_s[0], poses.t_s[-1] + 0.5 * resolution_s, resolution_s)
    x, y, yaw = poses.at(t)
    v = np.hypot(np.gradient(x, t), np.gradient(y, t)) if len(t) > 1 else np.zeros(len(t))
    moving = v > moving_speed_mps
    # identical detections (the same disc seen in many frames) only matter from their first time
    order = np.argsort(detections.t_s, kind="stable")
    key = np.round(np.column_stack([detections.x_m, detections.y_m, detections.radius_m])[order], 9)
    det: PlantDiscs | None = None
    t_det = np.zeros(0)
    if len(key):
        _, first = np.unique(key, axis=0, return_index=True)
        first = np.sort(first)
        k = key[first]
        det = PlantDiscs(np.arange(len(k)), np.full(len(k), "crop"), k[:, 0], k[:, 1], k[:, 2])
        t_det = detections.t_s[order][first]
    rows: list[tuple[int, float, float, int]] = []
    gap_n = math.ceil(geo.min_gap_s / resolution_s - 1e-9)
    pulse_n = math.ceil(geo.min_pulse_s / resolution_s - 1e-9)
    for j in range(len(geo)):
        want = np.zeros(len(t), dtype=bool)
        if det is not None:
            for a in range(0, len(t), 2048):
                sl = slice(a, a + 2048)
                meet = _footprint_meets_discs(x[sl], y[sl], yaw[sl], geo, j, det, margin_m)
                want[sl] = (meet & (t_det[None, :] <= t[sl, None])).any(axis=1)
        want &= moving
        d = np.diff(np.concatenate([[0], want.astype(np.int8), [0]]))
        runs = [[int(a), int(b)] for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True)]
        merged: list[list[int]] = []
        for r in runs:
            if merged and r[0] - merged[-1][1] < gap_n:
                merged[-1][1] = r[1]
            else:
                merged.append(r)
        for a, b in merged:
            b = max(b, a + pulse_n)
            t1 = min(float(t[0] + b * resolution_s), float(poses.t_s[-1]))
            if t1 > t[a]:
                rows.append((int(geo.index[j]), float(t[a]), t1, -1))
    return _intervals(rows)


def baseline_events_every_detection(
    detections: FieldDetections,
    poses: PoseTrack,
    boom: BoomLike | BoomGeometry | str | Path,
    **kwargs: Any,
) -> list[ValveEventRow]:
    """:func:`baseline_intervals_every_detection` as ``valve_events.csv`` rows (for the same evaluation)."""
    return events_from_intervals(baseline_intervals_every_detection(detections, poses, boom, **kwargs), poses)


def events_from_intervals(intervals: ValveIntervals, poses: PoseTrack) -> list[ValveEventRow]:
    """Open/close rows of *intervals*, sorted by time; ``frame`` is the last pose frame at or before."""
    rows = []
    for m in range(len(intervals)):
        for t, action in ((float(intervals.t_open_s[m]), "open"), (float(intervals.t_close_s[m]), "close")):
            k = max(int(np.searchsorted(poses.t_s, t, side="right")) - 1, 0)
            rows.append(ValveEventRow(t, int(poses.frame[k]), int(intervals.nozzle[m]),
                                      int(intervals.plant_id[m]), action))
    rows.sort(key=lambda r: (r.t_s, r.action == "open", r.nozzle))
    return rows


def _intervals(rows: list[tuple[int, float, float, int]]) -> ValveIntervals:
    if not rows:
        return ValveIntervals.empty()
    return ValveIntervals(np.array([r[0] for r in rows], np.int64), np.array([r[1] for r in rows], float),
                          np.array([r[2] for r in rows], float), np.array([r[3] for r in rows], np.int64))
