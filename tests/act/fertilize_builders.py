"""Builders for the fertilizing tests: plants around the shipped arm."""

from __future__ import annotations

import math

from rowsight.act.fertilize.plan import FertilizeTarget

SOIL_Z_M = -0.45  # the arm's base 0.45 m above the ground (the simulated rig's T_robot_arm)

#: ``(x, y, R, h)`` arm-frame plants a stop of the shipped arm can fertilize.
REACHABLE = ((0.35, 0.15, 0.10, 0.15), (0.20, 0.30, 0.08, 0.10), (0.40, -0.15, 0.07, 0.10), (0.25, -0.30, 0.06, 0.08))


def target(pid: int, x: float, y: float, r: float = 0.08, h: float = 0.1, *, needs: bool = True,
           field_offset: tuple[float, float] = (1.0, 0.0), ndvi: float = 0.4) -> FertilizeTarget:
    return FertilizeTarget(pid, 0, (x, y, SOIL_Z_M), r, h, (x + field_offset[0], y + field_offset[1]),
                           ndvi if needs else 0.8, needs)


def stop_targets(first_id: int = 1, rows=REACHABLE, field_offset: tuple[float, float] = (1.0, 0.0)):
    return [target(first_id + k, *row, field_offset=field_offset) for k, row in enumerate(rows)]


def base_distance(t: FertilizeTarget) -> float:
    return math.hypot(t.xyz_arm_m[0], t.xyz_arm_m[1])
