"""The fertilizing arm: a serial arm from a DH table or a URDF file, its forward and inverse kinematics (ikpy).

**Frames.** ``arm``: the arm's base frame (x forward, y left, z up; origin on the base's yaw axis at its
mounting flange). ``nozzle``: the tool frame at the nozzle's tip, its z axis the spray direction.
:meth:`ArmModel.fk` returns ``T_arm_nozzle``.

**Descriptions.** A YAML file (format ``rowsight-arm``, version 1; the shipped
``rowsight/configs/arm_robolink5.yaml`` is the default, see :func:`default_arm`) lists the joints as classic
DH rows (``Rz(q + theta_offset) Tz(d) Tx(a) Rx(alpha)``) with limits in degrees, then the fixed tool
transforms to the nozzle tip, the nozzle's speed limit and the joints' speed limit. A URDF file is read by
:meth:`ArmModel.from_urdf` (every non-fixed joint is active; its limits are the URDF's).

**Inverse kinematics** (:meth:`ArmModel.ik`): the nozzle's position and pointing direction (5 constraints;
a 5-joint arm whose roll turns a bent nozzle meets them exactly). Checks, in order, each a reason of an
``ok=False`` :class:`IKResult`, never a silently accepted pose:

1. reach: the distance from the reach centre (the origin of the second joint's frame, on the first joint's
   axis for the shipped arm) to the target beyond :attr:`ArmModel.reach_m` (the sum of the link lengths
   after it) → ``"out of reach: 0.93 m > 0.80 m"``;
2. ikpy's bounded least squares from the seed, then from a few canned seeds facing the target; a solution
   within ``tol_m`` and ``tol_rad`` is accepted;
3. otherwise the same solve without the limits: when it converges with a joint past its limit →
   ``"joint 3 limit (elbow needs 151.2°, limit 140.0°)"`` (joints numbered from 1); else
   ``"no IK solution within 2 mm"``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import ikpy.chain
import ikpy.link
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.config import load_yaml
from rowsight.core.errors import InputError
from rowsight.core.transforms import Transform3D

ARM_FORMAT = "rowsight-arm"
ARM_VERSION = 1
DEFAULT_ARM_FILE = "arm_robolink5.yaml"
#: Position tolerance of an accepted IK solution (metres).
IK_TOL_M = 0.002
#: Direction tolerance of an accepted IK solution (radians, 0.5°).
IK_TOL_RAD = math.radians(0.5)
_JOINT_KEYS = {"name", "d_m", "a_m", "alpha_deg", "theta_offset_deg", "limits_deg"}


@dataclass(frozen=True)
class ArmJoint:
    """One revolute joint of a DH table (classic convention).

    Attributes:
        name: Joint name.
        d_m, a_m: DH offsets along the previous z and the common normal (metres).
        alpha_rad: Twist about the common normal (radians).
        theta_offset_rad: Added to the joint angle (radians): the angle at ``q = 0``.
        lower_rad, upper_rad: Joint limits (radians), ``lower < upper``.
    """

    name: str
    d_m: float
    a_m: float
    alpha_rad: float
    theta_offset_rad: float
    lower_rad: float
    upper_rad: float


@dataclass(frozen=True)
class IKResult:
    """An inverse kinematics answer.

    Attributes:
        ok: The pose is reachable within the tolerances with every joint inside its limits.
        reason: Why not (empty when ok).
        q_rad: ``(n_joints,)`` joint angles (the best found, inside the limits; the seed when out of reach).
        position_error_m: Distance of the reached nozzle tip from the target (inf when not solved).
        direction_error_rad: Angle between the reached and the wanted spray direction (inf when not solved).
    """

    ok: bool
    reason: str
    q_rad: NDArray[np.float64]
    position_error_m: float
    direction_error_rad: float


def _num(source: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(float(value)):
        raise InputError(source, f"a finite number {key}", repr(value))
    return float(value)


def _vec(source: str, key: str, value: Any, n: int = 3) -> NDArray[np.float64]:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise InputError(source, f"{key} as a list of {n} numbers", repr(value))
    return np.array([_num(source, key, v) for v in value])


def _joint(source: str, k: int, row: Any) -> ArmJoint:
    where = f"joints[{k}]"
    if not isinstance(row, dict):
        raise InputError(source, f"{where} a mapping", type(row).__name__)
    unknown = set(row) - _JOINT_KEYS
    if unknown or "limits_deg" not in row:
        raise InputError(source, f"{where} with keys {', '.join(sorted(_JOINT_KEYS))}", ", ".join(sorted(row)))
    lo, hi = _vec(source, f"{where}.limits_deg", row["limits_deg"], 2)
    if not lo < hi:
        raise InputError(source, f"{where}.limits_deg lower < upper", f"{lo:g}, {hi:g}")
    return ArmJoint(str(row.get("name", f"joint{k + 1}")), _num(source, f"{where}.d_m", row.get("d_m", 0.0)),
                    _num(source, f"{where}.a_m", row.get("a_m", 0.0)),
                    math.radians(_num(source, f"{where}.alpha_deg", row.get("alpha_deg", 0.0))),
                    math.radians(_num(source, f"{where}.theta_offset_deg", row.get("theta_offset_deg", 0.0))),
                    math.radians(lo), math.radians(hi))


def _tool_links(source: str, rows: Any) -> list[ikpy.link.Link]:
    if not isinstance(rows, list):
        raise InputError(source, "tool as a list of {xyz_m, rpy_deg}", repr(rows))
    out: list[ikpy.link.Link] = []
    for k, row in enumerate(rows):
        if not isinstance(row, dict) or set(row) - {"xyz_m", "rpy_deg"}:
            raise InputError(source, f"tool[{k}] with keys xyz_m, rpy_deg", repr(row))
        xyz = _vec(source, f"tool[{k}].xyz_m", row.get("xyz_m", [0, 0, 0]))
        rpy = np.radians(_vec(source, f"tool[{k}].rpy_deg", row.get("rpy_deg", [0, 0, 0])))
        out.append(ikpy.link.URDFLink(f"tool{k}", origin_translation=xyz, origin_orientation=rpy,
                                      joint_type="fixed"))
    return out


def _angle(u: NDArray[np.float64], v: NDArray[np.float64]) -> float:
    return float(math.atan2(np.linalg.norm(np.cross(u, v)), float(np.dot(u, v))))


class ArmModel:
    """A serial arm with a nozzle: kinematics through an ikpy chain (module docs).

    Args:
        chain: The ikpy chain (base link first, nozzle tip last).
        active: ``(n_links,)`` which links are the arm's joints.
        name: The arm's name.
        max_nozzle_speed_mps: Fastest nozzle speed along a path (m/s).
        max_joint_speed_rad_s: Fastest joint speed (rad/s).
        joint_names: Names of the active joints (``None``: the links' names).
    """

    def __init__(self, chain: ikpy.chain.Chain, active: Sequence[bool], name: str = "arm", *,
                 max_nozzle_speed_mps: float = 0.3, max_joint_speed_rad_s: float = math.radians(90),
                 joint_names: Sequence[str] | None = None) -> None:
        self.chain, self.name = chain, name
        self._active = np.flatnonzero(np.asarray(active, dtype=bool))
        links = [chain.links[i] for i in self._active]
        self.joint_names = tuple(joint_names) if joint_names is not None else tuple(str(lk.name) for lk in links)
        b = [lk.bounds if lk.bounds is not None else (-np.inf, np.inf) for lk in links]
        self.lower_rad = np.array([float(v[0]) if v[0] is not None else -np.inf for v in b])
        self.upper_rad = np.array([float(v[1]) if v[1] is not None else np.inf for v in b])
        self.max_nozzle_speed_mps = float(max_nozzle_speed_mps)
        self.max_joint_speed_rad_s = float(max_joint_speed_rad_s)
        self._free = ikpy.chain.Chain(self._unbounded_links(), active_links_mask=list(active), name=f"{name}-free",
                                      jax_precompile=False)
        frames = chain.forward_kinematics(self._full(np.zeros(self.n_joints)), full_kinematics=True)
        origins = np.array([np.asarray(f)[:3, 3] for f in frames])
        first = int(self._active[0]) if len(self._active) else 0  # frames[i]: after link i
        self.reach_centre_m = origins[min(first, len(origins) - 1)].copy()
        self.reach_m = float(np.linalg.norm(np.diff(origins[first:], axis=0), axis=1).sum())

    def _unbounded_links(self) -> list[ikpy.link.Link]:
        import copy

        links = [copy.copy(lk) for lk in self.chain.links]
        for i in self._active:
            links[i].bounds = (-np.inf, np.inf)
        return links

    # ------------------------------------------------------------------ building
    @classmethod
    def from_dh(cls, joints: Sequence[ArmJoint], tool: Sequence[ikpy.link.Link] = (), name: str = "arm",
                **limits: float) -> ArmModel:
        """An arm from DH rows and fixed tool links (see :class:`ArmJoint`)."""
        links: list[ikpy.link.Link] = [ikpy.link.OriginLink()]
        for j in joints:
            links.append(ikpy.link.DHLink(j.name, d=j.d_m, a=j.a_m, alpha=j.alpha_rad, theta=j.theta_offset_rad,
                                          bounds=(j.lower_rad, j.upper_rad), use_symbolic_matrix=False))
        links += list(tool)
        active = [False] + [True] * len(joints) + [False] * len(tool)
        chain = ikpy.chain.Chain(links, active_links_mask=active, name=name, jax_precompile=False)
        return cls(chain, active, name, joint_names=[j.name for j in joints], **limits)

    @classmethod
    def from_yaml(cls, path: str | Path) -> ArmModel:
        """Read a ``rowsight-arm`` YAML description (module docs).

        Raises:
            InputError: Not that format or version, or a bad joint or tool entry.
            ConfigError: The file cannot be read or is not YAML.
        """
        src = str(path)
        data = load_yaml(path)
        if data.get("format") != ARM_FORMAT or data.get("version") != ARM_VERSION:
            raise InputError(src, f"format {ARM_FORMAT!r} version {ARM_VERSION}",
                             f"{data.get('format')!r} version {data.get('version')!r}")
        rows = data.get("joints")
        if not isinstance(rows, list) or not rows:
            raise InputError(src, "a non-empty joints list", repr(rows))
        joints = [_joint(src, k, r) for k, r in enumerate(rows)]
        speed = _num(src, "max_nozzle_speed_mps", data.get("max_nozzle_speed_mps", 0.3))
        jspeed = _num(src, "max_joint_speed_dps", data.get("max_joint_speed_dps", 90.0))
        if speed <= 0 or jspeed <= 0:
            raise InputError(src, "positive speed limits", f"{speed:g} m/s, {jspeed:g} deg/s")
        return cls.from_dh(joints, _tool_links(src, data.get("tool", [])), str(data.get("name", "arm")),
                           max_nozzle_speed_mps=speed, max_joint_speed_rad_s=math.radians(jspeed))

    @classmethod
    def from_urdf(cls, path: str | Path, base_elements: list[str] | None = None, name: str = "arm",
                  **limits: float) -> ArmModel:
        """An arm from a URDF file: the chain from *base_elements* (ikpy's default: the root link) to the
        last link, which is the nozzle tip (its z axis the spray). Non-fixed joints are active."""
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                chain = ikpy.chain.Chain.from_urdf_file(str(path), base_elements=base_elements, symbolic=False,
                                                        jax_precompile=False)
        except (OSError, ValueError, KeyError, IndexError) as exc:
            raise InputError(str(path), "a URDF file with a serial chain", str(exc).splitlines()[0]) from None
        active = [getattr(lk, "joint_type", "fixed") not in ("fixed",) and lk.name != "Base link"
                  for lk in chain.links]
        chain.active_links_mask = np.array(active)
        return cls(chain, active, name, **limits)

    # ------------------------------------------------------------------ kinematics
    @property
    def n_joints(self) -> int:
        return len(self._active)

    @property
    def home_q_rad(self) -> NDArray[np.float64]:
        """``(n,)`` the home pose: every joint at 0 clipped into its limits."""
        return np.clip(np.zeros(self.n_joints), self.lower_rad, self.upper_rad)

    def _full(self, q: ArrayLike) -> NDArray[np.float64]:
        full = np.zeros(len(self.chain.links))
        full[self._active] = np.asarray(q, dtype=np.float64).reshape(-1)
        return full

    def fk(self, q_rad: ArrayLike) -> Transform3D:
        """``T_arm_nozzle`` at joint angles *q_rad* ``(n,)`` (radians); the nozzle's z axis is the spray."""
        q = np.asarray(q_rad, dtype=np.float64).reshape(-1)
        if q.shape != (self.n_joints,) or not np.all(np.isfinite(q)):
            raise InputError(None, f"{self.n_joints} finite joint angles", repr(q.tolist()))
        return Transform3D.from_matrix(np.asarray(self.chain.forward_kinematics(self._full(q))))

    def joint_frames(self, q_rad: ArrayLike) -> NDArray[np.float64]:
        """``(n_links, 3)`` origins of every link frame at *q_rad* (arm frame, metres): the arm's skeleton."""
        frames = self.chain.forward_kinematics(self._full(q_rad), full_kinematics=True)
        return np.array([np.asarray(f)[:3, 3] for f in frames])

    def within_limits(self, q_rad: ArrayLike, tol_rad: float = 1e-9) -> bool:
        q = np.asarray(q_rad, dtype=np.float64)
        return bool(np.all(q >= self.lower_rad - tol_rad) and np.all(q <= self.upper_rad + tol_rad))

    def _solve(self, chain: ikpy.chain.Chain, xyz: NDArray[np.float64], d: NDArray[np.float64],
               seed: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, float]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            full = chain.inverse_kinematics(xyz, d, orientation_mode="Z", initial_position=self._full(seed))
        q = np.asarray(full, dtype=np.float64)[self._active]
        T = np.asarray(chain.forward_kinematics(self._full(q)))
        return q, float(np.linalg.norm(T[:3, 3] - xyz)), _angle(T[:3, 2], d)

    def _seeds(self, xyz: NDArray[np.float64], seed: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        out = [np.clip(seed, self.lower_rad, self.upper_rad)]
        yaw = math.atan2(float(xyz[1] - self.reach_centre_m[1]), float(xyz[0] - self.reach_centre_m[0]))
        for shape in ((0.0, 0.0, 0.0), (0.6, 0.9, 0.9), (-0.6, -0.9, -0.9), (0.9, 0.6, -0.5)):
            s = self.home_q_rad.copy()
            s[0] = yaw
            s[1:1 + len(shape)] = shape[: max(0, self.n_joints - 1)]
            out.append(np.clip(s, self.lower_rad, self.upper_rad))
        return out

    def ik(self, xyz_arm_m: ArrayLike, direction_arm: ArrayLike, q_seed: ArrayLike | None = None, *,
           tol_m: float = IK_TOL_M, tol_rad: float = IK_TOL_RAD) -> IKResult:
        """Joint angles that put the nozzle tip at *xyz_arm_m* spraying along *direction_arm* (module docs).

        Args:
            xyz_arm_m: ``(3,)`` nozzle tip in the arm frame (metres).
            direction_arm: ``(3,)`` spray direction (any length > 0).
            q_seed: ``(n,)`` start (the previous pose along a path); ``None``: the home pose.
            tol_m, tol_rad: Largest accepted position and direction errors.

        Returns:
            An :class:`IKResult`; ``ok=False`` with the reason when out of reach, past a limit or unsolved.
        """
        xyz = np.asarray(xyz_arm_m, dtype=np.float64).reshape(3)
        d = np.asarray(direction_arm, dtype=np.float64).reshape(3)
        if not (np.all(np.isfinite(xyz)) and np.all(np.isfinite(d))) or np.linalg.norm(d) < 1e-12:
            raise InputError(None, "a finite target and a non-zero direction", f"{xyz.tolist()}, {d.tolist()}")
        d = d / np.linalg.norm(d)
        seed = self.home_q_rad if q_seed is None else np.asarray(q_seed, dtype=np.float64).reshape(self.n_joints)
        dist = float(np.linalg.norm(xyz - self.reach_centre_m))
        if dist > self.reach_m:
            why = f"out of reach: {dist:.2f} m > {self.reach_m:.2f} m"
            return IKResult(False, why, seed.copy(), math.inf, math.inf)
        best: tuple[NDArray[np.float64], float, float] | None = None
        for s in self._seeds(xyz, seed):
            q, ep, ed = self._solve(self.chain, xyz, d, s)
            if best is None or ep + 0.1 * ed < best[1] + 0.1 * best[2]:
                best = (q, ep, ed)
            if ep <= tol_m and ed <= tol_rad:
                return IKResult(True, "", q, ep, ed)
        assert best is not None
        return IKResult(False, self._why(xyz, d, seed, tol_m, tol_rad), best[0], best[1], best[2])

    def _why(self, xyz: NDArray[np.float64], d: NDArray[np.float64], seed: NDArray[np.float64], tol_m: float,
             tol_rad: float) -> str:
        """The reason of a failed bounded solve: a joint limit when the unbounded solve succeeds past one."""
        for s in self._seeds(xyz, seed):
            q, ep, ed = self._solve(self._free, xyz, d, s)
            if ep <= tol_m and ed <= tol_rad:
                wrapped = (q + np.pi) % (2 * np.pi) - np.pi  # the same pose: angles modulo a turn
                if self.within_limits(wrapped):
                    continue
                k = int(np.flatnonzero((wrapped < self.lower_rad) | (wrapped > self.upper_rad))[0])
                lim = self.lower_rad[k] if wrapped[k] < self.lower_rad[k] else self.upper_rad[k]
                return (f"joint {k + 1} limit ({self.joint_names[k]} needs {math.degrees(wrapped[k]):.1f}°, "
                        f"limit {math.degrees(lim):.1f}°)")
        if not self._position_reachable(xyz, seed, tol_m):
            dist = float(np.linalg.norm(xyz - self.reach_centre_m))
            return f"out of reach: {dist:.2f} m from the reach centre, beyond what the joints' limits allow"
        return f"no IK solution within {tol_m * 1000:g} mm and {math.degrees(tol_rad):g}° of the spray direction"

    def _position_reachable(self, xyz: NDArray[np.float64], seed: NDArray[np.float64], tol_m: float) -> bool:
        """Whether the tip alone (any spray direction) reaches *xyz* within the joint limits."""
        for s in self._seeds(xyz, seed):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                full = self.chain.inverse_kinematics(xyz, initial_position=self._full(s))
            T = np.asarray(self.chain.forward_kinematics(full))
            if float(np.linalg.norm(T[:3, 3] - xyz)) <= tol_m:
                return True
        return False


def default_arm() -> ArmModel:
    """The shipped 5-DOF arm (``rowsight/configs/arm_robolink5.yaml``; approximate Igus-Robolink-like numbers)."""
    ref = resources.files("rowsight") / "configs" / DEFAULT_ARM_FILE
    with resources.as_file(ref) as p:
        return ArmModel.from_yaml(p)
