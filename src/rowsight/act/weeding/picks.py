"""Pick points, reachability and crop keep-out volumes (paper 002, section 2.6), as geometry.

**Pick point.** For weed *i* of :class:`~rowsight.core.plants.Plants`: ``x, y`` = its centre of mass on the
soil, ``z`` = the mean of the plant's height and the soil's height around it, i.e. ``soil_z + height / 2``
(the paper averages the depth inside a circle around the centre and the soil outside the mask).

**Keep-out volumes.** Every crop gets an axis-aligned box: its ground square ``xy ± max_diameter / 2`` (a
square holds the fitted ellipse whatever its orientation), grown by ``keep_out_margin_m`` on every side, from
below the z travel up to the crop's top (``top_z_m``, or ``soil_z + height``, or ``unknown_crop_height_m``
without depth) plus the margin — the paper's "bounding box × maximum height".

**The tool.** The gripper hangs below the gantry's z carriage: everything of it is *above* the tool tip
and within ``gripper_radius_m`` of the tool axis. A tool-tip segment therefore keeps the whole gripper out of
a box exactly when the segment stays out of the box grown by ``gripper_radius_m`` in x and y (a square grown
by a square holds the disc-grown one: conservative) and extended upwards — the upward extension changes
nothing for any segment, level, vertical or slanted, because the box already reaches from below the z travel
to its top (the column above a tip outside the box can only meet the box if the tip is under its top inside
its footprint, i.e. in the box). :func:`segment_hits_box` is the slab test used for every segment of every
planned path (:mod:`rowsight.act.weeding.path`); the tests sample the executed trajectories against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.act.weeding.config import GantryConfig
from rowsight.core.plants import Plants

#: Travel passes this far above the tallest keep-out at least (metres).
TRAVEL_CLEARANCE_M = 0.01

#: Exclusion codes, in the order they are tested.
EXCLUSION_CODES: tuple[str, ...] = (
    "no_depth", "outside_workspace", "too_low", "z_unreachable", "under_canopy", "keep_out", "travel_blocked",
)


@dataclass(frozen=True)
class KeepOut:
    """The volume one crop forbids, an axis-aligned box in the gantry frame.

    Attributes:
        plant_id: The crop's plant id.
        lo, hi: ``(3,)`` lower and upper corners, metres (``lo[2]`` is below the whole z travel).
    """

    plant_id: int
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def grown(self, r_m: float) -> KeepOut:
        """This box grown by *r_m* in x and y (the tool's radius)."""
        return KeepOut(self.plant_id, (self.lo[0] - r_m, self.lo[1] - r_m, self.lo[2]),
                       (self.hi[0] + r_m, self.hi[1] + r_m, self.hi[2]))

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """``(K,)`` whether each ``(K, 3)`` point is inside the box (boundary included)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return np.all((p >= np.asarray(self.lo)) & (p <= np.asarray(self.hi)), axis=1)

    def xy_distance(self, x: float, y: float) -> float:
        """Ground distance from ``(x, y)`` to the box's footprint (0 inside), metres."""
        dx = max(self.lo[0] - x, 0.0, x - self.hi[0])
        dy = max(self.lo[1] - y, 0.0, y - self.hi[1])
        return math.hypot(dx, dy)

    def to_dict(self) -> dict[str, Any]:
        return {"plant_id": self.plant_id, "lo": list(self.lo), "hi": list(self.hi)}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> KeepOut:
        lo, hi = d["lo"], d["hi"]
        return KeepOut(int(d["plant_id"]), (float(lo[0]), float(lo[1]), float(lo[2])),
                       (float(hi[0]), float(hi[1]), float(hi[2])))


@dataclass(frozen=True)
class PickTarget:
    """One reachable weed and where the jaws close on it.

    Attributes:
        plant_id: The weed's plant id (the ledger's plant id).
        row: Its row in the planned :class:`Plants`.
        xyz_m: ``(3,)`` pick point, gantry frame, metres.
        radius_m: Half its major diameter, metres.
        height_m: Its height above the soil, metres.
    """

    plant_id: int
    row: int
    xyz_m: tuple[float, float, float]
    radius_m: float
    height_m: float

    def to_dict(self) -> dict[str, Any]:
        return {"plant_id": self.plant_id, "row": self.row, "xyz_m": list(self.xyz_m), "radius_m": self.radius_m,
                "height_m": self.height_m}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> PickTarget:
        x, y, z = (float(v) for v in d["xyz_m"])
        return PickTarget(int(d["plant_id"]), int(d["row"]), (x, y, z), float(d["radius_m"]), float(d["height_m"]))


@dataclass(frozen=True)
class Exclusion:
    """A weed that is not picked, and why.

    Attributes:
        plant_id: The weed's plant id.
        code: One of :data:`EXCLUSION_CODES`.
        reason: One line for people (``"keep-out of crop 7"``).
    """

    plant_id: int
    code: str
    reason: str

    def to_dict(self) -> dict[str, Any]:
        return {"plant_id": self.plant_id, "code": self.code, "reason": self.reason}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> Exclusion:
        return Exclusion(int(d["plant_id"]), str(d["code"]), str(d["reason"]))


def pick_points(plants: Plants, min_above_soil_m: float = 0.0) -> NDArray[np.float64]:
    """``(N, 3)`` pick points of every plant: ``(x, y, soil_z + max(height / 2, min_above_soil_m))``.

    Paper 002 grasps half-way between the soil and the plant's height; a low plant is grasped no lower than
    *min_above_soil_m* above the soil (the jaw pads need stem to close on and must not dig into the soil).
    NaN z without depth.
    """
    xyz = np.array(plants.xyz_m, dtype=np.float64)
    xyz[:, 2] = plants.soil_z_m + np.maximum(0.5 * plants.height_m, min_above_soil_m)
    return xyz


def keep_outs(plants: Plants, config: GantryConfig) -> tuple[KeepOut, ...]:
    """One :class:`KeepOut` per crop of *plants* (see the module docs)."""
    m = config.keep_out_margin_m
    floor = config.z_min_m - 1.0
    out = []
    for i in np.flatnonzero(plants.is_crop):
        x, y = float(plants.xyz_m[i, 0]), float(plants.xyz_m[i, 1])
        r = 0.5 * float(plants.max_diameter_m[i]) if np.isfinite(plants.max_diameter_m[i]) else 0.0
        top = float(plants.top_z_m[i])
        if not math.isfinite(top):
            soil, h = float(plants.soil_z_m[i]), float(plants.height_m[i])
            soil = soil if math.isfinite(soil) else 0.0
            top = soil + (h if math.isfinite(h) else config.unknown_crop_height_m)
        out.append(KeepOut(int(plants.ids[i]), (x - r - m, y - r - m, floor), (x + r + m, y + r + m, top + m)))
    return tuple(out)


def travel_height(config: GantryConfig, boxes: tuple[KeepOut, ...]) -> float:
    """Height over every keep-out: the safe height, raised over the tallest keep-out (may exceed z_max_m). The
    cycle lifts a tool found lower to it; the legs fly per segment (:func:`~.path.segment_floor`)."""
    tallest = max((b.hi[2] for b in boxes), default=-math.inf)
    return max(config.safe_z_m, tallest + TRAVEL_CLEARANCE_M)


def segment_hits_box(a: ArrayLike, b: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> bool:
    """Whether the segment *a*→*b* (``(3,)`` each) meets the closed box [*lo*, *hi*] (slab test)."""
    p, q = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    lo_, hi_ = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    d = q - p
    t0, t1 = 0.0, 1.0
    for k in range(3):
        if abs(d[k]) < 1e-15:
            if p[k] < lo_[k] or p[k] > hi_[k]:
                return False
            continue
        ta, tb = (lo_[k] - p[k]) / d[k], (hi_[k] - p[k]) / d[k]
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return False
    return True


def first_conflict(a: ArrayLike, b: ArrayLike, boxes: tuple[KeepOut, ...], tool_radius_m: float) -> KeepOut | None:
    """The first keep-out the tool meets moving its tip from *a* to *b*, or ``None``."""
    for box in boxes:
        g = box.grown(tool_radius_m)
        if segment_hits_box(a, b, g.lo, g.hi):
            return box
    return None


def path_conflicts(points: ArrayLike, boxes: tuple[KeepOut, ...], tool_radius_m: float) -> list[tuple[int, int]]:
    """``(segment index, crop plant id)`` for every segment of the ``(K, 3)`` polyline that meets a keep-out."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = []
    for k in range(len(p) - 1):
        for box in boxes:
            g = box.grown(tool_radius_m)
            if segment_hits_box(p[k], p[k + 1], g.lo, g.hi):
                out.append((k, box.plant_id))
    return out


def check_target(xyz: tuple[float, float, float], travel_z: float, config: GantryConfig,
                 boxes: tuple[KeepOut, ...]) -> Exclusion | None:
    """Why a pick at *xyz* is refused, or ``None`` when it is fine.

    Tests the z travel, the pick point against every crop's keep-out footprint (a base under a canopy),
    and the tool's descent from *travel_z* to the pick point against every keep-out (the jaws' radius included).
    A weed whose leaves only spread towards a crop is picked when its base and the descent are clear: the
    jaws close on the base and pull straight up. The plant id of the result is -1 (the caller's to fill in).
    """
    x, y, z = xyz
    if not config.z_min_m <= z <= config.z_max_m:
        return Exclusion(-1, "z_unreachable", f"pick z {z:.3f} m outside the z travel "
                         f"[{config.z_min_m:g}, {config.z_max_m:g}] m")
    for box in boxes:  # the weed's base under a crop's canopy: its leaves may reach over or under the crop's
        if box.xy_distance(x, y) <= 0.0:
            return Exclusion(-1, "under_canopy", f"under the canopy of crop {box.plant_id}")
    hit = first_conflict((x, y, travel_z), (x, y, z), boxes, config.gripper_radius_m)
    if hit is not None:
        return Exclusion(-1, "keep_out", f"keep-out of crop {hit.plant_id}")
    return None


def select_targets(plants: Plants, config: GantryConfig, boxes: tuple[KeepOut, ...],
                   travel_z: float) -> tuple[tuple[PickTarget, ...], tuple[Exclusion, ...]]:
    """The weeds of *plants* that can be picked, in detection order, and every other weed with its reason."""
    picks = pick_points(plants, config.min_grasp_above_soil_m)
    targets: list[PickTarget] = []
    excluded: list[Exclusion] = []
    tallest = max(boxes, key=lambda b: b.hi[2], default=None)
    for i in np.flatnonzero(~plants.is_crop):
        pid = int(plants.ids[i])
        x, y, z = (float(v) for v in picks[i])
        h, r = float(plants.height_m[i]), 0.5 * float(plants.max_diameter_m[i])
        r = r if math.isfinite(r) else 0.0
        # what the jaws can close on is the plant's top above the soil, not the paper's region mean
        top_h = float(plants.top_z_m[i]) - float(plants.soil_z_m[i])
        grip_h = max(h, top_h) if math.isfinite(top_h) else h
        if not (math.isfinite(h) and math.isfinite(float(plants.soil_z_m[i]))):
            excluded.append(Exclusion(pid, "no_depth", "no depth: plant or soil height unknown"))
        elif not config.in_workspace(x, y):
            excluded.append(Exclusion(pid, "outside_workspace", f"outside the workspace at ({x:.3f}, {y:.3f}) m"))
        elif grip_h < config.min_plant_height_m:
            excluded.append(Exclusion(pid, "too_low", f"below the minimum height: {grip_h * 1000:.0f} mm < "
                                      f"{config.min_plant_height_m * 1000:.0f} mm"))
        elif travel_z > config.z_max_m and tallest is not None:
            excluded.append(Exclusion(pid, "travel_blocked", f"crop {tallest.plant_id} is too tall to pass over "
                                      f"({tallest.hi[2]:.3f} m with margin > z travel {config.z_max_m:g} m)"))
        else:
            bad = check_target((x, y, z), travel_z, config, boxes)
            if bad is not None:
                excluded.append(Exclusion(pid, bad.code, bad.reason))
            else:
                targets.append(PickTarget(pid, int(i), (x, y, z), r, h))
    return tuple(targets), tuple(excluded)
