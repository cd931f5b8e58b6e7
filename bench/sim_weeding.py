"""The whole weeding pipeline on simulated patches: ``rowsight weed`` then ``rowsight eval weeding``, per seed.

For each seed: render a patch (``rowsight simulate weeding``), run the app (perception, plan, cycle on the
simulated gantry with the simulator's wrist camera), score it against the patch's ground truth. The tables give
per-seed rows, then the worst seed and the spread of every floor metric, and the planned patch time of each
tour strategy on the same targets (the plan's estimate equals the simulated gantry's clock).

Seeds 100-109 are the tuning set of the app's settings; report seeds (default 0-29) were never tuned on.

    python bench/sim_weeding.py --seeds 0-29 --json bench/results/sim_weeding.json \
        --markdown bench/results/sim_weeding.md
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from rowsight.apps.simulate import simulate_weeding_scene
from rowsight.apps.weed import run_weeding
from rowsight.eval.weeding import FLOORS, evaluate_weeding

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import seeds_arg

KEYS = ("plants_detected_pct", "crops_identified_pct", "weeds_identified_pct", "weed_overestimation_pct",
        "weeds_picked_pct", "weeds_picked_reachable_pct", "crops_damaged_pct", "weeds_per_min")


def one_seed(seed: int, work: Path, strategy: str) -> dict[str, Any]:
    scene, run = work / f"scene{seed}", work / f"run{seed}"
    for old in (scene, run):  # a fresh run: an earlier one there would be resumed from its ledger
        if old.exists():
            shutil.rmtree(old)
    simulate_weeding_scene(scene, seed=seed)
    t0 = time.perf_counter()
    res = run_weeding(scene, run, strategy=strategy, video=False)
    wall = time.perf_counter() - t0
    ev = evaluate_weeding(scene, run)
    row: dict[str, Any] = {"seed": seed, **{k: getattr(ev, k) for k in KEYS}, "crops": ev.crops, "weeds": ev.weeds,
                           "weeds_picked": ev.weeds_picked, "crops_damaged": ev.crops_damaged,
                           "weed_detections": ev.weed_detections, "grasps": ev.grasps, "cycle_s": ev.cycle_s,
                           "targets": res.targets, "excluded": res.excluded, "perception_ms": res.perception_ms,
                           "app_wall_s": wall, "estimated_s": res.estimated_s}
    return row


def worst(values: list[float], key: str) -> float:
    op = FLOORS.get(key, (">=", 0))[0]
    if key in ("weed_overestimation_pct",):
        return max(values, key=abs)
    return max(values) if op == "<=" else min(values)


def pooled(rows: list[dict[str, Any]]) -> dict[str, float]:
    weeds = sum(r["weeds"] for r in rows)
    crops = sum(r["crops"] for r in rows)
    minutes = sum(r["cycle_s"] for r in rows) / 60.0
    return {
        "weeds_picked_pct": 100.0 * sum(r["weeds_picked"] for r in rows) / weeds,
        "crops_damaged_pct": 100.0 * sum(r["crops_damaged"] for r in rows) / crops,
        "weed_overestimation_pct": 100.0 * (sum(r["weed_detections"] for r in rows) - weeds) / weeds,
        "weeds_per_min": sum(r["weeds_picked"] for r in rows) / minutes if minutes else float("nan"),
    }


def markdown(rows: list[dict[str, Any]], summary: dict[str, Any], command: str) -> str:
    lines = ["# The weeding pipeline on simulated patches (report seeds, never tuned on)", "", f"`{command}`", "",
             "Each seed: `rowsight simulate weeding --seed N`, `rowsight weed` (simulated gantry, paper 002 "
             "kinematics: 0.5 m/s x/y), `rowsight eval weeding`. Weeds picked is over every weed in the workspace; "
             "'reachable' leaves out weeds lower than the gripper's minimum plant height.", "",
             "| metric | floor | worst seed | median | min–max | pooled |", "|---|---|---|---|---|---|"]
    for key in KEYS:
        vals = [r[key] for r in rows]
        floor = FLOORS.get(key)
        f = f"{floor[0]} {floor[1]:g}" if floor else ""
        pool = summary["pooled"].get(key)
        lines.append(f"| {key} | {f} | {worst(vals, key):.1f} | {statistics.median(vals):.1f} | "
                     f"{min(vals):.1f}–{max(vals):.1f} | {'' if pool is None else f'{pool:.1f}'} |")
    lines += ["", "Planned patch time by tour strategy (same targets; seconds, median over seeds with targets):", ""]
    for name, med in summary["strategy_median_s"].items():
        lines.append(f"- {name}: {med:.1f} s")
    lines += ["", "| seed | crops | weeds | detected % | weed id % | over-est. % | targets | excluded | picked % | "
              "reachable picked % | crops damaged | weeds/min | perception ms |", "|" + "---|" * 13]
    for r in rows:
        lines.append(f"| {r['seed']} | {r['crops']} | {r['weeds']} | {r['plants_detected_pct']:.0f} | "
                     f"{r['weeds_identified_pct']:.0f} | {r['weed_overestimation_pct']:+.0f} | {r['targets']} | "
                     f"{r['excluded']} | {r['weeds_picked_pct']:.0f} | {r['weeds_picked_reachable_pct']:.0f} | "
                     f"{r['crops_damaged']} | {r['weeds_per_min']:.1f} | {r['perception_ms']:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=seeds_arg, default=seeds_arg("0-29"))
    ap.add_argument("--strategy", default="optimised")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path)
    ap.add_argument("--work", type=Path, help="Keep scenes and runs here (default: a temporary folder).")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work or Path(tmp)
        rows = []
        for seed in args.seeds:
            rows.append(one_seed(seed, work, args.strategy))
            r = rows[-1]
            print(f"seed {seed}: picked {r['weeds_picked_pct']:.0f} %, damaged {r['crops_damaged']}, "
                  f"over-est {r['weed_overestimation_pct']:+.0f} %, {r['weeds_per_min']:.1f} weeds/min", flush=True)
    strat = {name: statistics.median([r["estimated_s"][name] for r in rows if r["targets"]] or [0.0])
             for name in rows[0]["estimated_s"]}
    summary = {"seeds": args.seeds, "strategy": args.strategy, "pooled": pooled(rows),
               "worst": {k: worst([r[k] for r in rows], k) for k in KEYS}, "strategy_median_s": strat}
    command = "python bench/sim_weeding.py " + " ".join(sys.argv[1:] if argv is None else argv)
    if args.json:
        args.json.write_text(json.dumps({"summary": summary, "rows": rows}, indent=1))
    if args.markdown:
        args.markdown.write_text(markdown(rows, summary, command))
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
