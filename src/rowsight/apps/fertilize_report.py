"""The fertilizing run's overlay, video and HTML report (sinks only: they draw what the run recorded)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from rowsight.io.strips_scene import StripsScene
from rowsight.viz.fertilize import draw_stop
from rowsight.viz.plots import bar_chart, line_chart
from rowsight.viz.report import HtmlReport
from rowsight.viz.video import VideoSink

if TYPE_CHECKING:
    from rowsight.apps.fertilize import FertilizeResult, StopRecord

OVERLAY_FILE, VIDEO_FILE, REPORT_FILE = "overlay.png", "fertilize.mp4", "report.html"


def _stop_overlay(scene: StripsScene, rec: StopRecord, fate: dict[int, str]) -> np.ndarray:
    img = scene.load(rec.index).rgb[:, :, ::-1].copy()
    T_robot_arm = scene.T_robot_arm
    paths = []
    if rec.result is not None:
        done = {o.plant_id for o in rec.result.outcomes if o.state == "sprayed"}
        paths = [T_robot_arm.apply(p.path.tip_xyz_m) for p in rec.result.plan.plants if p.target.plant_id in done]
    n_fert = sum(1 for pid in rec.run_ids if fate.get(pid) == "fertilized")
    hud = [f"stop {rec.index}: {len(rec.plants)} plants, {rec.characterize_ms:.0f} ms",
           f"fertilized here or before: {n_fert}"]
    return draw_stop(img, scene.camera, rec.plants, rec.run_ids, fate, paths, hud)


def _report(scene: StripsScene, result: FertilizeResult, plan_docs: list[dict[str, Any]],
            overlay: np.ndarray) -> HtmlReport:
    rep = HtmlReport(f"rowsight fertilize — {scene.path.name}")
    rep.paragraph(
        f"Scene {scene.path} ({'simulated' if scene.simulated else 'real'}), {result.frames} stops. "
        f"{result.plants_mapped} plants mapped; {result.fertilized} fertilized with {result.dose_ml:.1f} ml. "
        f"Circles: canopy radius on the soil (green cabbage green, red cabbage magenta, small ones lighter); "
        f"cyan ring: fertilized; red: the nozzle's circles; yellow: why a plant was not fertilized.")
    rep.images([(overlay, "the busiest stop")], width_px=900)
    rep.heading("Characterisation")
    ms = [r.characterize_ms for r in result.stops]
    if len(ms) > 1:
        rep.svg(line_chart({"characterisation": (list(range(len(ms))), ms)}, "time per stop", "stop", "ms"))
    counts = Counter(p.class_names[int(c)] for r in result.stops for p in [r.plants] for c in p.class_ids)
    if counts:
        rep.svg(bar_chart({k: float(v) for k, v in counts.items()}, "plant views by class", "views"))
    rep.paragraph(f"NDVI from {result.ndvi_source}; earlier multispectral pass: {result.registration}.")
    rep.heading("Fertilization")
    ex = result.excluded
    if ex:
        rep.svg(bar_chart({k: float(v) for k, v in ex.items()}, "plants not fertilized, by reason", "plants"))
    rows = []
    for stop in plan_docs:
        for o in stop["outcomes"]:
            rows.append([stop["stop"], o["plant_id"], o["state"], f"{o['dose_ml']:.1f}", o["reason"]])
    if rows:
        rep.table(["stop", "plant", "state", "dose (ml)", "reason"], rows)
    rep.paragraph(result.message)
    return rep


def write_fertilize_sinks(out_dir: Path, scene: StripsScene, result: FertilizeResult, video: bool = True,
                          plan_docs: list[dict[str, Any]] | None = None) -> list[Path]:
    """Write ``overlay.png``, ``fertilize.mp4`` (with *video*) and ``report.html``; returns the paths."""
    fate = result.fate
    files: list[Path] = []
    if not result.stops:
        return files
    busiest = max(result.stops, key=lambda r: (len(r.result.outcomes) if r.result else 0, len(r.plants)))
    overlay = _stop_overlay(scene, busiest, fate)
    cv2.imwrite(str(out_dir / OVERLAY_FILE), overlay)
    files.append(out_dir / OVERLAY_FILE)
    if video:
        with VideoSink(out_dir / VIDEO_FILE, fps=2.0, max_width_px=960) as sink:
            for rec in result.stops:
                sink.write(_stop_overlay(scene, rec, fate))
        files.append(out_dir / VIDEO_FILE)
    _report(scene, result, plan_docs or [], overlay).write(out_dir / REPORT_FILE)
    files.append(out_dir / REPORT_FILE)
    return files
