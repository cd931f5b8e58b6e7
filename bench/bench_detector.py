"""Detector speed: frames/s and latency of ``detect()`` on one core.

Usage::

    python bench/bench_detector.py [--images DIR] [--frames 300] [--detector vegetation]
                                   [--set key=value ...] [--masks] [--json OUT]

Without ``--images`` it renders a synthetic-but-realistic 810×1080 (W×H) field image (lettuce rosettes
60–130 px across in three rows on textured brown soil, small weeds, a soft shadow, an over-exposed patch,
blur and sensor noise; :func:`synthetic_field`) and times the detector on it. OpenCV runs single-threaded
(``cv2.setNumThreads(1)``). Prints the median and p99 latency and the frames/s of the median.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

import rowsight.detect.vegetation  # noqa: F401  (registers the built-in detector)

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import parse_sets
from rowsight.core.config import from_mapping
from rowsight.core.frame import Frame
from rowsight.detect.base import DETECTORS, create_detector


def _noise(rng: np.random.Generator, h: int, w: int, cell: int) -> NDArray[np.float32]:
    """Smooth value noise in ``[-1, 1]`` with features about *cell* px across."""
    small = rng.uniform(-1, 1, (max(2, h // cell + 2), max(2, w // cell + 2))).astype(np.float32)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)


def synthetic_field(
    seed: int = 0, width_px: int = 810, height_px: int = 1080
) -> tuple[NDArray[np.uint8], NDArray[np.bool_], NDArray[np.float64], list[str]]:
    """A synthetic top-down field image with its ground truth.

    Returns:
        ``(image, vegetation, boxes, kinds)``: ``(H, W, 3)`` uint8 BGR image, ``(H, W)`` bool vegetation
        mask, ``(N, 4)`` plant boxes (pixel edges) and ``"crop"``/``"weed"`` per box.
    """
    rng = np.random.default_rng(seed)
    h, w = height_px, width_px
    # --- soil: brown, clods (low-frequency), grain (high-frequency), pebbles
    base = np.array([62.0, 92.0, 128.0], dtype=np.float32) * rng.uniform(0.85, 1.15)
    shade = 1.0 + 0.18 * _noise(rng, h, w, 90) + 0.10 * _noise(rng, h, w, 18) + 0.06 * _noise(rng, h, w, 4)
    img = shade[..., None] * base[None, None, :]
    img += rng.normal(0, 6, (h, w, 1)).astype(np.float32)
    for _ in range(int(rng.integers(60, 120))):
        c = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        ax = (int(rng.integers(2, 7)), int(rng.integers(2, 6)))
        g = float(rng.uniform(95, 165))
        cv2.ellipse(img, c, ax, float(rng.uniform(0, 180)), 0, 360, (g * 0.95, g, g * 1.02), -1, cv2.LINE_AA)
    veg = np.zeros((h, w), dtype=np.uint8)
    boxes: list[list[float]] = []
    kinds: list[str] = []

    def draw_leaf(layer: NDArray[np.float32], m: NDArray[np.uint8], c: tuple[float, float], ang: float,
                  length: float, width: float, col: tuple[float, float, float]) -> None:
        cx = c[0] + 0.5 * length * np.cos(ang)
        cy = c[1] + 0.5 * length * np.sin(ang)
        args = ((round(cx), round(cy)), (max(1, round(length / 2)), max(1, round(width / 2))),
                float(np.degrees(ang)), 0, 360)
        cv2.ellipse(layer, *args, col, -1, cv2.LINE_AA)
        cv2.ellipse(m, *args, 1, -1, cv2.LINE_8)

    # --- lettuce rosettes in three rows
    for col_x in (w * 0.22, w * 0.5, w * 0.78):
        y = float(rng.uniform(40, 160))
        while y < h + 40:
            diam = float(rng.uniform(60, 130))
            cx, cy = col_x + rng.normal(0, 12), y
            green = np.array([rng.uniform(35, 70), rng.uniform(135, 190), rng.uniform(55, 105)])
            n_leaves = int(rng.integers(6, 11))
            m = np.zeros((h, w), dtype=np.uint8)
            for k in range(n_leaves):
                ang = 2 * np.pi * k / n_leaves + rng.normal(0, 0.2)
                length = diam / 2 * rng.uniform(0.8, 1.0)
                col = tuple(float(v) for v in green * rng.uniform(0.85, 1.15))
                draw_leaf(img, m, (cx, cy), ang, length, length * rng.uniform(0.5, 0.8), col)
            core = tuple(float(v) for v in np.minimum(green * 1.25, 255))
            cv2.circle(img, (round(cx), round(cy)), max(3, round(diam * 0.12)), core, -1, cv2.LINE_AA)
            cv2.circle(m, (round(cx), round(cy)), max(3, round(diam * 0.12)), 1, -1)
            ys, xs = np.nonzero(m)
            if len(xs):
                boxes.append([xs.min(), ys.min(), xs.max() + 1.0, ys.max() + 1.0])
                kinds.append("crop")
            veg |= m
            y += float(rng.uniform(230, 290))
    # --- small weeds between and within rows
    for _ in range(int(rng.integers(10, 25))):
        cx, cy = float(rng.uniform(0, w)), float(rng.uniform(0, h))
        if veg[int(min(cy, h - 1)), int(min(cx, w - 1))]:
            continue
        m = np.zeros((h, w), dtype=np.uint8)
        green = (rng.uniform(30, 60), rng.uniform(110, 160), rng.uniform(50, 90))
        size = float(rng.uniform(8, 26))
        for _ in range(int(rng.integers(2, 5))):
            draw_leaf(img, m, (cx, cy), rng.uniform(0, 2 * np.pi), size / 2, size / 5, green)
        m &= ~veg
        ys, xs = np.nonzero(m)
        if len(xs) >= 10:
            boxes.append([xs.min(), ys.min(), xs.max() + 1.0, ys.max() + 1.0])
            kinds.append("weed")
            veg |= m
    # --- a soft shadow band and an over-exposed patch
    shadow = np.zeros((h, w), dtype=np.float32)
    x0 = float(rng.uniform(0, w * 0.5))
    pts = np.array([[x0, 0], [x0 + w * 0.35, 0], [x0 + w * 0.15, h], [x0 - w * 0.2, h]], dtype=np.int32)
    cv2.fillPoly(shadow, [pts], 1.0)
    shadow = cv2.GaussianBlur(shadow, (0, 0), 25)
    img *= (1.0 - 0.55 * shadow)[..., None]
    glare = np.zeros((h, w), dtype=np.float32)
    cv2.circle(glare, (int(rng.uniform(0, w)), int(rng.uniform(0, h))), int(rng.uniform(60, 140)), 1.0, -1)
    glare = cv2.GaussianBlur(glare, (0, 0), 30)
    img = img * (1.0 + 0.9 * glare)[..., None] + 60.0 * glare[..., None]
    # --- optics and sensor
    img = cv2.GaussianBlur(img, (0, 0), 1.1)
    img += rng.normal(0, 3.0, img.shape).astype(np.float32)
    out = np.clip(img, 0, 255).astype(np.uint8)
    return out, veg.astype(bool), np.asarray(boxes, dtype=np.float64).reshape(-1, 4), kinds


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--images", type=Path, help="time on these images (cycled) instead of a synthetic one")
    ap.add_argument("--frames", type=int, default=300, help="timed calls (after 20 warm-up calls)")
    ap.add_argument("--detector", default="vegetation")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="detector option")
    ap.add_argument("--masks", action="store_true", help="return_masks=True")
    ap.add_argument("--threads", type=int, default=1, help="cv2.setNumThreads (default 1)")
    ap.add_argument("--json", type=Path, help="write the results here")
    args = ap.parse_args(argv)
    cv2.setNumThreads(args.threads)

    if args.images:
        files = sorted(p for p in args.images.iterdir() if p.suffix.lower() in {".png", ".jpg", ".jpeg"})
        images = [img for p in files if (img := cv2.imread(str(p), cv2.IMREAD_COLOR)) is not None]
        if not images:
            print(f"{args.images}: expected images (.png/.jpg), got none", file=sys.stderr)
            return 2
    else:
        images = [synthetic_field(seed)[0] for seed in range(4)]
    frames = [Frame(img, i, float(i)) for i, img in enumerate(images)]

    kwargs = parse_sets(args.set)
    if args.masks:
        kwargs["return_masks"] = True
    cfg_cls = DETECTORS.config_class(args.detector)
    if cfg_cls is not None:
        from_mapping(cfg_cls, kwargs)  # validates the keys and types
    det = create_detector(args.detector, **kwargs)

    for i in range(20):
        det.detect(frames[i % len(frames)])
    lat = np.empty(args.frames)
    counts = np.empty(args.frames, dtype=np.int64)
    for i in range(args.frames):
        f = frames[i % len(frames)]
        t0 = time.perf_counter()
        d = det.detect(f)
        lat[i] = time.perf_counter() - t0
        counts[i] = len(d)
    med, p99 = float(np.median(lat)), float(np.percentile(lat, 99))
    h, w = images[0].shape[:2]
    res = {
        "detector": args.detector,
        "options": kwargs,
        "image_wh": [w, h],
        "frames": args.frames,
        "threads": args.threads,
        "median_ms": med * 1e3,
        "p99_ms": p99 * 1e3,
        "mean_ms": float(lat.mean()) * 1e3,
        "fps_median": 1.0 / med,
        "detections_per_frame": float(counts.mean()),
    }
    print(
        f"{args.detector} {kwargs or '(defaults)'} on {w}x{h}, {args.threads} thread(s): "
        f"median {res['median_ms']:.2f} ms ({res['fps_median']:.0f} frames/s), p99 {res['p99_ms']:.2f} ms, "
        f"{res['detections_per_frame']:.1f} detections/frame"
    )
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
