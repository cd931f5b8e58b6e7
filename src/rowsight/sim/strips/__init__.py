"""Simulated strip-cropping scenes (paper 001): green and red cabbage strips seen by a tilted camera.

:func:`simulate_strips` draws a field from a seed — strips of 1-2 rows alternating green and red cabbage,
3-D rosettes of curved leaves big and small (touching within rows), nitrogen-deficient plants paler with a
lower NDVI, a few weeds, textured soil with stones and cast shadows, the day's light — and renders each stop
of a robot driving along the strips: colour, red and NIR reflectance and depth from a tilted camera whose
drawn pose and distortion go to calib.yaml; plus the earlier survey's nadir NDVI map in its own map frame.
The folder is :mod:`rowsight.io.strips_scene`'s.

Modules: :mod:`~.config` (``StripsSceneConfig``), :mod:`~.layout` (strips, plants, stops), :mod:`~.plants`
(leaf meshes and reflectance), :mod:`~.soil` (soil raster, light, shadows), :mod:`~.render` (painter's
algorithm, NDVI map), :mod:`~.sensor` (exposure and noise), :mod:`~.scene` (``simulate_strips``).
"""

from rowsight.sim.strips.config import StripsSceneConfig
from rowsight.sim.strips.layout import PlantSpec
from rowsight.sim.strips.scene import T_ROBOT_ARM, DrawnStrips, draw_strips, render_stop, simulate_strips

__all__ = ["T_ROBOT_ARM", "DrawnStrips", "PlantSpec", "StripsSceneConfig", "draw_strips", "render_stop",
           "simulate_strips"]
