"""``rowsight eval weeding``: score a weeding run against the simulated scene's ground truth.

Everything is counted over the **workspace** (ground-truth plants whose stem lies inside the patch; the top
camera also sees a margin around it, the gantry cannot reach there) and in the gantry frame.

Definitions:

* a detected plant *matches* the ground-truth plant whose stem is nearest to its centre of mass, if that
  stem is within the plant's radius plus ``match_tolerance_m``; detections matching no plant are false
  positives;
* ``plants_detected_pct``: ground-truth plants matched by at least one detection;
* ``crops_identified_pct``: crops whose matching detections are crop by majority (an undetected crop is not
  identified); ``weeds_identified_pct``: weeds with at least one matching detection classed weed;
* ``weed_overestimation_pct``: ``100 × (detections classed weed − weeds) / weeds`` in the workspace — the
  paper's 89 %: a weed that falls apart into several detections counts several times;
  ``extra_fragments``: detections beyond the first that match one plant;
* grasps are replayed in time order with the scene's grasp rule
  (:func:`rowsight.io.weeding_scene.plant_at_grasp`); a pulled plant is gone for later grasps;
  ``weeds_picked_pct`` is over every weed in the workspace, ``weeds_picked_reachable_pct`` over those at
  least ``min_pick_height_m`` tall (default 15 mm, the default gantry's ``min_plant_height_m``; the paper's
  gripper failed on plants under 50 mm);
* a crop is *damaged* when a grasp pulled it or a tool-path sample lies inside its canopy cylinder (stem,
  radius, from its soil to its height, shrunk by ``canopy_margin_m`` at the rim: leaf tips brushed by a
  passing jaw are not counted); ``crops_damaged_pct`` is over the crops in the workspace;
* ``weeds_per_min``: weeds pulled per minute of the cycle's duration (the gantry's simulated clock).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.io.weeding_run import RunPlant, WeedingRunRecord, read_weeding_run
from rowsight.io.weeding_scene import GroundTruthPlant, plant_at_grasp, read_scene

#: Floors of issue 10 (simulation, seeds not tuned on).
FLOORS = {"crops_damaged_pct": ("<=", 1.0), "weeds_picked_pct": (">=", 95.0), "weeds_per_min": (">=", 12.0),
          "weed_overestimation_pct": ("<=", 10.0)}


@dataclass(frozen=True)
class WeedingEval:
    """The scores of one weeding run (see the module docs for each definition)."""

    crops: int
    weeds: int
    weeds_reachable: int
    detections: int
    false_positives: int
    extra_fragments: int
    plants_detected_pct: float
    crops_identified_pct: float
    weeds_identified_pct: float
    weed_detections: int
    weed_overestimation_pct: float
    grasps: int
    grasps_empty: int
    weeds_picked: int
    weeds_picked_pct: float
    weeds_picked_reachable_pct: float
    crops_pulled: int
    crops_damaged: int
    crops_damaged_pct: float
    cycle_s: float
    weeds_per_min: float
    damaged_crop_ids: tuple[int, ...] = ()
    missed_weed_ids: tuple[int, ...] = ()

    @property
    def floors(self) -> dict[str, bool]:
        """Each floor of :data:`FLOORS`: met (a NaN, e.g. no cycle, never meets one)."""
        out = {}
        for key, (op, bound) in FLOORS.items():
            v = getattr(self, key)
            out[key] = bool(math.isfinite(v) and (v <= bound if op == "<=" else v >= bound))
        return out

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["damaged_crop_ids"] = list(self.damaged_crop_ids)
        d["missed_weed_ids"] = list(self.missed_weed_ids)
        d["floors"] = self.floors
        return d


def _pct(num: int, den: int) -> float:
    return 100.0 * num / den if den else 100.0


def _inside(p: GroundTruthPlant, patch_m: tuple[float, float]) -> bool:
    x, y = p.stem_xy_m
    return 0.0 <= x <= patch_m[0] and 0.0 <= y <= patch_m[1]


def _match(plants: Sequence[RunPlant], gt: Sequence[GroundTruthPlant], tolerance_m: float) -> NDArray[np.int64]:
    """Index into *gt* matched by each run plant, −1 for none."""
    if not gt or not plants:
        return np.full(len(plants), -1, dtype=np.int64)
    stems = np.array([p.stem_xy_m for p in gt], dtype=np.float64)
    radii = np.array([p.radius_m for p in gt], dtype=np.float64)
    xy = np.array([p.xyz_m[:2] for p in plants], dtype=np.float64)
    d = np.linalg.norm(xy[:, None, :] - stems[None, :, :], axis=2)
    # nearest by distance relative to the reach of each plant, so a small weed beside a big crop is found
    rel = d / (radii + tolerance_m)[None, :]
    j = np.argmin(rel, axis=1)
    return np.where(rel[np.arange(len(xy)), j] <= 1.0, j, -1).astype(np.int64)


def _replay_grasps(run: WeedingRunRecord, gt: Sequence[GroundTruthPlant]) -> tuple[set[int], int]:
    """Ground-truth ids pulled by the run's grasps (in time order), and the grasps that pulled nothing."""
    alive = list(gt)
    pulled: set[int] = set()
    empty = 0
    for g in sorted(run.grasps, key=lambda g: g.t_s):
        out = plant_at_grasp(alive, g.xyz_m)
        if out.plant_id is not None and out.pulled:
            pulled.add(out.plant_id)
            alive = [p for p in alive if p.id != out.plant_id]
        else:
            empty += 1
    return pulled, empty


def _brushed(path_txyz: NDArray[np.float64], crop: GroundTruthPlant, margin_m: float) -> bool:
    if not len(path_txyz):
        return False
    r = max(crop.radius_m - margin_m, 0.0)
    d = np.linalg.norm(path_txyz[:, 1:3] - np.asarray(crop.stem_xy_m)[None, :], axis=1)
    z = path_txyz[:, 3]
    return bool(np.any((d < r) & (z < crop.soil_z_m + crop.height_m) & (z > crop.soil_z_m - 0.05)))


def evaluate_weeding(scene_dir: str | Path, run_dir: str | Path, *, match_tolerance_m: float = 0.01,
                     min_pick_height_m: float = 0.015, canopy_margin_m: float = 0.01) -> WeedingEval:
    """Score the run in *run_dir* against the ground truth of the simulated scene *scene_dir*.

    Args:
        scene_dir: A scene written by ``rowsight simulate weeding`` (it must have ``gt/``).
        run_dir: The folder ``rowsight weed`` wrote.
        match_tolerance_m: Slack beyond a plant's radius for a detection to match it. Raising it credits
            detections further from the plant.
        min_pick_height_m: Weeds shorter than this count in ``weeds_picked_pct`` but not in
            ``weeds_picked_reachable_pct``.
        canopy_margin_m: How far inside a crop's radius a tool-path sample must be to count as damage.

    Raises:
        InputError: The scene has no ground truth, or a run file is malformed (one line naming it).
    """
    scene = read_scene(scene_dir)
    if scene.ground_truth is None:
        raise InputError(Path(scene_dir), "a simulated scene with ground truth (gt/plants.json)", "none")
    run = read_weeding_run(run_dir)
    patch = (float(scene.patch_m[0]), float(scene.patch_m[1]))
    gt = [p for p in scene.ground_truth if _inside(p, patch)]
    crops = [p for p in gt if p.plant_class == "crop"]
    weeds = [p for p in gt if p.plant_class == "weed"]
    in_ws = [p for p in run.plants if 0.0 <= p.xyz_m[0] <= patch[0] and 0.0 <= p.xyz_m[1] <= patch[1]]
    match = _match(in_ws, gt, match_tolerance_m)
    matched_by: dict[int, list[str]] = {}
    for k, j in enumerate(match):
        if j >= 0:
            matched_by.setdefault(gt[j].id, []).append(in_ws[k].cls)
    crops_ok = sum(1 for c in crops if c.id in matched_by
                   and matched_by[c.id].count("crop") > len(matched_by[c.id]) / 2)
    weeds_ok = sum(1 for w in weeds if "weed" in matched_by.get(w.id, []))
    weed_dets = sum(1 for p in in_ws if p.cls == "weed")
    pulled, empty = _replay_grasps(run, scene.ground_truth)
    weeds_pulled = [w for w in weeds if w.id in pulled]
    reachable = [w for w in weeds if w.height_m >= min_pick_height_m]
    damaged = sorted(c.id for c in crops if c.id in pulled or _brushed(run.path_txyz, c, canopy_margin_m))
    minutes = run.total_s / 60.0
    return WeedingEval(
        crops=len(crops), weeds=len(weeds), weeds_reachable=len(reachable), detections=len(in_ws),
        false_positives=int(np.sum(match < 0)),
        extra_fragments=sum(len(v) - 1 for v in matched_by.values()),
        plants_detected_pct=_pct(len(matched_by), len(gt)),
        crops_identified_pct=_pct(crops_ok, len(crops)), weeds_identified_pct=_pct(weeds_ok, len(weeds)),
        weed_detections=weed_dets,
        weed_overestimation_pct=100.0 * (weed_dets - len(weeds)) / len(weeds) if weeds else 0.0,
        grasps=len(run.grasps), grasps_empty=empty, weeds_picked=len(weeds_pulled),
        weeds_picked_pct=_pct(len(weeds_pulled), len(weeds)),
        weeds_picked_reachable_pct=_pct(sum(1 for w in reachable if w.id in pulled), len(reachable)),
        crops_pulled=sum(1 for c in crops if c.id in pulled), crops_damaged=len(damaged),
        crops_damaged_pct=_pct(len(damaged), len(crops)) if crops else 0.0,
        cycle_s=run.total_s, weeds_per_min=len(weeds_pulled) / minutes if minutes > 0 else math.nan,
        damaged_crop_ids=tuple(damaged), missed_weed_ids=tuple(sorted(w.id for w in weeds if w.id not in pulled)),
    )
