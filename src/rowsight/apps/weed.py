"""The weeding application (paper 002): one patch under the gantry, from the top camera's RGB-D to the picks.

:func:`run_weeding` composes the layers below it:

1. the scene (:func:`rowsight.io.weeding_scene.read_scene`: the top camera's colour, depth and calibration);
2. perception (:class:`rowsight.detect.rgbd.RGBDPlantDetector`) → :class:`~rowsight.core.plants.Plants`
   in the gantry frame;
3. the plan (:func:`rowsight.act.weeding.plan_picks`): pick points, exclusions with reasons, crop keep-outs,
   the tour and its bins; every strategy's estimate beside the chosen one;
4. the cycle (:class:`rowsight.act.weeding.WeedingCycle`): per-target state machine, the wrist camera's check,
   claims in the ledger before each grasp (resumable after a crash), the gantry driver;
5. the sinks: ``plan.json``, ``cycle.json``, ``path.csv`` (:mod:`rowsight.io.weeding_run`), ``overlay.png``,
   ``cycle.mp4`` and ``report.html``.

A simulated scene (``rowsight simulate weeding``) runs on the simulated gantry, its wrist camera rendered by
the simulator and each grasp applied to the simulated world. A real scene has no wrist camera to render: it
is planned (``plan.json``, overlay, report) and the cycle runs only on a real gantry (``gantry="grbl"``) with
a wrist camera the caller supplies (``capture``); nothing is assumed.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from rowsight.act.ledger import open_ledger
from rowsight.act.weeding import (
    CycleResult,
    GantryConfig,
    PickPlan,
    SimulatedGantry,
    WeedingCycle,
    compare_strategies,
    create_gantry,
)
from rowsight.act.weeding.wrist import DetectorWristCheck
from rowsight.apps.common import Progress, no_progress
from rowsight.apps.weeding_config import WeedingSettings, load_weeding_settings
from rowsight.core.camera import R_ROBOT_CAMERA_NADIR
from rowsight.core.errors import InputError
from rowsight.core.plants import Plants
from rowsight.core.rgbd import RGBDImage
from rowsight.core.transforms import Transform3D
from rowsight.detect.rgbd import RGBDPlantDetector
from rowsight.io.overlay import FrameResults
from rowsight.io.weeding_run import (
    append_grasp,
    forget_run,
    merge_with_previous,
    previous_end,
    write_cycle,
    write_plan,
)
from rowsight.io.weeding_scene import WeedingScene, read_scene

Capture = Callable[[Transform3D], RGBDImage]


@dataclass
class WeedingResult:
    """What :func:`run_weeding` did.

    Attributes:
        out_dir: The run folder.
        plants, crops, weeds: What perception found (weeds: plants classed weed).
        targets: Weeds planned for picking; ``excluded``: weeds left out (reasons in ``plan.json``).
        estimated_s: The plan's estimate per strategy, seconds.
        perception_ms: Top-image perception time (one process, wall clock), milliseconds.
        cycle: The cycle's result (``None``: planned only).
        message: For the operator.
    """

    out_dir: Path
    plants: int
    crops: int
    weeds: int
    targets: int
    excluded: int
    strategy: str
    estimated_s: dict[str, float]
    perception_ms: float
    cycle: CycleResult | None = None
    message: str = ""
    files: list[Path] = field(default_factory=list)

    def summary(self) -> str:
        lines = [f"weeding: {self.plants} plants ({self.crops} crops, {self.weeds} weeds) in "
                 f"{self.perception_ms:.0f} ms; {self.targets} weeds to pick, {self.excluded} excluded "
                 f"(reasons in plan.json); strategy {self.strategy} est. {self.estimated_s[self.strategy]:.1f} s"]
        c = self.cycle
        if c is not None:
            resumed = " (resumed)" if c.resumed else ""
            lines.append(f"  cycle{resumed}: {c.picked} picked, {c.skipped} skipped, {c.failed} failed in "
                         f"{c.total_time_s:.1f} s ({c.weeds_per_min:.1f} weeds/min)")
        lines.append(f"  {self.message}")
        lines.append(f"  → {self.out_dir}")
        return "\n".join(lines)


def _plants_json(plants: Plants) -> list[dict[str, Any]]:
    def num(a: Any, i: int) -> float | None:
        v = float(a[i])
        return v if np.isfinite(v) else None

    rows = []
    for i in range(len(plants)):
        rows.append({
            "plant_id": int(plants.ids[i]), "class": "crop" if plants.is_crop[i] else "weed",
            "p_crop": float(plants.p_crop[i]), "xyz_m": [float(v) for v in plants.xyz_m[i]],
            "centroid_px": [float(v) for v in plants.detections.centroids[i]],
            "box_px": [float(v) for v in plants.detections.xyxy[i]],
            "min_diameter_m": num(plants.min_diameter_m, i), "max_diameter_m": num(plants.max_diameter_m, i),
            "area_m2": num(plants.area_m2, i), "height_m": num(plants.height_m, i),
            "depth_reason": str(plants.data["depth_reason"][i]) if "depth_reason" in plants.data else "",
        })
    return rows


def plan_document(scene: WeedingScene, plants: Plants, plan: PickPlan, config: GantryConfig,
                  estimates: dict[str, float], perception_ms: float) -> dict[str, Any]:
    """``plan.json``'s content (see :mod:`rowsight.io.weeding_run`)."""
    return {
        "scene": str(scene.path), "frame": "gantry", "strategy": plan.strategy, "crop": scene.crop,
        "plants": _plants_json(plants),
        "targets": [{"target_id": k, "plant_id": t.plant_id, "order": k, "pick_xyz_m": list(t.xyz_m),
                     "bin": int(plan.bins[k])} for k, t in enumerate(plan.targets)],
        "excluded": [{"plant_id": e.plant_id, "code": e.code, "reason": e.reason} for e in plan.excluded],
        "keep_out": [{"plant_id": k.plant_id, "box_xy_m": [k.lo[0], k.lo[1], k.hi[0], k.hi[1]], "z_max_m": k.hi[2]}
                     for k in plan.keep_outs],
        "bins_xy_m": [list(b) for b in config.bins_xy_m], "travel_z_m": plan.travel_z_m,
        "estimated_s": estimates, "perception_ms": perception_ms, "path_problems": list(plan.path_problems),
        "pick_plan": plan.to_dict(),
    }


def cycle_document(result: CycleResult, plan: PickPlan) -> dict[str, Any]:
    """``cycle.json``'s content (see :mod:`rowsight.io.weeding_run`)."""
    index = {t.plant_id: k for k, t in enumerate(plan.targets)}
    return {
        "total_s": result.total_time_s, "message": result.message, "resumed": result.resumed,
        "picked": result.picked, "skipped": result.skipped, "failed": result.failed,
        "weeds_per_min": result.weeds_per_min,
        "targets": [{"target_id": index.get(o.plant_id, -1), "plant_id": o.plant_id, "state": str(o.state),
                     "reason": o.reason, "refine_m": o.refine_m,
                     "wrist": None if o.wrist is None else o.wrist.kind,
                     "restored": o.plant_id in result.restored} for o in result.outcomes],
        "grasps": [{"target_id": g.target_index, "plant_id": g.plant_id, "xyz_m": [g.x_m, g.y_m, g.z_m],
                    "t_s": g.t_s} for g in result.grasps],
    }


def _wrist_config(scene: WeedingScene, config: GantryConfig) -> GantryConfig:
    """The gantry config with the wrist camera's mounting read from the scene (the scene is the truth)."""
    T = scene.T_tool_camera
    if not np.allclose(T.R, R_ROBOT_CAMERA_NADIR, atol=1e-6):
        raise InputError(scene.path / "scene.json", "a wrist camera looking straight down (image top along +x)",
                         "another wrist camera rotation (not supported by the gantry's capture poses)")
    return replace(config, wrist_camera_offset_m=tuple(float(v) for v in T.t_m))


def _perceive(detector: RGBDPlantDetector, scene: WeedingScene) -> tuple[Plants, float]:
    t0 = time.perf_counter()
    plants = detector.detect(scene.top, scene.illuminance_lux)
    return plants, 1000.0 * (time.perf_counter() - t0)


def _run_cycle(out_dir: Path, scene: WeedingScene, plants: Plants, plan: PickPlan, cfg: GantryConfig,
               driver: Any, wrist: DetectorWristCheck, capture: Capture,
               effect: Callable[[Any, tuple[float, float, float]], None] | None, ledger_url: str | None,
               run_name: str | None, field_name: str | None) -> tuple[CycleResult, float]:
    """The cycle on the ledger, every grasp logged durably as it happens; writes ``cycle.json`` and ``path.csv``.
    Returns the cycle and the clock of its start (earlier invocations' end, seconds)."""
    url = ledger_url or f"sqlite:///{out_dir / 'ledger.db'}"
    name, field = run_name or scene.path.name, field_name or f"patch/{scene.path.name}"
    index = {t.plant_id: k for k, t in enumerate(plan.targets)}
    try:
        with open_ledger(url) as ledger:
            if not any(r.name == name for r in ledger.runs(field)):
                forget_run(out_dir)  # files of another run that used this folder
            t0, done = previous_end(out_dir)

            def on_grasp(target: Any, xyz: tuple[float, float, float]) -> None:
                append_grasp(out_dir, {"target_id": index.get(target.plant_id, -1), "plant_id": target.plant_id,
                                       "xyz_m": [float(v) for v in xyz], "t_s": t0 + driver.now_s(),
                                       "invocation": done + 1})
                if effect is not None:
                    effect(target, xyz)

            cycle = WeedingCycle(ledger, name, field, plan, driver, wrist, capture, cfg, plants=plants,
                                 on_grasp=on_grasp).run()
    finally:
        driver.close()
    cdoc, rows = merge_with_previous(out_dir, cycle_document(cycle, plan), cycle.path.tolist(), t0, done + 1)
    write_cycle(out_dir, cdoc, rows)
    return cycle, t0


def run_weeding(scene_path: str | Path, out: str | Path, *, config_path: str | Path | None = None,
                settings: WeedingSettings | None = None, strategy: str = "optimised",
                ledger_url: str | None = None, run_name: str | None = None, field_name: str | None = None,
                gantry: str = "simulated", port: str | None = None, capture: Capture | None = None,
                video: bool = True, progress: Progress = no_progress,
                on_frame: Callable[[FrameResults], None] | None = None) -> WeedingResult:
    """Plan and (where a gantry and a wrist camera exist) run the weeding of one patch.

    Args:
        scene_path: A scene folder (``scene.json``; see :mod:`rowsight.io.weeding_scene`).
        out: The run folder.
        config_path: YAML with ``detector:`` (:class:`~rowsight.detect.rgbd.RGBDDetectorConfig`) and
            ``gantry:`` (:class:`~rowsight.act.weeding.GantryConfig`) keys (see ``configs/weeding.yaml``).
        settings: The same, already loaded (wins over *config_path*).
        strategy: Tour strategy: ``paper``, ``nearest``, ``optimised`` or ``exact``.
        ledger_url: Ledger (default ``sqlite:///OUT/ledger.db``); the same ledger and run name resume a run.
        run_name: Run name (default: the scene folder's name).
        field_name: The ledger's field (default ``patch/<scene name>``): one per patch.
        gantry: ``simulated`` (simulated scenes) or ``grbl`` (a GRBL controller on *port*).
        port: Serial port of the GRBL controller.
        capture: The wrist camera for a real gantry (``capture(T_gantry_camera) -> RGBDImage``).
        video: Write ``cycle.mp4``.
        progress: Called with ``(step, total)``.
        on_frame: A results sink (a bag, the live view) given the plan over the top image, then the gantry's
            state over the cycle (:mod:`rowsight.apps.weed_results`), after the cycle ran.

    Raises:
        InputError: A bad scene, config or combination (a real scene on the simulated gantry), one line.
    """
    from rowsight.apps.weed_report import write_weeding_sinks

    scene = read_scene(scene_path)
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    s = settings if settings is not None else load_weeding_settings(config_path)
    det_cfg = s.detector if s.detector_crop_set else replace(s.detector, crop=scene.crop)
    cfg = _wrist_config(scene, s.gantry)
    progress(0, 4)
    detector = RGBDPlantDetector(det_cfg)
    plants, perception_ms = _perceive(detector, scene)
    progress(1, 4)
    plans = compare_strategies(plants, cfg)
    if strategy not in plans:
        raise InputError("--strategy", f"one of {', '.join(plans)}", repr(strategy))
    plan = plans[strategy]
    estimates = {name: p.estimated_s for name, p in plans.items()}
    doc = plan_document(scene, plants, plan, cfg, estimates, perception_ms)
    files = [write_plan(out_dir, doc)]
    progress(2, 4)
    cycle, message, t0_s = None, "", 0.0
    driver, on_grasp = None, None
    if gantry == "simulated":
        if not scene.simulated:
            message = ("planned only: a real scene has no simulated wrist camera or world to pick from "
                       "(run it on the gantry with --gantry grbl)")
        else:
            from rowsight.sim.weeding import SimulatedPatch

            patch = SimulatedPatch.from_scene(scene)
            capture = patch.capture
            driver = SimulatedGantry(gantry=cfg)

            def on_grasp(_target: Any, xyz: tuple[float, float, float]) -> None:
                patch.pull(xyz, cfg.gripper_radius_m)
    else:
        if capture is None:
            raise InputError("--gantry", "a wrist camera for the real gantry (the Python API's capture=)",
                             "none: plan only with the simulated gantry, or pass capture")
        driver = create_gantry(gantry, gantry=cfg, **({"port": port} if port else {}))
    if driver is not None and capture is not None:
        if plan.path_problems:
            raise InputError(out_dir / "plan.json", "a plan whose path clears every crop keep-out",
                             plan.path_problems[0])
        wrist_detector = RGBDPlantDetector(replace(det_cfg, row_prior=False))
        wrist = DetectorWristCheck(wrist_detector, plan.keep_outs,
                                   min_grasp_above_soil_m=cfg.min_grasp_above_soil_m)
        cycle, t0_s = _run_cycle(out_dir, scene, plants, plan, cfg, driver, wrist, capture, on_grasp, ledger_url,
                           run_name, field_name)
        message = cycle.message
        files.append(out_dir / "cycle.json")
    progress(3, 4)
    files += write_weeding_sinks(out_dir, scene, plants, doc, cycle, video=video)
    if on_frame is not None:
        from rowsight.apps.weed_results import weeding_results

        for res in weeding_results(scene, plants, doc, cycle, t0_s):
            on_frame(res)
    progress(4, 4)
    crops = int(plants.is_crop.sum())
    return WeedingResult(out_dir, len(plants), crops, len(plants) - crops, len(plan.targets), len(plan.excluded),
                         strategy, estimates, perception_ms, cycle, message or "plan written", files)
