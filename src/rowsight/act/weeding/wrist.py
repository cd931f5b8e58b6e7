"""The wrist camera's check of one target (paper 002 §2.6): the same perception, closer, before the grasp.

:class:`DetectorWristCheck` runs an RGB-D plant detector (``detect(rgbd) -> Plants``; the app passes
:class:`rowsight.detect.rgbd.RGBDPlantDetector`) on the wrist image and matches the target to the plant whose
centre of mass is nearest to the planned pick point:

* no plant within ``match_radius_m`` (or the target's own radius, whichever is larger) → ``"none"`` (already
  pulled, or never there);
* the matched plant classed crop → ``"crop"`` (the top camera was wrong: skip);
* otherwise ``"weed"`` with the refined pick point (its centre of mass, ``soil_z + height / 2`` as planned;
  the planned z where the wrist image has no depth there or measures the plant much lower than the top
  camera did), and ``overlaps_keep_out`` when that point lies inside a crop's keep-out footprint (a partly
  seen crop leaf must not be pulled; whether the jaws can descend there is the state machine's check of the
  refined point).

The wrist camera sees part of a crop as a small plant; the classifier's verdict on a cut view is least
reliable there, which is why the crops' keep-out volumes from the top camera are checked as well.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from rowsight.act.weeding.fsm import WristObservation
from rowsight.act.weeding.picks import KeepOut, PickTarget, pick_points
from rowsight.core.plants import Plants
from rowsight.core.rgbd import RGBDImage


class RGBDDetectorLike(Protocol):
    """Anything with ``detect(rgbd) -> Plants`` in the image's robot (gantry) frame."""

    def detect(self, rgbd: RGBDImage) -> Plants: ...


class DetectorWristCheck:
    """A :class:`~rowsight.act.weeding.fsm.WristCheck` from an RGB-D plant detector.

    Args:
        detector: Finds and classifies the plants of a wrist image.
        keep_outs: The crops' volumes from the plan.
        match_radius_m: Largest distance from the planned point to the matched plant's centre. Raising it
            matches further plants (and risks matching a neighbour).
        min_height_ratio: The wrist's pick height replaces the plan's only when it measured the plant at least
            this fraction of the top camera's height (else the plan's z is kept, the xy refined).
        min_grasp_above_soil_m: Lowest grasp above the soil (``GantryConfig.min_grasp_above_soil_m``).
    """

    def __init__(self, detector: RGBDDetectorLike, keep_outs: Sequence[KeepOut], match_radius_m: float = 0.04,
                 min_height_ratio: float = 0.6,
                 min_grasp_above_soil_m: float = 0.0) -> None:
        self.detector = detector
        self.keep_outs = tuple(keep_outs)
        self.match_radius_m = float(match_radius_m)
        self.min_height_ratio = float(min_height_ratio)
        self.min_grasp_above_soil_m = float(min_grasp_above_soil_m)

    def check(self, target: PickTarget, rgbd: RGBDImage) -> WristObservation:
        """Classify and localise *target* in the wrist image *rgbd*."""
        plants = self.detector.detect(rgbd)
        if not len(plants):
            return WristObservation("none", reason="no plant in the wrist image")
        d = np.hypot(plants.xyz_m[:, 0] - target.xyz_m[0], plants.xyz_m[:, 1] - target.xyz_m[1])
        i = int(np.argmin(d))
        reach = max(self.match_radius_m, target.radius_m)
        if d[i] > reach:
            return WristObservation("none", reason=f"nearest plant {1000 * d[i]:.0f} mm from the target")
        if plants.is_crop[i]:
            return WristObservation("crop", reason=f"classed crop (P(crop) {plants.p_crop[i]:.2f}) by the wrist")
        xyz = pick_points(plants[[i]], self.min_grasp_above_soil_m)[0]
        h = float(plants.height_m[i])
        # the wrist's z only where it measured the plant about as tall as the top camera did: at a grass
        # tuft's centre (bare soil between the blades) its region height is the soil's, and grasping there
        # would close the jaws on the ground
        trust_z = math.isfinite(float(xyz[2])) and math.isfinite(h) and h >= self.min_height_ratio * target.height_m
        z = float(xyz[2]) if trust_z else target.xyz_m[2]
        refined = (float(xyz[0]), float(xyz[1]), z)
        hits = [k.plant_id for k in self.keep_outs if k.xy_distance(refined[0], refined[1]) <= 0.0]
        reason = f"weed {1000 * d[i]:.0f} mm from the plan" + (f"; in keep-out of crop {hits[0]}" if hits else "")
        return WristObservation("weed", refined, overlaps_keep_out=bool(hits), reason=reason)
