"""The simulator registry: names → simulator classes, each registered with its config dataclass.

Built with ``SIMULATORS.build(name, config)`` (see :meth:`rowsight.core.registry.Registry.build`);
``load_builtin_simulators()`` imports the built-in ones (``topdown``).
"""

from __future__ import annotations

from typing import Any

from rowsight.core.registry import Registry

SIMULATORS: Registry[Any] = Registry("simulator")


def load_builtin_simulators() -> None:
    """Import the built-in simulators, which registers them."""
    import rowsight.sim.topdown.simulator  # noqa: F401  (registers "topdown")
