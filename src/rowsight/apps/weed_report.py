"""The weeding run's picture, video and HTML report (sinks only: they draw what the plan and the cycle recorded)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from rowsight.act.weeding import CycleResult
from rowsight.core.plants import Plants
from rowsight.io.weeding_scene import WeedingScene
from rowsight.viz.plots import bar_chart
from rowsight.viz.report import HtmlReport
from rowsight.viz.video import VideoSink
from rowsight.viz.weeding import cycle_frames, draw_plan

OVERLAY_FILE, VIDEO_FILE, REPORT_FILE = "overlay.png", "cycle.mp4", "report.html"


def _report(scene: WeedingScene, plants: Plants, doc: dict[str, Any], cycle: CycleResult | None,
            overlay: np.ndarray) -> HtmlReport:
    rep = HtmlReport(f"rowsight weed — {scene.path.name}")
    crops = int(plants.is_crop.sum())
    rep.paragraph(f"Scene {scene.path} (crop: {scene.crop}; {'simulated' if scene.simulated else 'real'}). "
                  f"{len(plants)} plants found in {doc['perception_ms']:.0f} ms: {crops} crops, "
                  f"{len(plants) - crops} weeds. Boxes: crops red, weeds green, excluded weeds yellow; red outlines: "
                  "crop keep-out volumes at their top; numbers: pick order; squares: drop bins.")
    rep.images([(overlay, "plan over the top camera's image")], width_px=900)
    rep.heading("Plan")
    rep.svg(bar_chart({k: float(v) for k, v in doc["estimated_s"].items()}, "estimated patch time by strategy",
                      "s"))
    reasons = Counter(e["code"] for e in doc["excluded"])
    rep.table(["weeds to pick", "excluded", *(f"excluded: {k}" for k in reasons)],
              [[len(doc["targets"]), len(doc["excluded"]), *reasons.values()]])
    if doc["excluded"]:
        rep.table(["plant", "why not picked"], [[e["plant_id"], e["reason"]] for e in doc["excluded"]])
    rep.heading("Plants")
    rep.table(["plant", "class", "P(crop)", "x (m)", "y (m)", "height (mm)", "max diameter (mm)"],
              [[p["plant_id"], p["class"], p["p_crop"], p["xyz_m"][0], p["xyz_m"][1],
                "—" if p["height_m"] is None else f"{1000 * p['height_m']:.0f}",
                "—" if p["max_diameter_m"] is None else f"{1000 * p['max_diameter_m']:.0f}"] for p in doc["plants"]])
    if cycle is not None:
        rep.heading("Cycle")
        rep.paragraph(f"{cycle.picked} picked, {cycle.skipped} skipped, {cycle.failed} failed in "
                      f"{cycle.total_time_s:.1f} s of gantry time ({cycle.weeds_per_min:.1f} weeds/min). "
                      f"{cycle.message}")
        states = Counter(str(o.state) for o in cycle.outcomes)
        rep.svg(bar_chart(dict(states), "targets by final state", "targets"))
        rep.table(["plant", "state", "wrist camera", "refined (mm)", "reason"],
                  [[o.plant_id, str(o.state), "—" if o.wrist is None else o.wrist.kind, f"{1000 * o.refine_m:.0f}",
                    o.reason] for o in cycle.outcomes])
    return rep


def write_weeding_sinks(out_dir: Path, scene: WeedingScene, plants: Plants, doc: dict[str, Any],
                        cycle: CycleResult | None, video: bool = True) -> list[Path]:
    """Write ``overlay.png``, ``cycle.mp4`` (with a cycle and *video*) and ``report.html``; returns the paths."""
    overlay = draw_plan(scene.top.bgr, scene.top.camera, plants, doc)
    files = [out_dir / OVERLAY_FILE]
    cv2.imwrite(str(files[0]), overlay)
    if cycle is not None and video and len(cycle.path):
        grasps = [{"xyz_m": [g.x_m, g.y_m, g.z_m], "t_s": g.t_s} for g in cycle.grasps]
        with VideoSink(out_dir / VIDEO_FILE, fps=10.0, max_width_px=960) as sink:
            for frame in cycle_frames(overlay, scene.top.camera, cycle.path, grasps, fps=10.0, speedup=4.0):
                sink.write(frame)
        files.append(out_dir / VIDEO_FILE)
    _report(scene, plants, doc, cycle, overlay).write(out_dir / REPORT_FILE)
    files.append(out_dir / REPORT_FILE)
    return files
