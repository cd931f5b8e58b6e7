"""Simulated RGB-D weeding scenes (paper 002): an XYZ gantry's top camera and wrist camera over a lettuce patch.

:func:`simulate_weeding` draws a scene from a seed — 3 crop rows at 250 mm spacing, 6-20 weeds (broadleaf
rosettes, grasses and purslane-like weeds that fall apart into pieces in the top view, seedlings), uneven soil
with stones and residue, the day's light and the gantry's shadow — renders the top camera (colour, aligned
depth with a RealSense-like noise model) and writes the scene folder of :mod:`rowsight.io.weeding_scene`.
:class:`SimulatedPatch` loads the scene's world to render the wrist camera from any pose and to pull plants.

Modules: :mod:`~.config` (``WeedingSceneConfig``), :mod:`~.layout` (where plants stand), :mod:`~.plants`
(3-D plant sprites), :mod:`~.world` (the world raster and ``world.npz``), :mod:`~.render` (z-buffer
projection), :mod:`~.sensor` (exposure, colour and depth noise), :mod:`~.scene` (``simulate_weeding``),
:mod:`~.patch` (``SimulatedPatch``).
"""

from rowsight.sim.weeding.config import WeedingSceneConfig
from rowsight.sim.weeding.layout import FRAGMENTING_KINDS, WEED_KINDS, PlantSpec
from rowsight.sim.weeding.patch import SimulatedPatch
from rowsight.sim.weeding.scene import PATCH_M, DrawnScene, draw_scene, simulate_weeding
from rowsight.sim.weeding.sensor import DepthModel, Exposure

__all__ = [
    "FRAGMENTING_KINDS", "PATCH_M", "WEED_KINDS", "DepthModel", "DrawnScene", "Exposure", "PlantSpec",
    "SimulatedPatch", "WeedingSceneConfig", "draw_scene", "simulate_weeding",
]
