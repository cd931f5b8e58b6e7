"""Top-down field simulator: a nadir camera over crop rows, with exact ground truth.

rowsight's embedded default data source and test bench. A :class:`TopDownSimulator` plans a run (robot
motion from a registered scenario, a field of crops and weeds, soil, lighting); the :class:`SimRun`
renders frames lazily (a pre-rendered, tiled ground mosaic warped through the camera model, then
photometric effects) and yields the :class:`~rowsight.core.frame.Frame` a real source would give, with
ground truth on the side. :func:`write_sequence` writes a MOTChallenge folder.

Modules: :mod:`~.config` (``TopDownSimConfig``), :mod:`~.look` (``random_look``: a whole field look from a
seed), :mod:`~.simulator` (``TopDownSimulator``),
:mod:`~.run` (``SimRun``, ``SimFrame``, ``FrameTruth``), :mod:`~.field` (rows, plants, truth boxes),
:mod:`~.plants` (leaf geometry and sprites), :mod:`~.texture` (soil), :mod:`~.noise` (seamless noise),
:mod:`~.motion` (scenarios, driving, odometry), :mod:`~.mosaic` (tiles), :mod:`~.effects`
(illumination, shadows, over-exposure, blur, noise), :mod:`~.sequence` (MOTChallenge writer).

Conventions: field frame x along the rows, y across (bed 0 around ``y = 0``); boxes in pixel-edge
coordinates (pixel ``i`` spans ``[i, i+1)``, as in MOTChallenge files); frames 0-based in memory,
1-based on disk.
"""

from rowsight.sim.topdown.config import TopDownSimConfig
from rowsight.sim.topdown.field import CROP, WEED, PlantTable, RowLayout
from rowsight.sim.topdown.look import LOOK_FIELDS, LOOK_RANGES, describe_look, random_look
from rowsight.sim.topdown.motion import (
    SCENARIOS,
    MotionPlan,
    Move,
    Path,
    Pause,
    Scenario,
    ScenarioContext,
    Trajectory,
)
from rowsight.sim.topdown.run import FrameTruth, SimFrame, SimRun
from rowsight.sim.topdown.sequence import gt_records, write_sequence
from rowsight.sim.topdown.simulator import TopDownSimulator

__all__ = [
    "CROP",
    "LOOK_FIELDS",
    "LOOK_RANGES",
    "SCENARIOS",
    "WEED",
    "FrameTruth",
    "MotionPlan",
    "Move",
    "Path",
    "Pause",
    "PlantTable",
    "RowLayout",
    "Scenario",
    "ScenarioContext",
    "SimFrame",
    "SimRun",
    "TopDownSimConfig",
    "TopDownSimulator",
    "Trajectory",
    "describe_look",
    "gt_records",
    "random_look",
    "write_sequence",
]
