"""The whole fertilizing pipeline on simulated strips: ``rowsight fertilize`` (the CLI, one core) then the scores.

For each seed: render a strips scene (``rowsight simulate strips``; camera height, pitch, roll, distortion,
palettes, plant shapes and light drawn from the seed), run the CLI in a child process pinned to one CPU
with ``--threads 1``, score the run against the scene's ground truth (``rowsight eval fertilize``). The
tables give per-seed rows, then the worst seed and the spread of every floor metric. Speed is the run's
own characterisation time per frame beside the time to decode the same frames' images (PNG colour, red,
NIR and depth) on the same core in the same process: the physical floor of reading the data.

Seeds 100-119 are the tuning set (characterizer settings, the NDVI threshold); report seeds (default 0-29)
were never tuned on.

    python bench/sim_fertilize.py --seeds 0-29 --scenes /tmp/fscenes --repeats 3 \
        --json bench/results/sim_fertilize.json --markdown bench/results/sim_fertilize.md

``--repeats N`` runs the CLI N times per seed and reports the fastest run's time per frame (every run must
score the same; the first runs' times are given beside): on a shared machine other load slows single runs
by up to 1.8× (seed 26 took 84 ms per frame in one report run, 47 ms in a quiet one).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import cv2

from rowsight.apps.simulate import simulate_strips_scene
from rowsight.eval.fertilize import FLOORS, evaluate_fertilize
from rowsight.io.fertilize_run import read_fertilize_run
from rowsight.io.strips_scene import read_strips_scene

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import seeds_arg

KEYS = ("class_accuracy", "e_R_pct", "e_X_pct", "e_Y_pct", "ms_per_frame", "recall", "precision",
        "e_R_pct_p90", "e_R_mm", "e_X_mm", "e_Y_mm", "radius_sd_coverage", "cli_ms_per_frame")


def _one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


def decode_ms(scene_dir: Path) -> float:
    """Median ms to decode one frame's images (colour, bands, depth) on one core with OpenCV."""
    cv2.setNumThreads(1)
    scene = read_strips_scene(scene_dir)
    times = []
    for k in range(len(scene.frames)):
        t0 = time.perf_counter()
        scene.load(k)
        times.append(1000 * (time.perf_counter() - t0))
    return statistics.median(times)


def _cli_run(seed: int, scene: Path, run: Path, ndvi: str) -> float:
    """One fresh ``rowsight fertilize`` run of *scene* into *run*, pinned to one core; its wall time (s)."""
    if run.exists():
        shutil.rmtree(run)  # a fresh run: an earlier one there would be resumed from its ledger
    cmd = [sys.executable, "-m", "rowsight", "fertilize", str(scene), "--out", str(run), "--threads", "1",
           "--no-video", "--ndvi", ndvi]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=_one_core, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"seed {seed}: {' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
    return wall


def one_seed(seed: int, scenes: Path, work: Path, frames: int, depth: bool, ndvi: str,
             repeats: int = 1) -> dict[str, Any]:
    scene = scenes / f"strips{seed}{'' if depth else '_nodepth'}"
    if not (scene / "scene.json").is_file():
        simulate_strips_scene(scene, seed=seed, frames=frames, depth=depth)
    run = work / f"run{seed}"
    wall = _cli_run(seed, scene, run, ndvi)
    ev = evaluate_fertilize(read_strips_scene(scene), read_fertilize_run(run))
    d = ev.to_dict()
    # repeated runs time the same work again (the run is deterministic: the scores must not move); the
    # fastest is the least disturbed by the other load on a shared machine
    ms_runs = [d["ms_per_frame"]]
    for _ in range(repeats - 1):
        _cli_run(seed, scene, run, ndvi)
        again = evaluate_fertilize(read_strips_scene(scene), read_fertilize_run(run)).to_dict()
        moved = [k for k in KEYS if "ms" not in k and again[k] != d[k]]
        if moved:
            raise SystemExit(f"seed {seed}: a repeated run scored differently ({', '.join(moved)})")
        ms_runs.append(again["ms_per_frame"])
    d["ms_per_frame"] = min(ms_runs)
    row: dict[str, Any] = {"seed": seed, **{k: d[k] for k in KEYS}, "plant_views": ev.plant_views,
                           "plants_needing": ev.plants_needing, "plants_needing_treated": ev.plants_needing_treated,
                           "plants_treated_not_needing": ev.plants_treated_not_needing,
                           "treated_twice": ev.treated_twice, "needed_ml": ev.needed_ml, "applied_ml": ev.applied_ml,
                           "cli_wall_s": wall, "frames": len(read_strips_scene(scene).frames),
                           "ms_per_frame_runs": ms_runs}
    _one_core()
    row["decode_ms"] = decode_ms(scene)
    row["ms_vs_decode"] = row["ms_per_frame"] / row["decode_ms"] if row["decode_ms"] else float("nan")
    return row


def worst(values: list[float], key: str) -> float:
    op = FLOORS.get(key, (">=", 0))[0] if key in FLOORS else (">=" if key in ("recall", "precision") else "<")
    return min(values) if op == ">=" else max(values)


def pooled(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Every view of every seed together: accuracy over all views, eq. 2 errors over all matched views.

    Per seed, ``e_K_mm`` is the mean |ΔK| over its matched views and ``e_K_pct`` = 100·Σ|ΔK|/Σ|K|, so
    Σ|ΔK| = n·e_K_mm and Σ|K| = n·e_K_mm / (e_K_pct / 100) (n = matched views = recall · views)."""
    views = sum(r["plant_views"] for r in rows)
    out = {"class_accuracy": sum(r["class_accuracy"] * r["plant_views"] for r in rows) / views}
    for k in ("R", "X", "Y"):
        num = den = 0.0
        for r in rows:
            n = r["recall"] * r["plant_views"]
            if r[f"e_{k}_pct"]:
                num += n * r[f"e_{k}_mm"]
                den += n * r[f"e_{k}_mm"] / (r[f"e_{k}_pct"] / 100.0)
        out[f"e_{k}_pct"] = 100.0 * num / den if den else float("nan")
    out["ms_per_frame"] = statistics.median(r["ms_per_frame"] for r in rows)
    return out


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k in (*KEYS, "decode_ms", "ms_vs_decode"):
        vals = [r[k] for r in rows if r[k] is not None]
        if vals:
            out[k] = {"worst": worst(vals, k), "median": statistics.median(vals), "min": min(vals), "max": max(vals)}
    out["floors"] = {k: (op, b, out[k]["worst"], bool(out[k]["worst"] >= b if op == ">=" else out[k]["worst"] < b))
                     for k, (op, b) in FLOORS.items() if k in out}
    out["pooled"] = pooled(rows)
    out["treated_twice"] = sum(r["treated_twice"] for r in rows)
    need = sum(r["plants_needing"] for r in rows)
    out["needing_treated_pct"] = 100 * sum(r["plants_needing_treated"] for r in rows) / need if need else None
    out["treated_not_needing"] = sum(r["plants_treated_not_needing"] for r in rows)
    ml = sum(r["needed_ml"] for r in rows)
    out["applied_vs_needed_pct"] = 100 * sum(r["applied_ml"] for r in rows) / ml if ml else None
    return out


def markdown(rows: list[dict[str, Any]], summary: dict[str, Any], command: str) -> str:
    lines = ["# The fertilizing pipeline on simulated strips (report seeds, never tuned on)", "", f"`{command}`", "",
             "| seed | views | class acc. | e_R % | e_X % | e_Y % | R / X / Y mm | ms/frame | decode ms | "
             "needing treated | treated w/o need |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['seed']} | {r['plant_views']} | {r['class_accuracy']:.3f} | {r['e_R_pct']:.2f} | "
                     f"{r['e_X_pct']:.2f} | {r['e_Y_pct']:.2f} | {r['e_R_mm']:.1f} / {r['e_X_mm']:.1f} / "
                     f"{r['e_Y_mm']:.1f} | {r['ms_per_frame']:.1f} | {r['decode_ms']:.1f} | "
                     f"{r['plants_needing_treated']}/{r['plants_needing']} | {r['plants_treated_not_needing']} |")
    lines += ["", "| metric | floor | worst seed | median | range | pooled | met (worst seed) |",
              "|---|---|---|---|---|---|---|"]
    for k, (op, b, w, ok) in summary["floors"].items():
        s = summary[k]
        lines.append(f"| {k} | {op} {b:g} | {w:.3f} | {s['median']:.3f} | {s['min']:.3f}–{s['max']:.3f} | "
                     f"{summary['pooled'][k]:.3f} | {'yes' if ok else '**no**'} |")
    r = summary["ms_vs_decode"]
    runs = max(len(row.get("ms_per_frame_runs", [0])) for row in rows)
    if runs > 1:
        first = [row["ms_per_frame_runs"][0] for row in rows]
        lines += ["", f"ms/frame: the fastest of {runs} identical CLI runs per seed (the scores of every run agree). "
                  f"The first runs alone: median {statistics.median(first):.1f}, worst {max(first):.1f} ms; the "
                  f"largest spread between one seed's runs: "
                  f"{max(max(x['ms_per_frame_runs']) / min(x['ms_per_frame_runs']) for x in rows):.2f}×."]
    lines += ["", f"Characterisation per frame is {r['median']:.1f}× (worst {r['worst']:.1f}×) the time to decode the "
              f"frame's images on the same core. Plants treated twice: {summary['treated_twice']}. Plants needing "
              f"fertilizer that were treated: {summary['needing_treated_pct']:.1f} %; treated without need: "
              f"{summary['treated_not_needing']}; fertilizer applied vs needed: "
              f"{summary['applied_vs_needed_pct']:.1f} %."]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=seeds_arg, default=seeds_arg("0-29"))
    ap.add_argument("--scenes", type=Path, default=Path("/tmp/fscenes"), help="Scene cache folder.")
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--no-depth", action="store_true", help="Scenes without depth (the RGB-only geometry).")
    ap.add_argument("--ndvi", default="auto", help="auto, bands or map.")
    ap.add_argument("--repeats", type=int, default=1,
                    help="CLI runs per seed; ms_per_frame is the fastest run's (the others are listed).")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path)
    args = ap.parse_args()
    work = Path(os.environ.get("TMPDIR", "/tmp")) / "sim_fertilize_runs"
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    for seed in args.seeds:
        rows.append(one_seed(seed, args.scenes, work, args.frames, not args.no_depth, args.ndvi, args.repeats))
        print(json.dumps(rows[-1]), flush=True)
    summary = summarise(rows)
    command = "python bench/sim_fertilize.py " + " ".join(sys.argv[1:])
    text = markdown(rows, summary, command)
    print(text)
    if args.markdown:
        args.markdown.write_text(text + "\n")
    if args.json:
        args.json.write_text(json.dumps({"command": command, "rows": rows, "summary": summary}, indent=1))


if __name__ == "__main__":
    main()
