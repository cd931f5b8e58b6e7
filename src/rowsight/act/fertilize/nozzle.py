"""The nozzle's path around one plant: a circle above and outside the leaves, spraying down onto the drip line.

**Geometry (chosen and documented; paper 001, section 3.5).** The paper's nozzle circles the plant at its
radius R "while avoiding collision of the arm with the vegetation at any height", which "results in a cone
shape around the detected plant", and the valve is open from the moment the nozzle arrives at the plant's
base until it has circled it. Here: the canopy is a **cylinder** of radius R and height h on the soil (it
encloses a dome of the same size, so clearances are conservative); the nozzle tip circles at radius
``R + radial_clearance_m`` and height ``soil + h + vertical_clearance_m``, and at each azimuth φ it points at
the **drip line** — the point at radius R on the soil at the same φ. The spray jets of one circle sweep a
cone (a frustum) from the nozzle's circle down to the plant's base ring: fertilizer lands at the base,
never on the leaves or the bare soil beyond.

**Start and direction.** The circle starts at the azimuth facing the arm's base axis (the shortest approach
from the arm) and runs counter-clockwise (seen from above) one full turn; the last pose is the first.

**Dose and speed.** ``dose = clip(dose_ml_per_m2 · π R², min_dose_ml, max_dose_ml)``; the circle lasts
``dose / flow_ml_per_s`` at the nozzle's flow, so its speed is ``circumference / duration``. When that is
faster than the arm allows the circle is slowed to the arm's limit and the flow lowered to keep the dose;
a flow below ``min_flow_ml_per_s`` is refused with a reason.

**Valve timing.** The valve's command times are ``valve_latency_s`` before the spray must start (the
arrival at the circle's start) and stop (after the full turn): :func:`valve_commands`.

**Clearance.** Every pose's tip and the nozzle body behind it (``tool_body_m`` along the spray axis,
backwards) keep at least ``clearance_m`` from the canopy cylinder; the jet (tip to drip line) never enters it.
:attr:`NozzlePath.clearance_m` reports the least distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.act.fertilize.config import FertilizeConfig
from rowsight.core.arrays import frozen


@dataclass(frozen=True)
class Canopy:
    """A plant's canopy volume: a cylinder on the soil.

    Attributes:
        centre_xyz_m: ``(3,)`` plant centre on the soil, arm frame (metres).
        radius_m: Canopy radius R (metres, > 0).
        height_m: Canopy top above the soil h (metres, >= 0).
    """

    centre_xyz_m: tuple[float, float, float]
    radius_m: float
    height_m: float

    def distance(self, points_m: ArrayLike) -> NDArray[np.float64]:
        """``(K,)`` signed distances of ``(K, 3)`` points to the cylinder (negative inside; metres).

        Points below the soil count by their horizontal distance only (the soil is not an obstacle here).
        """
        p = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
        cx, cy, cz = self.centre_xyz_m
        dr = np.hypot(p[:, 0] - cx, p[:, 1] - cy) - self.radius_m
        dz = p[:, 2] - (cz + self.height_m)
        out = np.where((dr > 0) & (dz > 0), np.hypot(dr, dz), np.maximum(dr, dz))
        return np.asarray(out)

    def segment_distance(self, a_m: ArrayLike, b_m: ArrayLike, n: int = 12) -> NDArray[np.float64]:
        """``(K,)`` least distance to the cylinder along each segment ``a[k] → b[k]`` (``n`` + 1 samples)."""
        a = np.asarray(a_m, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(b_m, dtype=np.float64).reshape(-1, 3)
        s = np.linspace(0.0, 1.0, n + 1)
        pts = a[:, None, :] + s[None, :, None] * (b - a)[:, None, :]
        return self.distance(pts.reshape(-1, 3)).reshape(len(a), n + 1).min(axis=1)


@dataclass(frozen=True)
class NozzlePath:
    """One plant's circle (module docs).

    Attributes:
        tip_xyz_m: ``(K, 3)`` nozzle tip poses along the circle, arm frame (the last equals the first).
        direction: ``(K, 3)`` unit spray directions (tip → drip line).
        aim_xyz_m: ``(K, 3)`` where each jet lands (the drip line).
        t_s: ``(K,)`` time of each pose from the circle's start (seconds), 0 … duration.
        duration_s: Spray time of the circle (seconds).
        dose_ml: Planned dose (ml).
        flow_ml_per_s: Flow that delivers it over the circle (ml/s).
        speed_mps: Nozzle speed along the circle (m/s).
        circle_radius_m, circle_z_m: The circle's radius and height (arm frame z).
        clearance_m: Least distance of the tips and the nozzle bodies from the canopy (metres).
        jet_clearance_m: Least distance of the jets from the canopy, their end excluded (metres, ~0).
        reason: Why the plant cannot be fertilized this way ("" when it can).
    """

    tip_xyz_m: NDArray[np.float64]
    direction: NDArray[np.float64]
    aim_xyz_m: NDArray[np.float64]
    t_s: NDArray[np.float64]
    duration_s: float
    dose_ml: float
    flow_ml_per_s: float
    speed_mps: float
    circle_radius_m: float
    circle_z_m: float
    clearance_m: float
    jet_clearance_m: float
    reason: str = ""

    def __post_init__(self) -> None:
        for name in ("tip_xyz_m", "direction", "aim_xyz_m", "t_s"):
            object.__setattr__(self, name, frozen(np.asarray(getattr(self, name), dtype=np.float64)))

    @property
    def circumference_m(self) -> float:
        return 2.0 * math.pi * self.circle_radius_m

    def retimed(self, duration_s: float, min_flow_ml_per_s: float) -> NozzlePath:
        """The same circle over *duration_s* (longer: a lower flow, the same dose), or with a reason when the
        flow would drop below *min_flow_ml_per_s*."""
        flow = self.dose_ml / duration_s
        reason = self.reason
        if not reason and flow < min_flow_ml_per_s - 1e-12:
            reason = (f"arm too slow: {flow:.2f} ml/s < the nozzle's minimum {min_flow_ml_per_s:g} ml/s "
                      f"over a {duration_s:.1f} s circle")
        t = self.t_s * (duration_s / self.duration_s) if self.duration_s > 0 else self.t_s
        return NozzlePath(self.tip_xyz_m, self.direction, self.aim_xyz_m, t, duration_s, self.dose_ml, flow,
                          self.circumference_m / duration_s, self.circle_radius_m, self.circle_z_m,
                          self.clearance_m, self.jet_clearance_m, reason)


def dose_ml(radius_m: float, config: FertilizeConfig) -> float:
    """The plant's dose: ``dose_ml_per_m2 · π R²`` clipped to ``[min_dose_ml, max_dose_ml]`` (ml)."""
    return float(np.clip(config.dose_ml_per_m2 * math.pi * radius_m**2, config.min_dose_ml, config.max_dose_ml))


def circle_path(canopy: Canopy, config: FertilizeConfig, max_speed_mps: float) -> NozzlePath:
    """The nozzle's circle around *canopy* (module docs), timed for its dose and *max_speed_mps*."""
    cx, cy, cz = canopy.centre_xyz_m
    r_c = canopy.radius_m + config.radial_clearance_m
    z_c = cz + canopy.height_m + config.vertical_clearance_m
    phi0 = math.atan2(-cy, -cx) if math.hypot(cx, cy) > 1e-9 else math.pi  # facing the arm's base axis
    phi = phi0 + np.linspace(0.0, 2.0 * math.pi, config.samples_per_circle + 1)
    ring = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
    centre = np.array([cx, cy, cz])
    tip = centre + r_c * ring + np.array([0.0, 0.0, z_c - cz])
    aim = centre + canopy.radius_m * ring
    d = aim - tip
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    body = tip - config.tool_body_m * d
    clearance = float(min(canopy.distance(tip).min(), canopy.segment_distance(tip, body).min()))
    jet_end = aim - 1e-3 * d  # the jet's last millimetre touches the drip line by design
    jet = float(canopy.segment_distance(tip, jet_end).min())
    dose = dose_ml(canopy.radius_m, config)
    duration = dose / config.flow_ml_per_s
    circ = 2.0 * math.pi * r_c
    reason = ""
    if clearance < config.clearance_m - 1e-9 or jet < -1e-9:
        reason = (f"leaves in the way: clearance {clearance * 1000:.0f} mm < {config.clearance_m * 1000:.0f} mm"
                  if jet >= -1e-9 else "leaves in the way: the jet crosses the canopy")
    path = NozzlePath(tip, d, aim, np.linspace(0.0, duration, len(phi)), duration, dose, config.flow_ml_per_s,
                      circ / duration, r_c, z_c, clearance, jet, reason)
    if circ / duration > max_speed_mps:
        path = path.retimed(circ / max_speed_mps, config.min_flow_ml_per_s)
    return path


def valve_commands(arrive_s: float, duration_s: float, latency_s: float) -> tuple[float, float]:
    """``(open_command_s, close_command_s)``: sent *latency_s* early so the spray starts on arrival at the
    circle's start (*arrive_s*) and stops after the full turn (``arrive_s + duration_s``)."""
    return arrive_s - latency_s, arrive_s + duration_s - latency_s
