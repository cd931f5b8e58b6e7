"""Soil surface and plants from real metric depth alone (rowsight.vision.depth): ofa_depth and the lettuce tray.

Usage::

    taskset -c 0 python bench/real_depth.py --ofa ../shared/data/ofa_depth --lettuce ../shared/data/lettuce_rgbd \\
        --json bench/results/real_depth.json --markdown bench/results/real_depth.md \\
        --pictures bench/results/real_depth

Both sets are read in place. Neither has labels or a camera pose, so:

* the camera is taken as **nadir** (its optical axis vertical, image top forward) at a height equal to the
  frame's median depth; what is measured is relative to a soil surface fitted to the data itself
  (:func:`rowsight.vision.depth.fit_soil`, quadratic, RANSAC): a tilt of the real camera is absorbed by the
  fit, and heights are along the optical axis, not the true vertical (a difference of cos(tilt));
* ``ofa_depth`` (OpenFieldAutomation, Apache-2.0, ToF depth registered to a 3840×2160 colour camera with
  distortion, ~0.53 m over weedy soil): soil fitted through all valid points; plants are pixels at least
  ``--min-height-cm`` above it, components (8-connected) of at least ``--min-area-cm2`` projected area;
  height-above-soil pictures with component outlines are written for this set only;
* ``lettuce_rgbd`` (research-only: numbers only, never pictures): a floating raft of foam boards in a tray,
  ~2.1 m from the camera (depth in ~7 mm steps), the floor ~0.7 m further. A tray is not soil: the floor
  (pixels more than ``--floor-gap-m`` beyond the frame's median depth) and the tray's edges (``--edge-px``)
  are left out and the raft's top is fitted as the "soil", once with the colour plants excluded (RGB-D, the
  paper's inverted mask; a saturation/hue rule, :func:`colour_plants`) and once from depth alone; plants are
  what stands above the RGB-D fit (``--tray-min-height-cm``, ``--tray-min-area-cm2``), compared with the
  colour mask; the colour plants' own heights are the growth measure.

A component's area is the sum of its pixels' footprints ``depth² / (fx·fy)`` (the top view's area at the
measured depth); its height is the 95th percentile of its pixels' heights (a robust top). Times are per frame
on one core (run under ``taskset -c 0``; OpenCV and BLAS set to one thread), beside the time to decode the PNG
(the tray's: the depth-only run).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core: no BLAS threads (set before NumPy loads)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import cv2
import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit
from rowsight.core.camera import R_ROBOT_CAMERA_NADIR, Camera, CameraIntrinsics
from rowsight.core.transforms import Transform3D
from rowsight.vision.depth import SoilFit, fit_soil, height_above_soil, vegetation_from_height

OFA_INTRINSICS = CameraIntrinsics(3840, 2160, 2240.592, 2239.407, 1899.003, 1080.936,
                                  (0.079749, -0.110377, -0.000354, 0.000473, 0.046372))
TRAY_INTRINSICS = CameraIntrinsics(640, 480, 388.0, 388.0, 321.3, 229.9)
PICTURE_WIDTH_PX = 960
PICTURE_MAX_HEIGHT_M = 0.08  # top of the colour scale
PICTURE_LEVELS = 33


@dataclass(frozen=True)
class Settings:
    """Thresholds of one data set (see the module docstring)."""

    model: str
    residual_m: float
    min_height_m: float
    min_area_cm2: float
    max_height_m: float
    open_px: int
    floor_gap_m: float | None = None
    edge_px: int = 0


def read_depth(path: Path) -> tuple[NDArray[np.float64], float]:
    """uint16 millimetre PNG → metres ``(H, W)`` (0 → NaN), and the seconds ``cv2.imread`` took."""
    t0 = time.perf_counter()
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    dt = time.perf_counter() - t0
    if raw is None or raw.dtype != np.uint16 or raw.ndim != 2:
        raise SystemExit(f"{path}: expected a uint16 single-channel depth PNG")
    return np.where(raw > 0, raw * 1e-3, np.nan), dt


def decode_floor_s(path: Path, repeats: int = 3) -> float:
    """Fastest of *repeats* decodes of the PNG, seconds (the floor a frame's time is compared with)."""
    return min(read_depth(path)[1] for _ in range(repeats))


def nadir_camera(intr: CameraIntrinsics, depth_m: NDArray[np.float64]) -> Camera:
    """The assumed pose: optical axis straight down, at the median depth above ``z = 0``."""
    return Camera(intr, Transform3D(R_ROBOT_CAMERA_NADIR, np.array([0.0, 0.0, float(np.nanmedian(depth_m))])))


def components(veg: NDArray[np.bool_], height_m: NDArray[np.float64], depth_m: NDArray[np.float64],
               intr: CameraIntrinsics, min_area_cm2: float) -> tuple[NDArray[np.int32], list[dict[str, float]]]:
    """Label image ``(H, W)`` of the plants of at least *min_area_cm2*, and each one's area and heights."""
    n, labels = cv2.connectedComponents(veg.view(np.uint8), connectivity=8)
    lab = labels.ravel()
    on = lab > 0
    px_area_cm2 = np.where(np.isfinite(depth_m), depth_m**2, 0.0).ravel()[on] / (intr.fx_px * intr.fy_px) * 1e4
    area = np.bincount(lab[on], weights=px_area_cm2, minlength=n)
    keep = area >= min_area_cm2
    keep[0] = False
    remap = np.zeros(n, dtype=np.int32)
    remap[keep] = np.arange(1, int(keep.sum()) + 1)
    out = remap[labels]
    flat = out.ravel()
    sel = np.flatnonzero(flat)
    order = sel[np.argsort(flat[sel], kind="stable")]
    hs = height_m.ravel()[order]
    splits = np.flatnonzero(np.diff(flat[order])) + 1
    plants = []
    for k, h in enumerate(np.split(hs, splits) if len(order) else []):
        plants.append({"area_cm2": float(area[np.flatnonzero(keep)[k]]), "height_p95_m": float(np.percentile(h, 95)),
                       "height_max_m": float(h.max()), "pixels": len(h)})
    return out, plants


def analyse(depth_m: NDArray[np.float64], intr: CameraIntrinsics, s: Settings,
            exclude: NDArray[np.bool_] | None = None, region: NDArray[np.bool_] | None = None) -> dict[str, Any]:
    """One frame: points, soil fit (not on *exclude*), heights, plants (inside *region*); seconds per step."""
    t0 = time.perf_counter()
    cam = nadir_camera(intr, depth_m)
    pts = cam.depth_to_points(depth_m)
    t1 = time.perf_counter()
    fit = fit_soil(pts, exclude, model=s.model, residual_m=s.residual_m)
    t2 = time.perf_counter()
    height = height_above_soil(pts, fit)
    t3 = time.perf_counter()
    veg = vegetation_from_height(height, s.min_height_m, max_height_m=s.max_height_m, open_px=s.open_px)
    if region is not None:
        veg &= region
    labels, plants = components(veg, height, depth_m, intr, s.min_area_cm2)
    t4 = time.perf_counter()
    times = {"points": t1 - t0, "soil_fit": t2 - t1, "heights": t3 - t2, "plants": t4 - t3, "total": t4 - t0}
    return {"fit": fit, "height": height, "labels": labels, "plants": plants, "times_s": times,
            "valid_fraction": float(np.isfinite(depth_m).mean())}


def tray_region(depth_m: NDArray[np.float64], s: Settings) -> NDArray[np.bool_]:
    """The tray without the floor beyond it (depth > median + floor gap) and its edges (eroded by edge_px)."""
    assert s.floor_gap_m is not None
    with np.errstate(invalid="ignore"):
        tray = (depth_m <= np.nanmedian(depth_m) + s.floor_gap_m).astype(np.uint8)
    k = 2 * s.edge_px + 1
    return cv2.erode(tray, np.ones((k, k), np.uint8)).astype(bool)


def colour_plants(bgr: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """Lettuce pixels by colour, for the cross-check only: saturated (S > 70, V > 25) and not the raft's cyan
    (OpenCV hue 80–115); opened by 3×3. A rule for this tray (white and cyan foam, green and red leaves)."""
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    hue, sat, val = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    m = (sat > 70) & (val > 25) & ~((hue >= 80) & (hue <= 115))
    return cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)


def tray_frame(depth_m: NDArray[np.float64], bgr: NDArray[np.uint8], s: Settings, name: str,
               decode_s: float) -> dict[str, Any]:
    """A tray date: the depth-only run (raft fitted through everything on the tray) and the RGB-D run (raft
    fitted with the colour plants excluded, as paper 002 takes the soil from the inverted mask); plants are
    found from the RGB-D heights alone, then compared with the colour mask."""
    region = tray_region(depth_m, s)
    col = colour_plants(bgr) & region
    depth_only = analyse(depth_m, TRAY_INTRINSICS, s, ~region, region)
    rgbd = analyse(depth_m, TRAY_INTRINSICS, s, ~region | col, region)
    out = summary(name, rgbd, decode_s)
    out["times_s"] = depth_only["times_s"]
    h = rgbd["height"]
    raft = region & ~col & np.isfinite(h)
    leaf = col & np.isfinite(h)
    veg = rgbd["labels"] > 0
    union = int((veg | col).sum())
    out.update({
        "region_fraction": float(region.mean()), "colour_cover_fraction": float(col.sum() / max(region.sum(), 1)),
        "raft_residual_p5_p95_m": [_q(h[raft], 5), _q(h[raft], 95)],
        "leaf_pixel_height_median_m": _q(h[leaf], 50), "leaf_pixel_height_p90_m": _q(h[leaf], 90),
        "depth_colour_iou": float((veg & col).sum() / union) if union else math.nan,
        "depth_only": {"soil_ok": depth_only["fit"].ok, "soil_rms_m": depth_only["fit"].rms_m,
                       "soil_inlier_fraction": depth_only["fit"].inlier_fraction,
                       "raft_height_median_m": _q(depth_only["height"][raft], 50),
                       "plants": len(depth_only["plants"])},
    })
    return out


def _q(values: list[float] | NDArray[np.float64], q: float) -> float:
    return float(np.percentile(values, q)) if len(values) else math.nan


def summary(name: str, r: dict[str, Any], decode_s: float) -> dict[str, Any]:
    fit: SoilFit = r["fit"]
    plants = r["plants"]
    h = [p["height_p95_m"] for p in plants]
    a = [p["area_cm2"] for p in plants]
    soil = r["height"][np.isfinite(r["height"]) & (r["labels"] == 0)]
    return {
        "frame": name, "valid_fraction": r["valid_fraction"],
        "soil_ok": fit.ok, "soil_reason": fit.reason, "soil_model": fit.model, "soil_coeffs": fit.coeffs.tolist(),
        "soil_rms_m": fit.rms_m, "soil_inlier_fraction": fit.inlier_fraction,
        "soil_residual_p5_p95_m": [_q(soil, 5), _q(soil, 95)],
        "plants": len(plants), "plant_cover_fraction": float((r["labels"] > 0).mean()),
        "height_median_m": _q(h, 50), "height_p90_m": _q(h, 90), "height_max_m": max(h, default=math.nan),
        "area_median_cm2": _q(a, 50), "area_p90_cm2": _q(a, 90), "area_total_cm2": float(sum(a)),
        "decode_s": decode_s, "times_s": r["times_s"], "per_plant": plants,
    }


def picture(r: dict[str, Any], path: Path) -> None:
    """Height above soil (turbo, 0 → PICTURE_MAX_HEIGHT_M; below the soil dark blue, no depth black) with the
    plants' outlines in white, downscaled to PICTURE_WIDTH_PX wide."""
    h = r["height"]
    H, W = h.shape
    f = PICTURE_WIDTH_PX / W if W > PICTURE_WIDTH_PX else 1.0
    size = (round(W * f), round(H * f))
    small = cv2.resize(np.nan_to_num(h, nan=-1.0), size, interpolation=cv2.INTER_AREA)
    nan = cv2.resize(np.isnan(h).astype(np.float32), size, interpolation=cv2.INTER_AREA) > 0.5
    x = np.clip(small / PICTURE_MAX_HEIGHT_M, 0.0, 1.0)
    levels = np.round(x * (PICTURE_LEVELS - 1)) * (255 / (PICTURE_LEVELS - 1))  # 2.5 mm steps: small PNGs
    img = cv2.applyColorMap(levels.astype(np.uint8), cv2.COLORMAP_TURBO)
    img[nan] = 0
    mask = cv2.resize((r["labels"] > 0).astype(np.uint8), size, interpolation=cv2.INTER_NEAREST)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(img, contours, -1, (255, 255, 255), 1)
    band = np.zeros((26, img.shape[1], 3), np.uint8)
    bar = cv2.applyColorMap(np.linspace(0, 255, 160).astype(np.uint8)[None, :].repeat(12, axis=0),
                            cv2.COLORMAP_TURBO)
    band[7:19, 48:208] = bar
    cv2.putText(band, "0 cm", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1)
    label = f"{PICTURE_MAX_HEIGHT_M * 100:.0f} cm above the fitted soil; white outlines: plants; black: no depth"
    cv2.putText(band, label, (214, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1)
    img = np.vstack([band, img])
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])


def _cm(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{x * 100:.1f}"


def _ms(x: float) -> str:
    return f"{x * 1000:.0f}"


def markdown(cmd: str, ofa: list[dict[str, Any]], tray: list[dict[str, Any]], so: Settings, st: Settings,
             load: float) -> str:
    L = [f"`{cmd}`", ""]
    if ofa:
        L += [
            f"### ofa_depth (Apache-2.0; ToF depth 3840×2160, ~0.53 m over weedy soil; {len(ofa)} frames)",
            "",
            f"Camera taken as nadir; soil = {so.model} fitted by RANSAC (±{so.residual_m * 100:g} cm band) through "
            f"all valid points; plants = height ≥ {so.min_height_m * 100:g} cm (≤ {so.max_height_m * 100:g} cm), "
            f"opening {so.open_px} px, components ≥ {so.min_area_cm2:g} cm². No labels: nothing here is checked "
            "against a truth; the soil residual spread (p5/p95 of the non-plant pixels' heights) says how well "
            "one smooth surface describes the soil.",
            "",
            "| frame | valid depth | soil rms (cm) | soil inliers | soil residual p5 / p95 (cm) | plants | cover "
            "| height median / p90 / max (cm) | area median / p90 / total (cm²) |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for s in ofa:
            p5, p95 = s["soil_residual_p5_p95_m"]
            L.append(
                f"| {s['frame']} | {s['valid_fraction']:.3f} | {_cm(s['soil_rms_m'])} | "
                f"{s['soil_inlier_fraction']:.2f} | {_cm(p5)} / {_cm(p95)} | {s['plants']} | "
                f"{s['plant_cover_fraction']:.2f} | {_cm(s['height_median_m'])} / {_cm(s['height_p90_m'])} / "
                f"{_cm(s['height_max_m'])} | {s['area_median_cm2']:.1f} / {s['area_p90_cm2']:.1f} / "
                f"{s['area_total_cm2']:.0f} |")
        L.append("")
    if tray:
        L += [
            f"### lettuce_rgbd tray (research-only: numbers only; depth 640×480 at ~2.1 m; {len(tray)} dates "
            "of one tray of 40 lettuces)",
            "",
            f"Camera taken as nadir. A tray is not soil: the floor (depth more than {st.floor_gap_m:g} m beyond the "
            f"median) and the tray's edges ({st.edge_px} px erosion) are left out, and the top of the foam raft is "
            f"fitted as the 'soil' ({st.model}, ±{st.residual_m * 100:g} cm band). **RGB-D fit**: the colour plants "
            "(a saturation/hue rule for this tray, `colour_plants`) excluded, as paper 002 takes the soil from the "
            "inverted mask; **depth-only fit**: nothing excluded. Plants are then found from the RGB-D fit's heights "
            f"alone: height ≥ {st.min_height_m * 100:g} cm, components ≥ {st.min_area_cm2:g} cm². Leaf-pixel "
            "heights are the heights of the colour-mask pixels (per pixel, no segmentation from depth): they are the "
            "growth measure. Raft residual p5/p95 (non-plant tray pixels) is the noise floor the heights sit on. "
            "IoU compares the depth plants with the colour mask (the colour mask is no ground truth either). "
            "Touching plants are one component, so 'plants' is no plant count; not all 40 are in view whole.",
            "",
            "| date | valid depth | colour cover | RGB-D fit rms (cm) / inliers | raft residual p5 / p95 (cm) "
            "| leaf-pixel height median / p90 (cm) | depth plants | their height median / p90 (cm) | IoU with colour "
            "| depth-only fit: raft at (cm) |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for s in tray:
            p5, p95 = s["raft_residual_p5_p95_m"]
            L.append(
                f"| {s['frame']} | {s['valid_fraction']:.3f} | {s['colour_cover_fraction']:.2f} | "
                f"{_cm(s['soil_rms_m'])} / {s['soil_inlier_fraction']:.2f} | {_cm(p5)} / {_cm(p95)} | "
                f"{_cm(s['leaf_pixel_height_median_m'])} / {_cm(s['leaf_pixel_height_p90_m'])} | {s['plants']} | "
                f"{_cm(s['height_median_m'])} / {_cm(s['height_p90_m'])} | {s['depth_colour_iou']:.2f} | "
                f"{_cm(s['depth_only']['raft_height_median_m'])} |")
        L.append("")
    rows = [("ofa_depth", ofa), ("lettuce tray", tray)]
    L += [
        "### Time per frame, one core",
        "",
        "Median over the frames; 'decode' is the fastest of 3 `cv2.imread` of the PNG, the floor the ratio is to. "
        f"The machine is shared: 1-minute load average {load:.1f} on {os.cpu_count()} cores when the run started, so "
        "the absolute times are upper bounds.",
        "",
        "| set | decode (ms) | points (ms) | soil fit (ms) | heights (ms) | plants (ms) | total (ms) "
        "| total / decode |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, ss in rows:
        if not ss:
            continue
        med = {k: statistics.median(s["times_s"][k] for s in ss) for k in ss[0]["times_s"]}
        dec = statistics.median(s["decode_s"] for s in ss)
        L.append(f"| {name} | {_ms(dec)} | {_ms(med['points'])} | {_ms(med['soil_fit'])} | {_ms(med['heights'])} | "
                 f"{_ms(med['plants'])} | {_ms(med['total'])} | {med['total'] / dec:.1f}× |")
    L += ["", *notes(ofa, tray)]
    return "\n".join(L)


def notes(ofa: list[dict[str, Any]], tray: list[dict[str, Any]]) -> list[str]:
    """What the tables measure and what they do not, with the numbers they rest on."""
    L = ["### What is measured, what is not", ""]
    if ofa:
        p5 = [s["soil_residual_p5_p95_m"][0] for s in ofa]
        tall = [s for s in ofa if s["height_max_m"] > 0.15]
        t = max(ofa, key=lambda s: s["times_s"]["points"] / s["times_s"]["total"])
        L += [
            "- ofa_depth: measured are the depth's coverage, how well one smooth surface fits the soil (inlier rms "
            f"{min(s['soil_rms_m'] for s in ofa) * 1000:.1f}–{max(s['soil_rms_m'] for s in ofa) * 1000:.1f} mm) and "
            "what stands above it. Soil relief the quadratic cannot follow shows as the negative tail (soil down to "
            f"{min(p5) * 100:.1f} cm below the surface at p5) and, where it rises, as false 'plants' at the 1.5 cm "
            "threshold: the pictures show where, but from depth alone a soil mound and a mat of low weeds look alike. "
            "Not measured: "
            "whether each component is one plant (no labels; grass blades split, clumps merge), height or area "
            "accuracy against a ruler, the ToF sensor's own bias. Heights are along the assumed-nadir optical axis.",
        ]
        if tall:
            names = ", ".join(s["frame"] for s in tall)
            L.append(
                f"- Objects that are not plants count as plants from depth alone: {names} hold components over "
                f"15 cm (up to {max(s['height_max_m'] for s in tall) * 100:.0f} cm: thin objects nearer the camera, "
                "not identified); without colour nothing tells them apart.")
        L.append(
            f"- Time: converting depth to points (`Camera.depth_to_points`, which undistorts all "
            f"{OFA_INTRINSICS.width_px * OFA_INTRINSICS.height_px / 1e6:.1f} M pixels with OpenCV on every call) is up "
            f"to {t['times_s']['points'] / t['times_s']['total'] * 100:.0f} % of an ofa_depth frame; the rays of a "
            "fixed camera could be computed once. The soil fit itself scores RANSAC on 8 000 of 20 000 subsampled "
            "points, so its cost hardly grows with the image.")
    if tray:
        g0, g1 = tray[0], tray[-1]
        off = max(tray, key=lambda s: abs(s["depth_only"]["raft_height_median_m"]))
        rest = max((abs(s["depth_only"]["raft_height_median_m"]) for s in tray if s is not off), default=math.nan)
        L += [
            "- Lettuce tray: the colour plants' heights grow over the dates (p90 "
            f"{g0['leaf_pixel_height_p90_m'] * 100:.1f} cm on {g0['frame']} → "
            f"{g1['leaf_pixel_height_p90_m'] * 100:.1f} cm on {g1['frame']}, median "
            f"{g0['leaf_pixel_height_median_m'] * 100:.1f} → {g1['leaf_pixel_height_median_m'] * 100:.1f} cm), but "
            "they sit on a noise floor of the same size: the depth at ~2.1 m (in ~7 mm steps, a stereo camera's "
            "disparity quantisation by the look of it) varies by "
            f"{g0['raft_residual_p5_p95_m'][0] * 100:.1f} / {g0['raft_residual_p5_p95_m'][1] * 100:.1f} cm (p5 / p95) "
            "over the bare raft. The depth plants of the first dates are mostly that noise (IoU with the colour mask "
            f"{g0['depth_colour_iou']:.2f}); as the lettuces grow they agree better ({g1['depth_colour_iou']:.2f}) "
            "and merge into fewer components. Absolute heights are not checked (no ruler, no labels).",
            f"- Fitting the raft from depth alone lands within {rest * 100:.1f} cm of the RGB-D fit on the other "
            f"dates; the largest gap is {off['depth_only']['raft_height_median_m'] * 100:.1f} cm on {off['frame']} "
            f"({off['colour_cover_fraction'] * 100:.0f} % plant cover), where the canopy pulls the depth-only surface "
            "up: excluding the plants (a colour mask) is what keeps the soil estimate honest under dense cover.",
        ]
    return L


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ofa", type=Path, help="ofa_depth folder (sceneN/depth16.png)")
    ap.add_argument("--lettuce", type=Path, help="lettuce_rgbd folder (depth/*.png)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path)
    ap.add_argument("--pictures", type=Path, help="folder for the ofa_depth height pictures")
    ap.add_argument("--model", default="quadratic", choices=["plane", "quadratic"])
    ap.add_argument("--min-height-cm", type=float, default=1.5)
    ap.add_argument("--min-area-cm2", type=float, default=2.0)
    ap.add_argument("--tray-min-height-cm", type=float, default=3.0)
    ap.add_argument("--tray-min-area-cm2", type=float, default=10.0)
    ap.add_argument("--floor-gap-m", type=float, default=0.3)
    ap.add_argument("--edge-px", type=int, default=15, help="erosion of the tray region, pixels")
    a = ap.parse_args()
    cv2.setNumThreads(1)
    load = os.getloadavg()[0]
    so = Settings(a.model, 0.01, a.min_height_cm / 100, a.min_area_cm2, 0.4, 3)
    st = Settings(a.model, 0.02, a.tray_min_height_cm / 100, a.tray_min_area_cm2, 0.6, 0, a.floor_gap_m, a.edge_px)
    ofa: list[dict[str, Any]] = []
    tray: list[dict[str, Any]] = []
    if a.ofa:
        scenes = sorted(a.ofa.glob("scene*/depth16.png"), key=lambda p: int(p.parent.name[5:]))
        if not scenes:
            raise SystemExit(f"{a.ofa}: expected sceneN/depth16.png, got none")
        for p in scenes:
            depth, _ = read_depth(p)
            r = analyse(depth, OFA_INTRINSICS, so)
            ofa.append(summary(p.parent.name, r, decode_floor_s(p)))
            if a.pictures:
                picture(r, a.pictures / f"{p.parent.name}_height.png")
            print(p.parent.name, f"{r['times_s']['total']:.2f}s", len(r["plants"]), "plants", file=sys.stderr)
    if a.lettuce:
        frames = sorted((a.lettuce / "depth").glob("*.png"))
        if not frames:
            raise SystemExit(f"{a.lettuce / 'depth'}: expected depth PNGs, got none")
        for p in frames:
            depth, _ = read_depth(p)
            rgb_path = a.lettuce / "rgb" / p.name.replace("depthimg_", "image_")
            bgr = cv2.imread(str(rgb_path), cv2.IMREAD_COLOR)
            if bgr is None or bgr.shape[:2] != depth.shape:
                raise SystemExit(f"{rgb_path}: expected the colour image of {p.name}, same size")
            tray.append(tray_frame(depth, bgr, st, p.stem.replace("depthimg_", "")[:10], decode_floor_s(p)))
    cmd = "taskset -c 0 python " + " ".join(["bench/real_depth.py", *sys.argv[1:]])
    text = markdown(cmd, ofa, tray, so, st, load)
    data = {"command": cmd, "load_average_1min": load, "settings": {"ofa": so.__dict__, "tray": st.__dict__},
            "ofa_depth": ofa, "lettuce_tray": tray}
    emit(text, a.markdown, a.json, data)


if __name__ == "__main__":
    main()
