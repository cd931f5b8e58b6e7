"""``plan_picks``: reachable weeds, keep-outs, stop heights, legs (:mod:`.path`), the tour and its estimated
time, every path segment checked.

The plan is what the cycle executes and what its ledger checkpoint stores (:meth:`PickPlan.to_dict`), so a
resumed run carries on with the same targets in the same order even when the world was seen again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.act.weeding.config import GantryConfig
from rowsight.act.weeding.motion import MotionModel
from rowsight.act.weeding.path import (
    Leg,
    LegPlanner,
    approach_height,
    approach_to,
    bin_height,
    direct_bound,
    leg_seconds,
    lift_from,
    lift_height,
)
from rowsight.act.weeding.picks import (
    Exclusion,
    KeepOut,
    PickTarget,
    keep_outs,
    path_conflicts,
    select_targets,
    travel_height,
)
from rowsight.act.weeding.tour import STRATEGIES, TravelCosts, make_tour
from rowsight.core.errors import InputError
from rowsight.core.plants import Plants

#: Version of :meth:`PickPlan.to_dict` (1: every level move at ``travel_z_m``; still read).
PLAN_VERSION = 2


@dataclass(frozen=True)
class PickPlan:
    """The targets of one patch in pick order, with their bins, exclusions, stop heights and time estimate.

    Attributes:
        targets: Reachable weeds in pick order.
        bins: Bin index (into ``GantryConfig.bins_xy_m``) after each target.
        excluded: Every weed not picked, with its reason (detection order).
        keep_outs: One volume per crop.
        travel_z_m: Height above every keep-out (tallest + clearance, at least ``safe_z_m``): where the cycle
            lifts a tool found lower (start, resume), straight up; the legs fly per segment (:mod:`.path`).
        carry_z_m: ``travel_z_m`` plus the carry margin (a weed held after a stop is carried there).
        strategy: Tour strategy (:data:`rowsight.act.weeding.tour.STRATEGIES`).
        travel_s: Estimated seconds of the legs between stops (start → approach, lift → bin, bin → approach,
            bin → home): the order-dependent part.
        fixed_s: Estimated seconds of everything else (start lift, captures, descents, grasps, lifts,
            releases, drop verticals).
        path_problems: Segments of the planned path that meet a keep-out and belong to no target (a bin or the
            home legs); a plan with problems must not run.
        approach_z_m: Capture height of each target along the tour (:func:`~.path.approach_to`; for people and
            tests: the machine chooses its legs from where the tool is, the same ones unless the wrist moved a
            target); empty in a version-1 plan.
        lift_z_m: Lift height of each target along the tour (:func:`~.path.lift_from`); empty in a version-1
            plan.
        bin_z_m: Tool height over each bin (:func:`~.path.bin_height`); empty in a version-1 plan
            (``carry_z_m``).
    """

    targets: tuple[PickTarget, ...]
    bins: tuple[int, ...]
    excluded: tuple[Exclusion, ...]
    keep_outs: tuple[KeepOut, ...]
    travel_z_m: float
    carry_z_m: float
    strategy: str
    travel_s: float = 0.0
    fixed_s: float = 0.0
    path_problems: tuple[str, ...] = ()
    approach_z_m: tuple[float, ...] = ()
    lift_z_m: tuple[float, ...] = ()
    bin_z_m: tuple[float, ...] = ()

    @property
    def estimated_s(self) -> float:
        """Estimated seconds of the whole patch (start at home, end at home)."""
        return self.travel_s + self.fixed_s

    @property
    def weeds_per_min(self) -> float:
        """Estimated picks per minute (0 without targets)."""
        return 60.0 * len(self.targets) / self.estimated_s if self.targets and self.estimated_s > 0 else 0.0

    def heights(self, k: int) -> tuple[float, float]:
        """``(approach z, lift z)`` of target *k* (the global heights for a version-1 plan)."""
        if len(self.approach_z_m) == len(self.targets) and len(self.lift_z_m) == len(self.targets):
            return float(self.approach_z_m[k]), float(self.lift_z_m[k])
        return float(self.travel_z_m), float(self.carry_z_m)

    def drop_height(self, b: int) -> float:
        """Tool height over bin *b*."""
        return float(self.bin_z_m[b]) if 0 <= b < len(self.bin_z_m) else float(self.carry_z_m)

    def to_dict(self) -> dict[str, Any]:
        return {"version": PLAN_VERSION, "targets": [t.to_dict() for t in self.targets], "bins": list(self.bins),
                "excluded": [e.to_dict() for e in self.excluded], "keep_outs": [k.to_dict() for k in self.keep_outs],
                "travel_z_m": self.travel_z_m, "carry_z_m": self.carry_z_m, "strategy": self.strategy,
                "travel_s": self.travel_s, "fixed_s": self.fixed_s, "path_problems": list(self.path_problems),
                "approach_z_m": list(self.approach_z_m), "lift_z_m": list(self.lift_z_m), "bin_z_m": list(self.bin_z_m)}

    @staticmethod
    def from_dict(d: dict[str, Any], source: str = "checkpoint") -> PickPlan:
        """Read :meth:`to_dict`'s output (this version or version 1).

        Raises:
            InputError: Another version or a damaged plan (one line).
        """
        if not isinstance(d, dict) or d.get("version") not in (1, PLAN_VERSION):
            got = d.get("version") if isinstance(d, dict) else type(d).__name__
            raise InputError(source, f"a weeding plan of version 1 or {PLAN_VERSION}", repr(got))
        try:
            return PickPlan(tuple(PickTarget.from_dict(t) for t in d["targets"]), tuple(int(b) for b in d["bins"]),
                            tuple(Exclusion.from_dict(e) for e in d["excluded"]),
                            tuple(KeepOut.from_dict(k) for k in d["keep_outs"]), float(d["travel_z_m"]),
                            float(d["carry_z_m"]), str(d["strategy"]), float(d["travel_s"]), float(d["fixed_s"]),
                            tuple(str(p) for p in d["path_problems"]),
                            tuple(float(z) for z in d.get("approach_z_m", ())),
                            tuple(float(z) for z in d.get("lift_z_m", ())),
                            tuple(float(z) for z in d.get("bin_z_m", ())))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise InputError(source, "a complete weeding plan", f"{type(exc).__name__}: {exc}") from None


def carry_height(config: GantryConfig, travel_z: float) -> float:
    """Height above every keep-out with a weed held: the travel height plus ``carry_margin_m``, at most ``z_max_m``."""
    return max(travel_z, min(travel_z + config.carry_margin_m, config.z_max_m))


def start_height(start: NDArray[np.float64], travel_z: float) -> NDArray[np.float64]:
    """Where the first leg starts: *start*, lifted straight up to *travel_z* when lower."""
    return np.array([start[0], start[1], max(float(start[2]), travel_z)])


def safe_leg(legs: LegPlanner, start: ArrayLike, end: ArrayLike, carry: bool, over_z: float) -> Leg:
    """The leg of *legs* (:func:`~.path.plan_leg`), or — when no candidate is clear — up to *over_z* (above
    every keep-out), over and down, unchecked (the plan's final path check reports it)."""
    leg = legs(start, end, carry)
    if leg is not None:
        return leg
    s, e = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    pts = np.array([s, (s[0], s[1], max(s[2], over_z)), (e[0], e[1], max(e[2], over_z)), e])
    return Leg(pts, legs.motion.path_duration(pts), "up-over-down")


def plan_waypoints(plan: PickPlan, config: GantryConfig, start_xyz: tuple[float, float, float] | None = None,
                   legs: LegPlanner | None = None) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The whole planned tool path and, per segment, the target index it serves (-1: start, drop verticals and
    home legs). Each consecutive pair of points is one rest-to-rest move; the legs are those the state
    machine flies (:func:`~.path.approach_to`, :func:`~.path.lift_from`)."""
    lp = legs if legs is not None else LegPlanner(plan.keep_outs, config, MotionModel(config))
    start = np.asarray(config.home_xyz_m if start_xyz is None else start_xyz, dtype=np.float64)
    dz = config.drop_z_m
    pts: list[NDArray[np.float64]] = [start]
    owner: list[int] = []

    def add(points: ArrayLike, who: int) -> None:
        for p in np.asarray(points, dtype=np.float64).reshape(-1, 3):
            if np.any(np.abs(p - pts[-1]) > 1e-12):
                pts.append(p)
                owner.append(who)

    add(start_height(start, plan.travel_z_m), -1)
    for k, (t, b) in enumerate(zip(plan.targets, plan.bins, strict=True)):
        bx, by = config.bins_xy_m[b]
        zb = plan.drop_height(b)
        app = approach_to(lp, pts[-1], t)
        if app is None:  # not for a plan of plan_picks: up over every keep-out (the path check reports it)
            add(safe_leg(lp, pts[-1], (t.xyz_m[0], t.xyz_m[1], plan.travel_z_m), False, plan.travel_z_m).points, k)
        else:
            add(app[0].points, k)
        add([t.xyz_m], k)
        lift = lift_from(lp, t, t.xyz_m, (bx, by, zb))
        if lift is None:
            add([(t.xyz_m[0], t.xyz_m[1], plan.carry_z_m), (bx, by, plan.carry_z_m), (bx, by, zb)], k)
        else:
            add(lift[0].points, k)
        if dz is not None and abs(dz - zb) > 1e-12:
            add([(bx, by, dz), (bx, by, zb)], -1)
    add(safe_leg(lp, pts[-1], config.home_xyz_m, False, plan.travel_z_m).points, -1)
    return np.vstack(pts), np.asarray(owner, dtype=np.int64)


def _fixed_seconds(bins: tuple[int, ...], config: GantryConfig, motion: MotionModel, start: NDArray[np.float64],
                   travel_z: float, bin_z: tuple[float, ...]) -> float:
    """Seconds of everything but the legs (descents and lifts are priced with their legs): the start lift,
    and per pick the capture, the grasp and the release (with the drop height's verticals)."""
    total = motion.duration(start, start_height(start, travel_z))
    dz = config.drop_z_m
    for b in bins:
        total += config.wrist_capture_s + config.gripper_close_s + config.gripper_open_s
        if dz is not None and abs(dz - bin_z[b]) > 1e-12:
            total += 2.0 * motion.duration((0.0, 0.0, bin_z[b]), (0.0, 0.0, dz))
    return float(total)


def travel_costs(targets: tuple[PickTarget, ...], config: GantryConfig, legs: LegPlanner,
                 start: NDArray[np.float64], bin_z: tuple[float, ...]) -> TravelCosts:
    """Seconds between the stops for :mod:`rowsight.act.weeding.tour` (``inf`` where no leg is clear):
    start → weed and bin → weed = the approach leg and the descent after the capture; weed → bin = the lift
    and the carrying leg; bin → home."""
    s0 = start_height(start, travel_height(config, legs.boxes))
    bins = [np.array([bx, by, z]) for (bx, by), z in zip(config.bins_xy_m, bin_z, strict=True)]
    home = np.asarray(config.home_xyz_m, dtype=np.float64)

    def sec(res: tuple[Leg, float, float] | None) -> float:
        return math.inf if res is None else res[2]

    n, m = len(targets), len(bins)
    return TravelCosts(np.array([sec(approach_to(legs, s0, t)) for t in targets]).reshape(n),
                       np.array([[sec(lift_from(legs, t, t.xyz_m, b)) for b in bins] for t in targets]).reshape(n, m),
                       np.array([[sec(approach_to(legs, b, t)) for t in targets] for b in bins]).reshape(m, n),
                       np.array([leg_seconds(legs(b, home)) for b in bins]).reshape(m))


#: Step of the search for each bin's height, metres.
BIN_Z_STEP_M = 0.02


def bin_heights(targets: tuple[PickTarget, ...], config: GantryConfig, legs: LegPlanner) -> tuple[float, ...]:
    """The tool's height over each bin: from the lowest carrying height that clears every leg into it
    (:func:`~.path.bin_height`) upwards in :data:`BIN_Z_STEP_M` steps while the estimated seconds of every
    weed's lift and carry into it plus its approach from it keep falling. A higher bin lets the carrying move
    start lower and climb while it travels (the z axis is the slow one); the release is at rest there."""
    lifts = [(t.xyz_m[0], t.xyz_m[1], lift_height(approach_height(t, config), config)) for t in targets]

    mot = legs.motion

    def cost(bx: float, by: float, z: float) -> float:
        """Seconds of every weed's straight lift-and-carry into the bin and straight approach from it (the
        free heights at their direct bounds, unchecked: a quick estimate; the tour prices the checked legs)."""
        total = 0.0
        b = (bx, by, z)
        for t, (x, y, zp) in zip(targets, (t.xyz_m for t in targets), strict=True):
            za0 = approach_height(t, config)
            za = max(za0, direct_bound(b, (x, y), legs.boxes, config, carry=False, vary_end=True))
            zl = max(lift_height(za0, config), direct_bound(b, (x, y), legs.boxes, config, carry=True,
                                                            vary_end=False))
            if not (za <= config.z_max_m and zl <= config.z_max_m):
                return math.inf
            total += mot.duration(b, (x, y, za)) + mot.duration((x, y, za), (x, y, zp))
            total += mot.duration((x, y, zp), (x, y, zl)) + mot.duration((x, y, zl), b)
        return total

    out = []
    for bx, by in config.bins_xy_m:
        z = bin_height(config, lifts, (bx, by), legs.boxes)
        best = cost(bx, by, z) if targets else 0.0
        while targets and z + BIN_Z_STEP_M <= config.z_max_m + 1e-12:
            c = cost(bx, by, z + BIN_Z_STEP_M)
            if not c < best - 1e-9:
                break
            z, best = z + BIN_Z_STEP_M, c
        out.append(float(z))
    return tuple(out)


def _planned_heights(plan: PickPlan, config: GantryConfig, legs: LegPlanner,
                     start: NDArray[np.float64]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The capture and lift height of each target along the tour (what the machine will choose)."""
    za: list[float] = []
    zl: list[float] = []
    here = start_height(start, plan.travel_z_m)
    for t, b in zip(plan.targets, plan.bins, strict=True):
        bx, by = config.bins_xy_m[b]
        app = approach_to(legs, here, t)
        lift = lift_from(legs, t, t.xyz_m, (bx, by, plan.drop_height(b)))
        za.append(app[1] if app is not None else plan.travel_z_m)
        zl.append(lift[1] if lift is not None else plan.carry_z_m)
        here = np.array([bx, by, plan.drop_height(b)])
    return tuple(za), tuple(zl)


def plan_picks(plants: Plants, config: GantryConfig | None = None, strategy: str = "optimised", *,
               motion: MotionModel | None = None, start_xyz: tuple[float, float, float] | None = None) -> PickPlan:
    """Plan one patch: pick points, reachability, keep-outs, stop heights, legs, order and bins, checked path,
    estimated time.

    Args:
        plants: The patch's plants in the gantry frame (crops give keep-outs; weeds are the candidates).
        config: The gantry (``None``: the defaults).
        strategy: ``"paper"``, ``"nearest"``, ``"optimised"`` or ``"exact"`` (:mod:`.tour`).
        motion: The motion model (built from *config* when omitted).
        start_xyz: Where the tool is when the patch starts (default: home).

    Raises:
        InputError: An unknown strategy, or plants in another frame than ``gantry``.

    Returns:
        The plan; every weed is either a target or an :class:`Exclusion` with its reason. A target with no
        clear leg to or from it is excluded (``travel_blocked``); one whose planned path segments meet a
        keep-out is excluded (``keep_out``) and the tour re-planned.
    """
    if strategy not in STRATEGIES:
        raise InputError(None, f"a tour strategy, one of {', '.join(STRATEGIES)}", repr(strategy))
    if plants.frame != "gantry":
        raise InputError(None, "plants in the 'gantry' frame", repr(plants.frame))
    cfg = config if config is not None else GantryConfig()
    mot = motion if motion is not None else MotionModel(cfg)
    start = np.asarray(cfg.home_xyz_m if start_xyz is None else start_xyz, dtype=np.float64)
    boxes = keep_outs(plants, cfg)
    travel_z = travel_height(cfg, boxes)
    carry_z = carry_height(cfg, travel_z)
    legs = LegPlanner(boxes, cfg, mot)
    targets, excluded = select_targets(plants, cfg, boxes, travel_z)
    extra: list[Exclusion] = []
    while True:
        bin_z = bin_heights(targets, cfg, legs)
        costs = travel_costs(targets, cfg, legs, start, bin_z)
        ok = np.isfinite(costs.start) & np.isfinite(costs.to_bin).all(axis=1) & np.isfinite(costs.from_bin).all(axis=0)
        blocked = [int(i) for i in np.flatnonzero(~ok)]
        if blocked:
            extra += [Exclusion(targets[i].plant_id, "travel_blocked", "no clear path to or from it") for i in blocked]
            targets = tuple(t for i, t in enumerate(targets) if i not in set(blocked))
            continue
        tour = make_tour(costs, strategy)
        ordered = tuple(targets[i] for i in tour.order)
        plan = PickPlan(ordered, tour.bins, excluded + tuple(extra), boxes, travel_z, carry_z, strategy,
                        tour.travel_s, _fixed_seconds(tour.bins, cfg, mot, start, travel_z, bin_z), bin_z_m=bin_z)
        za, zl = _planned_heights(plan, cfg, legs, start)
        plan = replace(plan, approach_z_m=za, lift_z_m=zl)
        pts, owner = plan_waypoints(plan, cfg, (float(start[0]), float(start[1]), float(start[2])), legs)
        hits = path_conflicts(pts, boxes, cfg.gripper_radius_m)
        bad = {int(owner[s]): crop for s, crop in hits if owner[s] >= 0}
        if not bad:
            problems = tuple(f"path segment {s} ({pts[s].round(3).tolist()} → {pts[s + 1].round(3).tolist()}) "
                             f"meets the keep-out of crop {crop}" for s, crop in hits)
            return replace(plan, path_problems=problems)
        extra += [Exclusion(ordered[k].plant_id, "keep_out", f"path meets the keep-out of crop {crop}")
                  for k, crop in sorted(bad.items())]
        drop = {ordered[k].plant_id for k in bad}
        targets = tuple(t for t in targets if t.plant_id not in drop)


def compare_strategies(plants: Plants, config: GantryConfig | None = None,
                       strategies: tuple[str, ...] = ("paper", "nearest", "optimised")) -> dict[str, PickPlan]:
    """The plan of each strategy for the same patch (same targets; compare ``estimated_s``)."""
    cfg = config if config is not None else GantryConfig()
    mot = MotionModel(cfg)
    return {s: plan_picks(plants, cfg, s, motion=mot) for s in strategies}
