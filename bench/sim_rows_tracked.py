"""Heading and offset through whole simulated drives: ``rowsight rows SEQ/rgb --camera SEQ/calib.yaml OUT.csv``.

For each seed a corridor drive is rendered (``rowsight simulate corridor``: layout, curvature, gaps, weeds, hanging
leaves, an obstacle in a quarter of them, look, light, camera height and pitch drawn from the seed; the driven path
weaves ±0.12 m and ±8° with pitch and roll vibration), then the CLI runs on it in a child process pinned to one
CPU — tracked over time (the default: each frame's measurement fused with visual odometry in the row filter) and
``--per-frame`` (each frame alone) — and ``rowsight eval rows`` scores both against the sequence's ``truth.csv``
over the in-row frames.

Seeds 100-119 are the tuning set; report seeds (default 0-29) were never tuned on.

    python bench/sim_rows_tracked.py --seeds 0-29 --json bench/results/sim_rows_tracked.json \
        --markdown bench/results/sim_rows_tracked.md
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

from _common import run_pinned, seeds_arg

MODES = {"tracked": [], "per-frame": ["--per-frame"]}


def one_seed(seed: int, frames: int, work: Path, cpu: int, detector: str) -> dict[str, Any]:
    from rowsight.eval.row_estimates import evaluate_row_estimates
    from rowsight.io.row_table import read_row_table

    seq = work / f"seq{seed}"
    if not (seq / "truth.csv").is_file():
        run_pinned([sys.executable, "-m", "rowsight", "simulate", "corridor", "--seed", str(seed),
                    "--frames", str(frames), "--out", str(seq)], cpu)
    meta = json.loads((seq / "scene.json").read_text())
    fps = meta["fps"]
    row: dict[str, Any] = {"seed": seed, "frames": frames, "camera_height_m": meta.get("camera_height_m"),
                           "camera_pitch_deg": meta.get("camera_pitch_deg"), "obstacle": bool(meta.get("obstacle"))}
    for mode, flags in MODES.items():
        out = work / f"rows{seed}_{mode}.csv"
        t0 = time.perf_counter()
        run_pinned([sys.executable, "-m", "rowsight", "rows", str(seq / "rgb"), "--camera", str(seq / "calib.yaml"),
                    "--fps", str(fps), "--detector", detector, *flags, "--out", str(out)], cpu)
        wall = time.perf_counter() - t0
        m = evaluate_row_estimates(read_row_table(out), read_row_table(seq / "truth.csv"))
        row[mode] = {**m.as_dict(), "wall_s": wall}
    return row


def _stats(vals: list[float]) -> dict[str, float]:
    v = [x for x in vals if math.isfinite(x)]
    if not v:
        return {"worst": math.nan, "median": math.nan, "min": math.nan, "sd": math.nan}
    return {"worst": max(v), "median": statistics.median(v), "min": min(v),
            "sd": statistics.pstdev(v) if len(v) > 1 else 0.0}


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for mode in MODES:
        ms = [r[mode] for r in rows]
        n = sum(m["scored"] for m in ms)
        no = sum(m["offset_scored"] for m in ms)
        pooled_h = math.sqrt(sum(m["heading_rmse_deg"] ** 2 * m["scored"] for m in ms if m["scored"]) / max(n, 1))
        pooled_o = math.sqrt(sum(m["offset_rmse_m"] ** 2 * m["offset_scored"] for m in ms if m["offset_scored"])
                             / max(no, 1))
        lost = sum(m["lost_in_row"] for m in ms) / max(sum(m["in_row"] for m in ms), 1)
        out[mode] = {"heading_rmse_deg": {"pooled": pooled_h, **_stats([m["heading_rmse_deg"] for m in ms])},
                     "offset_rmse_m": {"pooled": pooled_o, **_stats([m["offset_rmse_m"] for m in ms])},
                     "lost_fraction": {"pooled": lost, **_stats([m["lost_fraction"] for m in ms])},
                     "floors": {"heading_rmse_deg <= 2 (pooled)": pooled_h <= 2.0,
                                "offset_rmse_m <= 0.05 (pooled)": pooled_o <= 0.05,
                                "heading <= 2 (worst seed)": _stats([m["heading_rmse_deg"] for m in ms])["worst"]
                                <= 2.0,
                                "offset <= 0.05 (worst seed)": _stats([m["offset_rmse_m"] for m in ms])["worst"]
                                <= 0.05}}
    return out


def markdown(rows: list[dict[str, Any]], summary: dict[str, Any], command: str) -> str:
    lines = ["# Heading and offset through simulated corridor drives (report seeds, never tuned on)", "",
             f"`{command}`", "", "| seed | camera h m / pitch ° | obstacle | tracked: heading ° / offset cm / lost % | "
             "per frame: heading ° / offset cm / lost % |", "|---|---|---|---|---|"]
    for r in rows:
        cells = []
        for mode in MODES:
            m = r[mode]
            cells.append(f"{m['heading_rmse_deg']:.2f} / {100 * m['offset_rmse_m']:.1f} / "
                         f"{100 * m['lost_fraction']:.1f}")
        lines.append(f"| {r['seed']} | {r['camera_height_m']:.2f} / {r['camera_pitch_deg']:.1f} | "
                     f"{'yes' if r['obstacle'] else ''} | {cells[0]} | {cells[1]} |")
    lines += ["", "| mode | heading RMSE ° pooled / median / worst seed (sd) | offset RMSE cm pooled / median / worst "
              "(sd) | in-row frames lost, pooled / worst seed |", "|---|---|---|---|"]
    for mode, s in summary.items():
        h, o, lo = s["heading_rmse_deg"], s["offset_rmse_m"], s["lost_fraction"]
        lines.append(f"| {mode} | {h['pooled']:.2f} / {h['median']:.2f} / {h['worst']:.2f} ({h['sd']:.2f}) | "
                     f"{100 * o['pooled']:.1f} / {100 * o['median']:.1f} / {100 * o['worst']:.1f} "
                     f"({100 * o['sd']:.1f}) | {100 * lo['pooled']:.1f} % / {100 * lo['worst']:.1f} % |")
    lines += ["", "Errors count the in-row frames an estimate did not call lost; the frames it called lost are "
              "counted beside them (floors: heading ≤ 2°, offset ≤ 5 cm)."]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=seeds_arg, default=seeds_arg("0-29"))
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--detector", default="corridor")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--work", type=Path, default=Path(os.environ.get("TMPDIR", "/tmp")) / "sim_rows_tracked")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path)
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(one_seed, s, args.frames, args.work, i % args.jobs, args.detector)
                   for i, s in enumerate(args.seeds)]
        rows = []
        for f in futures:
            rows.append(f.result())
            print(json.dumps(rows[-1]), flush=True)
    summary = summarise(rows)
    command = "python bench/sim_rows_tracked.py " + " ".join(sys.argv[1:])
    text = markdown(rows, summary, command)
    print(text)
    if args.markdown:
        args.markdown.write_text(text + "\n")
    if args.json:
        args.json.write_text(json.dumps({"command": command, "rows": rows, "summary": summary}, indent=1))


if __name__ == "__main__":
    main()
