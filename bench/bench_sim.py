"""Benchmark the top-down field simulator: render frames/s and write-to-disk frames/s.

Usage::

    python bench/bench_sim.py                       # straight, natural length (≈ 300 frames), 1 thread
    python bench/bench_sim.py --scenario leave-reenter --frames 600 --crop cabbage
    python bench/bench_sim.py --look-seed 7 --frames 100          # a random look (here 1920×1080)

"render (cold)" includes the lazy rendering of the field mosaic tiles the run needs; "render (warm)" is
a second pass over the same run with the tiles cached (the per-frame warp and image effects alone).
"write" is a fresh run rendered and written as a MOTChallenge folder (JPEG encoding, gt.txt, CSVs).
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import cv2

from rowsight.sim.registry import SIMULATORS
from rowsight.sim.topdown import SCENARIOS, TopDownSimConfig, describe_look, random_look, write_sequence
from rowsight.sim.topdown.plants import CROP_SPECIES


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="straight", choices=SCENARIOS.names())
    ap.add_argument("--frames", type=int, default=None, help="default: the scenario's natural length")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--crop", default=None, choices=list(CROP_SPECIES), help="default: lettuce, or the look's")
    ap.add_argument("--look-seed", type=int, default=None, help="render a random look drawn from this seed")
    ap.add_argument("--threads", type=int, default=1, help="OpenCV threads (the target is 1 core)")
    ap.add_argument("--jpeg-quality", type=int, default=90)
    ap.add_argument("--out", type=Path, default=None, help="keep the written sequence here")
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    cfg = TopDownSimConfig() if args.look_seed is None else random_look(args.look_seed)
    if args.crop is not None:
        cfg = dataclasses.replace(cfg, crop=args.crop)
    sim = SIMULATORS.build("topdown", cfg)

    t0 = time.perf_counter()
    run = sim.run(args.scenario, seed=args.seed, frames=args.frames)
    setup = time.perf_counter() - t0
    n = len(run)
    t0 = time.perf_counter()
    for i in range(n):
        run.render(i)
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in range(n):
        run.render(i)
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in range(n):
        run.truth(i)
    truth = time.perf_counter() - t0

    run2 = sim.run(args.scenario, seed=args.seed, frames=args.frames)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / "seq"
        t0 = time.perf_counter()
        write_sequence(run2, out, jpeg_quality=args.jpeg_quality)
        write = time.perf_counter() - t0

    k = run.camera.intrinsics
    print(
        f"scenario {args.scenario}, {n} frames of {k.width_px}x{k.height_px}, crop {cfg.crop}, "
        f"{len(run.plants)} plants, OpenCV threads {cv2.getNumThreads()}"
    )
    if args.look_seed is not None:
        print(f"look {args.look_seed}: {describe_look(cfg)}")
    print(f"setup           {setup:6.2f} s")
    print(f"render (cold)   {n / cold:6.1f} frames/s   ({run.mosaic.tiles_rendered} mosaic tiles)")
    print(f"render (warm)   {n / warm:6.1f} frames/s")
    print(f"truth only      {n / truth:6.0f} frames/s")
    print(f"write to disk   {n / write:6.1f} frames/s   (render + JPEG q{args.jpeg_quality} + files)")


if __name__ == "__main__":
    main()
