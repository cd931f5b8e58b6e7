"""The treatment planner registry: names → planner classes, each registered with its config dataclass.

A planner turns tracked plants and the robot's pose into claims and actuator commands (the spray boom's
valve planner today; a gantry pick list and an arm nozzle path next). Built with
``PLANNERS.build(name, config, boom=…)`` (see :meth:`rowsight.core.registry.Registry.build`);
``load_builtin_planners()`` imports the built-in ones (``spray``).
"""

from __future__ import annotations

from typing import Any

from rowsight.core.registry import Registry

PLANNERS: Registry[Any] = Registry("planner")


def load_builtin_planners() -> None:
    """Import the built-in planners, which registers them."""
    import rowsight.act.spray.planner  # noqa: F401  (registers "spray")
