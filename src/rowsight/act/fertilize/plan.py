"""Planning one stop: which plants, in which order, along which nozzle paths and joint trajectories.

:func:`plan_fertilize` takes the stop's plants (:class:`FertilizeTarget`, arm-frame geometry plus the field
position and the NDVI decision) and returns a :class:`FertilizePlan`:

1. plants that do not need fertilizer (``"not needed"``) or that the ledger already holds at their field
   position (``"already fertilized"``, the *is_treated* callable) are excluded;
2. each remaining plant's circle (:func:`rowsight.act.fertilize.nozzle.circle_path`) is checked for clearance
   (``"leaves in the way"``) and solved by IK at every pose, each seeded from the previous one
   (``"out of reach"``, ``"joint limit"``, ``"no IK solution"``); a circle faster than a joint allows is
   slowed (a lower flow; ``"arm too slow"`` below the nozzle's minimum flow);
3. the order: ``"paper"`` — the plant nearest the arm base's axis first (paper 001, section 3.5);
   ``"optimised"`` — a short open tour from home through the circles' starts and back
   (:mod:`rowsight.act.tour`, metres of nozzle travel);
4. the transit legs (:func:`transit`): up to the travel height, across, down to the circle's start, in joint
   space, every sample checked by FK against every plant's canopy; a plant whose leg fails is excluded
   with the leg's reason;
5. the schedule on the plan's clock (seconds from the stop's start): arrival at each circle, the valve's
   open and close command times (latency early), the return home.

Every excluded plant has one of :data:`EXCLUSION_CODES` and a one-line detail.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.act.fertilize.arm import ArmModel
from rowsight.act.fertilize.config import ORDERS, FertilizeConfig
from rowsight.act.fertilize.nozzle import Canopy, NozzlePath, circle_path, valve_commands
from rowsight.act.tour import optimised_order
from rowsight.core.errors import InputError

EXCLUSION_CODES: tuple[str, ...] = ("not needed", "out of reach", "joint limit", "no IK solution",
                                    "leaves in the way", "already fertilized", "arm too slow")
DOWN = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class FertilizeTarget:
    """One plant of a stop.

    Attributes:
        plant_id: Unique within the ledger run (all its stops).
        class_id: Class index (``detect.characterize.CLASS_NAMES``).
        xyz_arm_m: Plant centre on the soil, arm frame (metres).
        radius_m: Canopy radius (metres, > 0).
        height_m: Canopy top above the soil (metres).
        xy_field_m: Plant centre in the field frame (metres): the ledger's identity across stops and runs.
        ndvi: Mean canopy NDVI (NaN: unknown).
        needs: Whether the need rule asks for fertilizer.
    """

    plant_id: int
    class_id: int
    xyz_arm_m: tuple[float, float, float]
    radius_m: float
    height_m: float
    xy_field_m: tuple[float, float]
    ndvi: float
    needs: bool

    def __post_init__(self) -> None:
        vals = (*self.xyz_arm_m, *self.xy_field_m, self.radius_m, self.height_m)
        if not all(math.isfinite(float(v)) for v in vals) or self.radius_m <= 0 or self.height_m < 0:
            raise InputError(f"plant {self.plant_id}", "finite positions, radius > 0 and height >= 0",
                             f"xyz {self.xyz_arm_m}, R {self.radius_m}, h {self.height_m}")

    @property
    def canopy(self) -> Canopy:
        return Canopy(tuple(float(v) for v in self.xyz_arm_m), float(self.radius_m),  # type: ignore[arg-type]
                      float(self.height_m))

    def to_dict(self) -> dict[str, Any]:
        return {"plant_id": self.plant_id, "class_id": self.class_id, "xyz_arm_m": list(self.xyz_arm_m),
                "radius_m": self.radius_m, "height_m": self.height_m, "xy_field_m": list(self.xy_field_m),
                "ndvi": None if not math.isfinite(self.ndvi) else self.ndvi, "needs": self.needs}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> FertilizeTarget:
        return FertilizeTarget(int(d["plant_id"]), int(d["class_id"]), tuple(d["xyz_arm_m"]),  # type: ignore[arg-type]
                               float(d["radius_m"]), float(d["height_m"]), tuple(d["xy_field_m"]),  # type: ignore[arg-type]
                               math.nan if d["ndvi"] is None else float(d["ndvi"]), bool(d["needs"]))


@dataclass(frozen=True)
class Exclusion:
    """A plant left out: ``code`` one of :data:`EXCLUSION_CODES`, ``detail`` one line."""

    plant_id: int
    code: str
    detail: str


@dataclass(frozen=True)
class Leg:
    """A timed joint trajectory: ``t_s (L,)`` from its start, ``q_rad (L, J)``; *reason* when it failed."""

    t_s: NDArray[np.float64]
    q_rad: NDArray[np.float64]
    clearance_m: float
    reason: str = ""

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1]) if len(self.t_s) else 0.0


@dataclass(frozen=True)
class PlannedPlant:
    """A plant the stop fertilizes: its circle, the circle's joint poses and its schedule.

    Attributes:
        target: The plant.
        path: The nozzle's circle.
        q_rad: ``(K, J)`` joint angles of every pose of the circle.
        arrive_s: Arrival at the circle's start on the plan's clock (seconds).
        open_cmd_s, close_cmd_s: Valve command times on the plan's clock (latency early).
        ik_s: Wall seconds the circle's IK took (for the report).
    """

    target: FertilizeTarget
    path: NozzlePath
    q_rad: NDArray[np.float64]
    arrive_s: float = 0.0
    open_cmd_s: float = 0.0
    close_cmd_s: float = 0.0
    ik_s: float = 0.0


@dataclass(frozen=True)
class FertilizePlan:
    """One stop's plan (module docs). ``plants`` are in the fertilizing order; ``canopies`` are every plant's
    of the stop (excluded ones too: their leaves are obstacles), ``travel_z_m`` the transit height."""

    stop: int
    strategy: str
    plants: tuple[PlannedPlant, ...]
    excluded: tuple[Exclusion, ...]
    home_q_rad: NDArray[np.float64]
    total_time_s: float = 0.0
    travel_m: float = 0.0
    problems: tuple[str, ...] = field(default=())
    canopies: tuple[Canopy, ...] = field(default=())
    travel_z_m: float = 0.0

    @property
    def order(self) -> tuple[int, ...]:
        return tuple(p.target.plant_id for p in self.plants)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (the cycle's checkpoint holds it)."""
        def path(p: NozzlePath) -> dict[str, Any]:
            return {"tip_xyz_m": p.tip_xyz_m.tolist(), "direction": p.direction.tolist(),
                    "aim_xyz_m": p.aim_xyz_m.tolist(), "t_s": p.t_s.tolist(), "duration_s": p.duration_s,
                    "dose_ml": p.dose_ml, "flow_ml_per_s": p.flow_ml_per_s, "speed_mps": p.speed_mps,
                    "circle_radius_m": p.circle_radius_m, "circle_z_m": p.circle_z_m,
                    "clearance_m": p.clearance_m, "jet_clearance_m": p.jet_clearance_m, "reason": p.reason}
        return {"stop": self.stop, "strategy": self.strategy, "home_q_rad": self.home_q_rad.tolist(),
                "total_time_s": self.total_time_s, "travel_m": self.travel_m, "problems": list(self.problems),
                "canopies": [[*c.centre_xyz_m, c.radius_m, c.height_m] for c in self.canopies],
                "travel_z_m": self.travel_z_m,
                "plants": [{"target": p.target.to_dict(), "path": path(p.path), "q_rad": p.q_rad.tolist(),
                            "arrive_s": p.arrive_s, "open_cmd_s": p.open_cmd_s, "close_cmd_s": p.close_cmd_s,
                            "ik_s": p.ik_s} for p in self.plants],
                "excluded": [{"plant_id": e.plant_id, "code": e.code, "detail": e.detail} for e in self.excluded]}

    @staticmethod
    def from_dict(d: dict[str, Any], source: str | None = None) -> FertilizePlan:
        """The plan of :meth:`to_dict`.

        Raises:
            InputError: A malformed plan (names *source*).
        """
        try:
            plants = []
            for p in d["plants"]:
                q = p["path"]
                path = NozzlePath(np.array(q["tip_xyz_m"]), np.array(q["direction"]), np.array(q["aim_xyz_m"]),
                                  np.array(q["t_s"]), float(q["duration_s"]), float(q["dose_ml"]),
                                  float(q["flow_ml_per_s"]), float(q["speed_mps"]), float(q["circle_radius_m"]),
                                  float(q["circle_z_m"]), float(q["clearance_m"]), float(q["jet_clearance_m"]),
                                  str(q["reason"]))
                plants.append(PlannedPlant(FertilizeTarget.from_dict(p["target"]), path, np.array(p["q_rad"]),
                                           float(p["arrive_s"]), float(p["open_cmd_s"]), float(p["close_cmd_s"]),
                                           float(p["ik_s"])))
            excluded = tuple(Exclusion(int(e["plant_id"]), str(e["code"]), str(e["detail"])) for e in d["excluded"])
            return FertilizePlan(int(d["stop"]), str(d["strategy"]), tuple(plants), excluded,
                                 np.array(d["home_q_rad"], dtype=np.float64), float(d["total_time_s"]),
                                 float(d["travel_m"]), tuple(d["problems"]),
                                 tuple(Canopy((float(c[0]), float(c[1]), float(c[2])), float(c[3]), float(c[4]))
                                       for c in d["canopies"]), float(d["travel_z_m"]))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            got = f"{type(exc).__name__}: {exc}"
            raise InputError(source, "a fertilize plan (FertilizePlan.to_dict)", got) from None


def exclusion_code(ik_reason: str) -> str:
    """The :data:`EXCLUSION_CODES` entry of an IK or path reason."""
    for prefix, code in (("out of reach", "out of reach"), ("joint", "joint limit"), ("leaves", "leaves in the way"),
                         ("arm too slow", "arm too slow")):
        if ik_reason.startswith(prefix):
            return code
    return "no IK solution"


def solve_circle(arm: ArmModel, path: NozzlePath, seed: NDArray[np.float64]) -> tuple[NDArray[np.float64], str]:
    """``(K, J)`` IK of every pose of *path*, each seeded from the previous; ``""`` or the first failure."""
    qs = np.zeros((len(path.t_s), arm.n_joints))
    q = seed
    for k in range(len(path.t_s)):
        res = arm.ik(path.tip_xyz_m[k], path.direction[k], q)
        if not res.ok:
            return qs[:k], f"{res.reason} (pose {k} of the circle)"
        qs[k] = q = res.q_rad
    return qs, ""


def _segment_time(arm: ArmModel, qa: NDArray[np.float64], qb: NDArray[np.float64], pa: NDArray[np.float64],
                  pb: NDArray[np.float64]) -> float:
    return max(float(np.linalg.norm(pb - pa)) / arm.max_nozzle_speed_mps,
               float(np.abs(qb - qa).max()) / arm.max_joint_speed_rad_s, 1e-3)


def transit(arm: ArmModel, q_from: NDArray[np.float64], q_to: NDArray[np.float64], travel_z_m: float,
            canopies: Sequence[Canopy], config: FertilizeConfig) -> Leg:
    """The leg from pose *q_from* to pose *q_to*: up to *travel_z_m*, across, down (module docs).

    Waypoints are solved by IK (nozzle pointing down), joined in joint space; every sample's tip and nozzle
    body are checked by FK against every canopy (``clearance_m``).
    """
    p_from, p_to = arm.fk(q_from).t_m, arm.fk(q_to).t_m
    ways = [q_from]
    for xy, seed in ((p_from[:2], q_from), (p_to[:2], q_to)):
        if (p_from[2] if seed is q_from else p_to[2]) >= travel_z_m:
            continue
        res = arm.ik(np.array([xy[0], xy[1], travel_z_m]), DOWN, seed)
        if not res.ok:
            return Leg(np.zeros(0), np.zeros((0, arm.n_joints)), -math.inf, f"{res.reason} (transit)")
        ways.append(res.q_rad)
    ways.append(q_to)
    ts, qs = [0.0], [q_from]
    clear = math.inf
    for qa, qb in itertools.pairwise(ways):
        n = config.transit_samples
        seg = [qa + (qb - qa) * s for s in np.linspace(0.0, 1.0, n + 1)[1:]]
        poses = [arm.fk(q) for q in seg]
        tips = np.array([T.t_m for T in poses])
        bodies = tips - config.tool_body_m * np.array([T.R[:, 2] for T in poses])
        for c in canopies:
            clear = min(clear, float(c.distance(tips).min()), float(c.segment_distance(tips, bodies, 4).min()))
        prev_tip = arm.fk(qa).t_m
        for q, tip in zip(seg, tips, strict=True):
            ts.append(ts[-1] + _segment_time(arm, qs[-1], q, prev_tip, tip))
            qs.append(q)
            prev_tip = tip
    reason = "" if clear >= config.clearance_m - 1e-9 else (
        f"leaves in the way of the transit: clearance {clear * 1000:.0f} mm < {config.clearance_m * 1000:.0f} mm")
    return Leg(np.array(ts), np.array(qs), clear, reason)


def travel_height(targets: Sequence[FertilizeTarget], config: FertilizeConfig) -> float:
    """Arm-frame z of the transit moves: above every canopy top by the vertical and travel clearances."""
    if not targets:
        return 0.0
    top = max(t.xyz_arm_m[2] + t.height_m for t in targets)
    return float(top + config.vertical_clearance_m + config.travel_clearance_m)


def _order(cands: list[PlannedPlant], strategy: str, home_tip: NDArray[np.float64]) -> list[PlannedPlant]:
    if strategy == "paper":
        return sorted(cands, key=lambda p: (math.hypot(p.target.xyz_arm_m[0], p.target.xyz_arm_m[1]),
                                            p.target.plant_id))
    starts = np.array([p.path.tip_xyz_m[0] for p in cands]).reshape(-1, 3)
    pair = np.linalg.norm(starts[:, None, :] - starts[None, :, :], axis=2)
    home = np.linalg.norm(starts - home_tip, axis=1)
    return [cands[i] for i in optimised_order(home, pair, home)]


def _circle(arm: ArmModel, t: FertilizeTarget, config: FertilizeConfig, seed: NDArray[np.float64]
            ) -> PlannedPlant | Exclusion:
    import time

    path = circle_path(t.canopy, config, arm.max_nozzle_speed_mps)
    if path.reason:
        return Exclusion(t.plant_id, exclusion_code(path.reason), path.reason)
    t0 = time.perf_counter()
    qs, why = solve_circle(arm, path, seed)
    ik_s = time.perf_counter() - t0
    if why:
        return Exclusion(t.plant_id, exclusion_code(why), why)
    dt = np.diff(path.t_s)
    need = float((np.abs(np.diff(qs, axis=0)).max(axis=1) / dt).max()) if len(dt) else 0.0
    if need > arm.max_joint_speed_rad_s:
        path = path.retimed(path.duration_s * need / arm.max_joint_speed_rad_s * 1.001, config.min_flow_ml_per_s)
        if path.reason:
            return Exclusion(t.plant_id, exclusion_code(path.reason), path.reason)
    return PlannedPlant(t, path, qs, ik_s=ik_s)


def plan_fertilize(targets: Sequence[FertilizeTarget], arm: ArmModel, config: FertilizeConfig | None = None, *,
                   stop: int = 0, is_treated: Callable[[FertilizeTarget], bool] | None = None,
                   home_q_rad: NDArray[np.float64] | None = None) -> FertilizePlan:
    """Plan one stop (module docs).

    Args:
        targets: The stop's plants (arm-frame geometry of this stop; ids unique within the run).
        arm: The arm.
        config: The configuration (``None``: the defaults).
        stop: The stop's index in the run.
        is_treated: ``is_treated(target) → bool``: the ledger already holds it (``FertilizeCycle.is_treated``).
        home_q_rad: The arm's home pose (``None``: :attr:`ArmModel.home_q_rad`); every stop starts and ends there.
    """
    cfg = config if config is not None else FertilizeConfig()
    if cfg.order not in ORDERS:
        raise InputError(None, f"an order, one of {', '.join(ORDERS)}", repr(cfg.order))
    home = arm.home_q_rad if home_q_rad is None else np.asarray(home_q_rad, dtype=np.float64)
    excluded: list[Exclusion] = []
    cands: list[PlannedPlant] = []
    for t in targets:
        if not t.needs:
            excluded.append(Exclusion(t.plant_id, "not needed", f"NDVI {t.ndvi:.3f}: no fertilizer needed"))
        elif is_treated is not None and is_treated(t):
            excluded.append(Exclusion(t.plant_id, "already fertilized", "the ledger holds a plant treated here"))
        else:
            out = _circle(arm, t, cfg, home)
            (excluded if isinstance(out, Exclusion) else cands).append(out)  # type: ignore[arg-type]
    canopies = [t.canopy for t in targets]
    z_travel = travel_height(targets, cfg)
    clock, q, travel, plants = 0.0, home, 0.0, []
    for p in _order(cands, cfg.order, arm.fk(home).t_m):
        leg = transit(arm, q, p.q_rad[0], z_travel, canopies, cfg)
        if leg.reason:
            excluded.append(Exclusion(p.target.plant_id, exclusion_code(leg.reason), leg.reason))
            continue
        travel += _leg_length(arm, leg)
        arrive = clock + leg.duration_s
        o, c = valve_commands(arrive, p.path.duration_s, cfg.valve_latency_s)
        plants.append(PlannedPlant(p.target, p.path, p.q_rad, arrive, o, c, p.ik_s))
        clock, q = arrive + p.path.duration_s, p.q_rad[-1]
    back = transit(arm, q, home, z_travel, canopies, cfg)
    problems = (f"return home: {back.reason}",) if back.reason else ()
    return FertilizePlan(stop, cfg.order, tuple(plants), tuple(excluded), home, clock + back.duration_s,
                         travel + _leg_length(arm, back), problems, tuple(canopies), z_travel)


def _leg_length(arm: ArmModel, leg: Leg) -> float:
    if len(leg.q_rad) < 2:
        return 0.0
    tips = np.array([arm.fk(q).t_m for q in leg.q_rad])
    return float(np.linalg.norm(np.diff(tips, axis=0), axis=1).sum())
