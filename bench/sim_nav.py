"""Closed-loop row following in simulated corridors: ``rowsight navigate --sim`` per seed, every controller.

For each seed (a field: layout, curvature, gaps, weeds, leaves hanging into the corridor, look, light, camera
height and pitch drawn from it) and controller, the CLI runs in a child process pinned to one CPU and drives
``--distance`` metres along the row; the robot's actuation slips, wobbles and pulls to one side (the shipped
``navigate.yaml``). Reported per run: lateral and heading RMSE of the **true** pose, interventions (|offset| >
0.2 m, a stalk touched, or standing still > 3 s in the row), the estimate's error against the truth, and the
time per frame of each stage beside the time the simulator takes to render the frame (not part of the robot's
budget) and the time to decode a PNG of it (the physical floor of reading a frame).

Seeds 100-109 are the tuning set; report seeds (default 0-9) were never tuned on.

    python bench/sim_nav.py --seeds 0-9 --distance 100 --json bench/results/sim_nav.json \
        --markdown bench/results/sim_nav.md
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import parse_sets, run_pinned, seeds_arg

CONTROLLERS = ("pure-pursuit", "mpc", "pid")
KEYS = ("distance_m", "lateral_rmse_m", "heading_rmse_deg", "interventions", "est_lateral_rmse_m",
        "est_heading_rmse_deg", "est_coverage", "max_abs_lateral_m", "lateral_p95_m", "min_clearance_m")


def one_run(seed: int, controller: str, distance: float, work: Path, cpu: int, video: bool,
            config: Path | None = None) -> dict[str, Any]:
    run = work / f"nav{seed}_{controller}"
    metrics = run / "metrics.json"
    cmd = [sys.executable, "-m", "rowsight", "navigate", "--sim", "--seed", str(seed), "--distance", str(distance),
           "--controller", controller, "--out", str(run), "--video" if video else "--no-video",
           *(["--config", str(config)] if config is not None else [])]
    t0 = time.perf_counter()
    run_pinned(cmd, cpu, f"seed {seed} {controller}")
    d = json.loads(metrics.read_text())
    row = {"seed": seed, "controller": controller, **{k: d.get(k) for k in KEYS},
           "ms": d.get("ms_per_frame_mean", {}), "frames": d.get("frames"), "wall_s": time.perf_counter() - t0}
    return row


def decode_ms(width_px: int = 640) -> float:
    """Median ms to decode one rendered 640x480 frame stored as PNG (one core)."""
    import cv2

    from rowsight.core.transforms import Pose2D
    from rowsight.sim.corridor import CorridorWorld

    cv2.setNumThreads(1)
    world = CorridorWorld.generate(0)
    png = cv2.imencode(".png", world.render(Pose2D(world.entrance_s_m + 3.0, 0.0, 0.0)).image_bgr)[1]
    times = []
    for _ in range(30):
        t0 = time.perf_counter()
        cv2.imdecode(png, cv2.IMREAD_COLOR)
        times.append(1000 * (time.perf_counter() - t0))
    return statistics.median(times)


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for c in sorted({r["controller"] for r in rows}):
        rs = [r for r in rows if r["controller"] == c]
        dist = sum(r["distance_m"] for r in rs)
        inter = sum(r["interventions"] for r in rs)
        pooled_lat = math.sqrt(sum(r["lateral_rmse_m"] ** 2 * r["frames"] for r in rs) / sum(r["frames"] for r in rs))
        pooled_head = math.sqrt(sum(r["heading_rmse_deg"] ** 2 * r["frames"] for r in rs)
                                / sum(r["frames"] for r in rs))
        stages = sorted({k for r in rs for k in r["ms"]})
        out[c] = {
            "runs": len(rs), "distance_m": dist, "interventions": inter,
            "distance_per_intervention_m": dist / inter if inter else dist,
            "lateral_rmse_m": {"pooled": pooled_lat, "worst": max(r["lateral_rmse_m"] for r in rs),
                               "median": statistics.median(r["lateral_rmse_m"] for r in rs),
                               "min": min(r["lateral_rmse_m"] for r in rs)},
            "heading_rmse_deg": {"pooled": pooled_head, "worst": max(r["heading_rmse_deg"] for r in rs),
                                 "median": statistics.median(r["heading_rmse_deg"] for r in rs),
                                 "min": min(r["heading_rmse_deg"] for r in rs)},
            "est_lateral_rmse_m_worst": max(r["est_lateral_rmse_m"] or 0 for r in rs),
            "est_heading_rmse_deg_worst": max(r["est_heading_rmse_deg"] or 0 for r in rs),
            "ms_median": {k: statistics.median(r["ms"][k] for r in rs if k in r["ms"]) for k in stages},
            "floors": {"lateral_rmse_m <= 0.05 (worst run)": max(r["lateral_rmse_m"] for r in rs) <= 0.05,
                       "no intervention over >= 1 km": inter == 0 and dist >= 1000.0},
        }
    return out


def markdown(rows: list[dict[str, Any]], summary: dict[str, Any], decode: float, command: str) -> str:
    lines = ["# Closed-loop row following in simulated corridors (report seeds, never tuned on)", "", f"`{command}`",
             "", "| seed | controller | m | lateral RMSE cm | heading RMSE ° | interventions | est. offset err cm | "
             "est. heading err ° | max |offset| cm | min clearance cm | ms/frame (vo / rows / obstruction) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ms = r["ms"]
        lines.append(
            f"| {r['seed']} | {r['controller']} | {r['distance_m']:.0f} | {100 * r['lateral_rmse_m']:.1f} | "
            f"{r['heading_rmse_deg']:.2f} | {r['interventions']} | {100 * (r['est_lateral_rmse_m'] or math.nan):.1f}"
            f" | {r['est_heading_rmse_deg'] or math.nan:.2f} | {100 * r['max_abs_lateral_m']:.1f} | "
            f"{100 * (r['min_clearance_m'] or math.nan):.1f} | {ms.get('vo', math.nan):.1f} / "
            f"{ms.get('rows', math.nan):.1f} / {ms.get('obstruction', math.nan):.1f} |")
    lines += ["", "| controller | km driven | interventions | m per intervention | lateral RMSE cm pooled / worst "
              "run | heading RMSE ° pooled / worst | floors met |", "|---|---|---|---|---|---|---|"]
    for c, s in summary.items():
        ok = all(s["floors"].values())
        lines.append(f"| {c} | {s['distance_m'] / 1000:.2f} | {s['interventions']} | "
                     f"{s['distance_per_intervention_m']:.0f}{'+' if not s['interventions'] else ''} | "
                     f"{100 * s['lateral_rmse_m']['pooled']:.1f} / {100 * s['lateral_rmse_m']['worst']:.1f} | "
                     f"{s['heading_rmse_deg']['pooled']:.2f} / {s['heading_rmse_deg']['worst']:.2f} | "
                     f"{'yes' if ok else '**no**'} |")
    first = next(iter(summary.values()))
    per = first["ms_median"]
    total = sum(v for k, v in per.items() if not k.startswith("render"))  # the robot's work, not the simulator's
    lines += ["", f"Mean ms per frame on one core (median over runs) ({next(iter(summary))}): "
              + ", ".join(f"{k} {v:.1f}" for k, v in per.items())
              + f" — {total:.1f} ms in all, {total / decode:.1f}× the {decode:.2f} ms it takes to decode the frame "
              f"as a 640×480 PNG on the same machine ({1000 / total:.0f} frames/s)."]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=seeds_arg, default=seeds_arg("0-9"))
    ap.add_argument("--distance", type=float, default=100.0)
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--jobs", type=int, default=2, help="Runs in parallel, each pinned to its own CPU.")
    ap.add_argument("--video", action="store_true")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="Navigator settings to override (YAML values), e.g. blocked_frames=3.")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path)
    args = ap.parse_args()
    work = Path(os.environ.get("TMPDIR", "/tmp")) / "sim_nav_runs"
    work.mkdir(parents=True, exist_ok=True)
    jobs = [(s, c) for c in args.controllers.split(",") for s in args.seeds]
    config = None
    if args.set:
        config = work / "navigator_settings.yaml"
        config.write_text(json.dumps({"navigator": parse_sets(args.set)}))  # JSON is YAML
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(one_run, s, c, args.distance, work, i % args.jobs, args.video, config)
                   for i, (s, c) in enumerate(jobs)]
        rows = []
        for f in futures:
            rows.append(f.result())
            print(json.dumps(rows[-1]), flush=True)
    summary = summarise(rows)
    decode = decode_ms()
    command = "python bench/sim_nav.py " + " ".join(sys.argv[1:])
    text = markdown(rows, summary, decode, command)
    print(text)
    if args.markdown:
        args.markdown.write_text(text + "\n")
    if args.json:
        args.json.write_text(json.dumps({"command": command, "rows": rows, "summary": summary,
                                         "decode_ms": decode}, indent=1))


if __name__ == "__main__":
    main()
