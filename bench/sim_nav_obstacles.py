"""Does the navigator stop for an obstacle? Closed loop through simulated corridors that each hold one.

The closed-loop bench (``sim_nav.py``) drives corridors without obstacles, so it can only count false stops.
Here every corridor holds one blocking obstacle (a crate standing on the soil or a stalk lodged across the
corridor, drawn by the simulator) somewhere in a short row, and ``rowsight navigate --sim`` (one pinned core,
the shipped config with only the obstruction check and the obstacle switched) drives to the row's end. From the
run's ``nav.csv`` and the simulator's truth, per run:

- **stopped**: the robot stood still in front of the obstacle (the supervisor's "stuck" intervention, every
  stalk and the obstacle clear of its footprint), with the clearance it kept;
- **hit**: its footprint touched the obstacle first (the supervisor then lifts it past);
- **false stops**: it stood still more than ``--false-gap`` metres before the obstacle, or after it (not
  counting the last 1.5 m of the row, where the rows end).

Seeds 100-109 are the tuning set; report seeds (default 0-19) were never tuned on.

    python bench/sim_nav_obstacles.py --seeds 0-19 --detectors forest,segnet \
        --json bench/results/sim_nav_obstacles.json --markdown bench/results/sim_nav_obstacles.md
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit, parse_sets, run_pinned, seeds_arg

ROW_M = 20.0  # a short row: the obstacle stands 3-17 m in


def _config(work: Path, detector: str, blocked_frames: int | None, settings: dict[str, Any] | None = None) -> Path:
    nav = {"obstruction": detector, **({"blocked_frames": blocked_frames} if blocked_frames else {}),
           **(settings or {})}
    doc = {"navigator": nav, "corridor": {"obstacle_probability": 1.0, "row_length_m": [ROW_M, ROW_M]}}
    tag = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:8] if settings else ""
    path = work / f"{detector}_{blocked_frames or 'shipped'}{'_' + tag if tag else ''}.yaml"
    path.write_text(json.dumps(doc))  # JSON is YAML
    return path


def classify(rows: list[dict[str, str]], s_m: list[float], obstacle_s_m: float, false_gap_m: float,
             exit_s_m: float = float("inf"), end_m: float = 1.5) -> dict[str, Any]:
    """The run's outcome at the obstacle from its interventions (``nav.csv`` rows and their arc lengths); a
    stop within *end_m* of the row's exit (*exit_s_m*) is the row ending, not a false stop."""
    outcome, clearance, false_stops = "not reached", None, 0
    for row, s in zip(rows, s_m, strict=True):
        if float(row["intervention"]) <= 0 or s >= exit_s_m - end_m:
            continue
        gap = obstacle_s_m - s  # robot centre to the obstacle's centre along the row
        touching = float(row["clearance_m"]) < 0
        at_obstacle = -0.5 <= gap <= false_gap_m
        if at_obstacle and outcome == "not reached":
            outcome = "hit" if touching else "stopped"
            clearance = float(row["clearance_m"])
        elif not at_obstacle and not touching:
            false_stops += 1
    return {"outcome": outcome, "clearance_m": clearance, "false_stops": false_stops}


def one_run(seed: int, detector: str, cfg: Path, work: Path, cpu: int, false_gap_m: float) -> dict[str, Any]:
    from rowsight.apps.navigate import sim_world
    from rowsight.apps.navigate_config import load_navigate_settings

    run = work / f"obs{seed}_{detector}"
    cmd = [sys.executable, "-m", "rowsight", "navigate", "--sim", "--seed", str(seed), "--distance", str(2 * ROW_M),
           "--config", str(cfg), "--out", str(run), "--no-video"]
    run_pinned(cmd, cpu, f"seed {seed} {detector}")
    settings = load_navigate_settings(cfg)
    world = sim_world(seed, 2 * ROW_M, settings.corridor, settings.run.width_px)
    with open(run / "nav.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    xy = [[float(r["x_m"]), float(r["y_m"])] for r in rows]
    s_m = [float(v) for v in world.line.locate(xy)[0]] if xy else []
    obs = world.obstacle
    res = classify(rows, s_m, float(obs.s_m), false_gap_m, float(world.exit_s_m))
    return {"seed": seed, "detector": detector, "obstacle": obs.kind, "obstacle_s_m": float(obs.s_m), **res}


def markdown(rows: list[dict[str, Any]], command: str, detectors: list[str]) -> str:
    lines = ["# Stopping for an obstacle in simulated corridors (closed loop)", "", f"`{command}`", "",
             "| seed | obstacle | " + " | ".join(detectors) + " |", "|---|---|" + "---|" * len(detectors)]
    by = {(r["seed"], r["detector"]): r for r in rows}
    for seed in sorted({r["seed"] for r in rows}):
        first = by[(seed, detectors[0])]
        cells = []
        for d in detectors:
            r = by[(seed, d)]
            c = "" if r["clearance_m"] is None else f" ({100 * r['clearance_m']:.0f} cm)"
            cells.append(f"{r['outcome']}{c}" + (f", {r['false_stops']} false stop(s)" if r["false_stops"] else ""))
        lines.append(f"| {seed} | {first['obstacle']} | " + " | ".join(cells) + " |")
    lines += ["", "| detector | stopped | hit | not reached | false stops |", "|---|---|---|---|---|"]
    for d in detectors:
        rs = [r for r in rows if r["detector"] == d]
        n = {k: sum(r["outcome"] == k for r in rs) for k in ("stopped", "hit", "not reached")}
        false = sum(r["false_stops"] for r in rs)
        lines.append(f"| {d} | {n['stopped']} | {n['hit']} | {n['not reached']} | {false} |")
    lines += ["", "Clearance in brackets: the gap the robot's footprint kept when it stopped (negative: the contact)."]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=seeds_arg, default=seeds_arg("0-19"))
    ap.add_argument("--detectors", default="forest,segnet", help="Obstruction checks to compare (comma-separated).")
    ap.add_argument("--blocked-frames", type=int, default=None, help="Override the navigator's blocked_frames.")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="Navigator settings to override (YAML values), e.g. blocked_frames=3.")
    ap.add_argument("--false-gap", type=float, default=3.0, help="A stop further than this before it is false (m).")
    ap.add_argument("--jobs", type=int, default=2, help="Runs in parallel, each pinned to its own CPU.")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path)
    args = ap.parse_args()
    work = Path(os.environ.get("TMPDIR", "/tmp")) / "sim_nav_obstacles"
    work.mkdir(parents=True, exist_ok=True)
    detectors = [d.strip() for d in args.detectors.split(",") if d.strip()]
    cfgs = {d: _config(work, d, args.blocked_frames, parse_sets(args.set)) for d in detectors}
    jobs = [(s, d) for s in args.seeds for d in detectors]
    with ThreadPoolExecutor(max_workers=max(args.jobs, 1)) as pool:
        rows = list(pool.map(lambda ij: one_run(ij[1][0], ij[1][1], cfgs[ij[1][1]], work, ij[0] % max(args.jobs, 1),
                                                args.false_gap), enumerate(jobs)))
    command = "python bench/sim_nav_obstacles.py " + " ".join(sys.argv[1:])
    emit(markdown(rows, command, detectors), args.markdown, args.json, {"runs": rows})


if __name__ == "__main__":
    main()
