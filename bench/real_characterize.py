"""Plant centre and canopy radius on real images through the characterizer: the lettuce tray and CWFID.

Usage::

    python bench/real_characterize.py --data ../shared/data --out /tmp/realchar \\
        --json bench/results/real_characterize.json --markdown bench/results/real_characterize.md

Both sets are read in place (research-only: nothing of them is written into the repository; the overlay
pictures go to ``--out``). Nothing is tuned on either set: the characterizer runs with its defaults
(``CharacterizerConfig()``), so every image is held out.

**Lettuce tray** (``lettuce_rgbd/``: 5 dates, top-down RGB and uint16 depth in mm, 640×480, fx = fy = 388.0,
cx = 321.3, cy = 229.9). The camera's pose is not assumed: the top of the foam raft is fitted as a plane through
the depth (RANSAC, :func:`rowsight.vision.depth.fit_soil` with ``model="plane"``, the floor beyond the tray left
out), and the camera's height and tilt come from that plane; the robot frame is put on it (z up along its
normal, x along the image's top). The characterizer gets the RGB, that camera and the depth in metres. There is
no ground truth, so:

* *reference plants*: the lettuces of the first date, when none touch, as the connected colour blobs on the
  tray (``real_depth.colour_plants``, a hue/saturation rule for this tray), red or green by their median hue;
  the tray does not move between dates (its boards sit at the same pixels), so a plant of a later date is
  *found* when one characterized plant's centre lies within ``MATCH_GATE_M`` of its reference centre
  (one-to-one, Hungarian);
* *radii* per date (median, p10, p90 of the matched plants) must grow over the dates: a self-consistency
  check, not an accuracy;
* *an independent radius from depth alone*: the pixels at least ``ABOVE_SOIL_M`` above the raft plane (depth
  median-filtered 5×5) in the plant's cell (the pixels nearer its reference centre than any other's), the
  connected part that reaches within ``SEED_RADIUS_M`` of the reference centre; its radius is the largest
  horizontal distance of those points from their centroid (the same definition as the characterizer's:
  the farthest leaf tip). The depth is noisy (steps of ~7 mm at 2.1 m, about ±1 cm over bare raft), so this
  is compared only where the plant stands clear of it (height p90 ≥ ``MIN_DEPTH_PLANT_HEIGHT_M``).

**CWFID** (``cwfid/``: 40 top-down 1296×966 images of carrots and weeds, per-plant polygons typed crop or
weed). No calibration: the camera is *assumed* nadir with a ground sampling distance of ``--cwfid-mm-per-px``
(0.2 mm/px by default: a 26 × 19 cm view; the set gives none). Radius and centre errors are reported relative
to the polygon's radius, so the assumed scale cancels out of the geometry; it still matters to the
characterizer's metric priors (a minimum plant size), which is why a second scale can be given. Definitions:
a polygon's centre is its area centroid, its radius the largest distance from that centroid to a vertex
(the farthest leaf tip the annotator drew); the characterizer's centre is its plant's ``xyz_m`` projected back
into the image and its radius ``radius_m`` over the ground sampling distance. Every annotated plant (crops and
weeds) is matched one-to-one to the characterized plants by centre distance, gated at the polygon's radius;
crops are scored. Reported: matched fraction, pooled relative radius error Σ|ΔR| / ΣR, median and p90 of
|ΔR| / R per plant, the median signed ΔR / R, the same for the centre error over R, over all 40 images and
over the even- and odd-numbered halves (name order).

**Time**: milliseconds per image of ``characterize`` beside decoding the image's PNG(s) alone (the floor),
medians, measured in the same run on this machine (shared: upper bounds).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit
from real_depth import TRAY_INTRINSICS, colour_plants
from rowsight.core.assignment import assign
from rowsight.core.camera import R_ROBOT_CAMERA_NADIR, Camera
from rowsight.core.plants import Plants
from rowsight.core.transforms import Transform3D
from rowsight.eval.segmentation import read_cwfid_annotation
from rowsight.vision.depth import fit_soil

FLOOR_GAP_M = 0.3  # pixels deeper than the median depth + this are the floor beyond the tray
PLANE_RESIDUAL_M = 0.02  # RANSAC band of the raft plane (2-3 × the ~7 mm depth steps)
REF_MIN_AREA_PX = 80  # smallest first-date colour blob taken as a reference plant
REF_EDGE_PX = 2  # a reference blob within this of the image border is cut by it
RED_HUE_MAX = 17  # OpenCV hue (0-179): red-leaf lettuce below (or above 160), green lettuce 20-45
MATCH_GATE_M = 0.15  # a third of the ~0.45 m grid spacing
ABOVE_SOIL_M = 0.025
SEED_RADIUS_M = 0.06
MIN_DEPTH_PLANT_HEIGHT_M = 0.05
CWFID_HEIGHT_M = 0.45  # assumed camera height; only the ratio height / focal length (the scale) matters
#: CWFID runs: the characterizer's defaults (set for cabbages, ~0.3 m across), and the same with its metric
#: length priors divided by 10 and its area prior by 100 for carrot seedlings (~3 cm across) — a ratio chosen
#: from the crops' sizes before any run, never fitted to CWFID.
CWFID_VARIANTS: dict[str, dict[str, float]] = {
    "defaults": {},
    "seedling priors (lengths / 10)": {"min_crop_radius_m": 0.0045, "min_plant_spacing_m": 0.015,
                                       "core_open_m": 0.0025, "max_hole_m2": 0.000025},
}


# ------------------------------------------------------------------------------------------ helpers
def _q(values: Any, q: float) -> float:
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(np.percentile(v, q)) if v.size else math.nan


def _ms(seconds: list[float]) -> float:
    return 1e3 * statistics.median(seconds) if seconds else math.nan


def read_bgr(path: Path) -> tuple[NDArray[np.uint8], float]:
    """Colour PNG → ``(H, W, 3)`` uint8 BGR and the seconds the decode took."""
    t0 = time.perf_counter()
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    dt = time.perf_counter() - t0
    if img is None:
        raise SystemExit(f"{path}: expected a colour image OpenCV can decode")
    return img, dt


def read_depth_mm(path: Path) -> tuple[NDArray[np.uint16], float]:
    """uint16 millimetre depth PNG → ``(H, W)`` uint16 (0 = none) and the seconds the decode took."""
    t0 = time.perf_counter()
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    dt = time.perf_counter() - t0
    if raw is None or raw.dtype != np.uint16 or raw.ndim != 2:
        raise SystemExit(f"{path}: expected a uint16 single-channel depth PNG")
    return raw, dt


def depth_m_of(raw_mm: NDArray[np.uint16]) -> NDArray[np.float32]:
    """Millimetres (0 = none) → metres float32 with NaN where there is no depth."""
    return np.where(raw_mm > 0, raw_mm.astype(np.float32) * 1e-3, np.float32(np.nan)).astype(np.float32)


def centres_px(plants: Plants, camera: Camera) -> NDArray[np.float64]:
    """``(N, 2)`` pixels of the plants' centres ``xyz_m`` (robot frame) projected into *camera*."""
    if len(plants) == 0:
        return np.zeros((0, 2))
    return np.asarray(camera.project(np.asarray(plants.xyz_m, dtype=np.float64)), dtype=np.float64).reshape(-1, 2)


def radii_px(plants: Plants, camera: Camera) -> NDArray[np.float64]:
    """``(N,)`` each plant's ``radius_m`` in pixels at its centre (the mean of the image's x and y offsets)."""
    if len(plants) == 0:
        return np.zeros(0)
    c = np.asarray(plants.xyz_m, dtype=np.float64)
    r = np.asarray(plants.data["radius_m"], dtype=np.float64)
    uv0 = camera.project(c)
    ux = camera.project(c + np.column_stack([r, np.zeros_like(r), np.zeros_like(r)]))
    uy = camera.project(c + np.column_stack([np.zeros_like(r), r, np.zeros_like(r)]))
    return 0.5 * (np.linalg.norm(ux - uv0, axis=1) + np.linalg.norm(uy - uv0, axis=1))


def match_centres(ref_xy: NDArray[np.float64], det_xy: NDArray[np.float64],
                  gate: NDArray[np.float64] | float) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """One-to-one matches (Hungarian) of reference to detected centres within *gate* (per reference or one)."""
    if len(ref_xy) == 0 or len(det_xy) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    d = np.linalg.norm(ref_xy[:, None, :] - det_xy[None, :, :], axis=2)
    g = np.broadcast_to(np.asarray(gate, dtype=np.float64).reshape(-1, 1), d.shape)
    a = assign(d / g, 1.0)
    return a.rows.astype(np.int64), a.cols.astype(np.int64)


def draw(bgr: NDArray[np.uint8], uv: NDArray[np.float64], r_px: NDArray[np.float64], red: NDArray[np.bool_],
         refs: NDArray[np.float64] | None = None, scale: float = 1.5) -> NDArray[np.uint8]:
    """*bgr* enlarged by *scale*: each plant's circle and centre (magenta: red species, yellow: green), and the
    reference centres as small white crosses."""
    out = cv2.resize(bgr, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
    if refs is not None:
        for u, v in refs * scale:
            cv2.drawMarker(out, (int(u), int(v)), (255, 255, 255), cv2.MARKER_CROSS, 10, 1)
    for (u, v), r, is_red in zip(uv * scale, r_px * scale, red, strict=True):
        colour = (255, 0, 255) if is_red else (0, 255, 255)
        c = (round(float(u)), round(float(v)))
        cv2.circle(out, c, max(round(float(r)), 1), colour, 2)
        cv2.circle(out, c, 3, colour, -1)
    return out


def is_red_species(plants: Plants) -> NDArray[np.bool_]:
    """``(N,)`` whether each plant's class name is a red species (``"red"`` in ``class_names[class_id]``)."""
    names = getattr(plants, "class_names", None) or ()
    ids = np.asarray(plants.class_ids, dtype=np.int64)
    return np.array([0 <= i < len(names) and "red" in names[i] for i in ids], dtype=bool)


# ------------------------------------------------------------------------------------------ lettuce tray
@dataclass(frozen=True)
class TrayPose:
    """The camera of one tray date, from the raft plane fitted to its depth."""

    camera: Camera
    height_m: float
    tilt_deg: float
    plane_rms_m: float
    plane_inliers: float


def tray_pose(depth_m: NDArray[np.floating]) -> TrayPose:
    """Fit the raft plane and put the robot frame on it: z along its normal (up), x along the image's top.

    A provisional nadir camera at the median depth gives points; the plane ``z = c0 + c1 x + c2 y`` through the
    tray's points (the floor beyond it left out) is fitted by RANSAC; the camera's height is its distance to
    the plane and its tilt the angle between the optical axis and the plane's downward normal.
    """
    h0 = float(np.nanmedian(depth_m))
    T0 = Transform3D(R_ROBOT_CAMERA_NADIR, np.array([0.0, 0.0, h0]))
    pts = Camera(TRAY_INTRINSICS, T0).depth_to_points(depth_m)
    with np.errstate(invalid="ignore"):
        floor = ~(depth_m <= h0 + FLOOR_GAP_M)
    fit = fit_soil(pts, floor, model="plane", residual_m=PLANE_RESIDUAL_M)
    if not fit.ok:
        raise SystemExit(f"raft plane: {fit.reason}")
    c0, c1, c2 = (float(c) for c in fit.coeffs)
    z = np.array([-c1, -c2, 1.0]) / math.sqrt(1.0 + c1 * c1 + c2 * c2)  # plane normal, up
    height = (h0 - c0) / math.sqrt(1.0 + c1 * c1 + c2 * c2)
    origin = np.array([0.0, 0.0, h0]) - height * z  # foot of the camera on the plane
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z  # provisional x (the image's top) on the plane
    x /= np.linalg.norm(x)
    R_new_0 = np.vstack([x, np.cross(z, x), z])  # rows: the new axes in provisional coordinates
    T_new_0 = Transform3D(R_new_0, -R_new_0 @ origin)
    T = T_new_0 @ T0
    tilt = math.degrees(math.acos(float(np.clip(-T.R[2, 2], -1.0, 1.0))))
    return TrayPose(Camera(TRAY_INTRINSICS, T), height, tilt, fit.rms_m, fit.inlier_fraction)


@dataclass(frozen=True)
class TrayReference:
    """The reference plants: first-date colour blobs on the tray."""

    uv_px: NDArray[np.float64]  # (N, 2)
    red: NDArray[np.bool_]  # (N,)
    cut: NDArray[np.bool_]  # (N,) cut by the image border


def tray_reference(bgr: NDArray[np.uint8], depth_m: NDArray[np.floating]) -> TrayReference:
    """Reference lettuces from the first date's colour blobs (8-connected, ≥ ``REF_MIN_AREA_PX``) on the tray."""
    h0 = float(np.nanmedian(depth_m))
    with np.errstate(invalid="ignore"):
        tray = cv2.erode((depth_m <= h0 + FLOOR_GAP_M).astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    col = colour_plants(bgr)
    n, lab, stats, cen = cv2.connectedComponentsWithStats(col.astype(np.uint8), connectivity=8)
    hue = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)[..., 0]
    H, W = col.shape
    uv, red, cut = [], [], []
    for i in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[i])
        on = lab == i
        if area < REF_MIN_AREA_PX or area > 4000 or tray[on].mean() < 0.5:
            continue  # specks, the tray's rim and the floor
        hm = float(np.median(hue[on]))
        uv.append(cen[i])
        red.append(hm <= RED_HUE_MAX or hm >= 160)
        cut.append(x <= REF_EDGE_PX or y <= REF_EDGE_PX or x + w >= W - REF_EDGE_PX or y + h >= H - REF_EDGE_PX)
    return TrayReference(np.asarray(uv, np.float64).reshape(-1, 2), np.asarray(red, bool), np.asarray(cut, bool))


def depth_radii(pose: TrayPose, raw_mm: NDArray[np.uint16], ref: TrayReference) -> tuple[NDArray, NDArray]:
    """Per reference plant, the depth-only radius (m) and height p90 (m); NaN where nothing stands there."""
    cam = pose.camera
    depth = depth_m_of(cv2.medianBlur(raw_mm, 5))
    pts = cam.depth_to_points(depth)
    h = pts[..., 2]
    with np.errstate(invalid="ignore"):
        above = cv2.morphologyEx((h >= ABOVE_SOIL_M).astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    ref_xy = cam.pixel_to_ground(ref.uv_px)
    xy = np.nan_to_num(pts[..., :2], nan=1e9)
    dist = [np.hypot(xy[..., 0] - rx, xy[..., 1] - ry) for rx, ry in ref_xy]  # K × (H, W)
    cell = np.argmin(np.stack(dist), axis=0) if dist else np.zeros(h.shape, np.int64)  # nearest reference
    _, lab = cv2.connectedComponents(above, connectivity=8)
    radius, height = np.full(len(ref_xy), np.nan), np.full(len(ref_xy), np.nan)
    for k in range(len(ref_xy)):
        mine = (cell == k) & (above > 0)
        seeds = mine & (dist[k] <= SEED_RADIUS_M)
        ids = np.unique(lab[seeds])
        part = mine & np.isin(lab, ids[ids > 0])
        if np.count_nonzero(part) < 5:
            continue
        p = xy[part]
        radius[k] = float(np.linalg.norm(p - p.mean(axis=0), axis=1).max())
        height[k] = _q(h[part], 90)
    return radius, height


def tray_date(characterizer: Any, bgr: NDArray[np.uint8], raw_mm: NDArray[np.uint16], ref: TrayReference,
              out_png: Path | None) -> dict[str, Any]:
    """One date: pose from depth, the characterizer on RGB + depth, the plants matched to the references."""
    depth = depth_m_of(raw_mm)
    pose = tray_pose(depth)
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    t0 = time.perf_counter()
    plants = characterizer.characterize(rgb, pose.camera, depth_m=depth)
    dt = time.perf_counter() - t0
    uv = centres_px(plants, pose.camera)
    r_m = np.asarray(plants.data["radius_m"], dtype=np.float64) if len(plants) else np.zeros(0)
    r_sd = np.asarray(plants.data["radius_sd_m"], dtype=np.float64) if len(plants) else np.zeros(0)
    red_det = is_red_species(plants) if len(plants) else np.zeros(0, bool)
    cam = pose.camera
    ref_xy = cam.pixel_to_ground(ref.uv_px)
    rows, cols = match_centres(ref_xy, np.asarray(plants.xyz_m)[:, :2] if len(plants) else np.zeros((0, 2)),
                               MATCH_GATE_M)
    whole = ~ref.cut
    found = np.zeros(len(ref.uv_px), bool)
    found[rows] = True
    radius = np.full(len(ref.uv_px), np.nan)
    radius[rows] = r_m[cols]
    species_ok = red_det[cols] == ref.red[rows]
    dep_r, dep_h = depth_radii(pose, raw_mm, ref)
    clear = found & np.isfinite(dep_r) & (dep_h >= MIN_DEPTH_PLANT_HEIGHT_M) & whole
    rel = (radius[clear] - dep_r[clear]) / dep_r[clear]
    if out_png is not None:
        cv2.imwrite(str(out_png), draw(bgr, uv, radii_px(plants, cam), red_det, ref.uv_px))
    sel = found & whole
    return {
        "camera_height_m": pose.height_m, "camera_tilt_deg": pose.tilt_deg, "plane_rms_m": pose.plane_rms_m,
        "plane_inliers": pose.plane_inliers,
        "plants": len(plants), "plants_red_species": int(red_det.sum()),
        "references": len(ref.uv_px), "references_whole": int(whole.sum()),
        "found_whole": int(sel.sum()), "found_whole_red": int((sel & ref.red).sum()),
        "found_whole_green": int((sel & ~ref.red).sum()),
        "whole_red": int((whole & ref.red).sum()), "whole_green": int((whole & ~ref.red).sum()),
        "unmatched_plants": int(len(plants) - len(cols)),
        "species_agree": float(species_ok.mean()) if len(cols) else math.nan,
        "species_agree_red": float(species_ok[ref.red[rows]].mean()) if ref.red[rows].any() else math.nan,
        "species_agree_green": float(species_ok[~ref.red[rows]].mean()) if (~ref.red[rows]).any() else math.nan,
        "radius_m": {"median": _q(radius[sel], 50), "p10": _q(radius[sel], 10), "p90": _q(radius[sel], 90),
                     "red_median": _q(radius[sel & ref.red], 50), "green_median": _q(radius[sel & ~ref.red], 50)},
        "radius_sd_median_m": _q(r_sd, 50),
        "depth_radius": {"plants": int(clear.sum()), "median_m": _q(dep_r[clear], 50),
                         "char_median_m": _q(radius[clear], 50), "rel_diff_median": _q(rel, 50),
                         "rel_abs_diff_median": _q(np.abs(rel), 50), "rel_abs_diff_p90": _q(np.abs(rel), 90)},
        "per_reference": [{"uv_px": [round(float(u), 1), round(float(v), 1)], "red": bool(rd), "cut": bool(c),
                           "radius_m": None if not math.isfinite(r) else round(float(r), 4),
                           "depth_radius_m": None if not math.isfinite(dr) else round(float(dr), 4),
                           "depth_height_p90_m": None if not math.isfinite(dh) else round(float(dh), 4)}
                          for (u, v), rd, c, r, dr, dh in zip(ref.uv_px, ref.red, ref.cut, radius, dep_r, dep_h,
                                                              strict=True)],
        "characterize_s": dt,
    }


def run_tray(characterizer: Any, root: Path, out: Path) -> dict[str, Any]:
    """Every date of ``lettuce_rgbd``; the references from the first date."""
    rgbs = sorted((root / "rgb").glob("image_*.png"))
    if not rgbs:
        raise SystemExit(f"{root / 'rgb'}: expected image_*.png, got none")
    dates: dict[str, Any] = {}
    ref: TrayReference | None = None
    decode: list[float] = []
    for p in rgbs:
        stamp = p.stem.removeprefix("image_")
        bgr, t_rgb = read_bgr(p)
        raw, t_depth = read_depth_mm(root / "depth" / f"depthimg_{stamp}.png")
        decode.append(t_rgb + t_depth)
        if ref is None:
            ref = tray_reference(bgr, depth_m_of(raw))
        date = stamp[:10]
        dates[date] = tray_date(characterizer, bgr, raw, ref, out / f"tray_{date}.png")
        print(f"tray {date}: {dates[date]['plants']} plants, found {dates[date]['found_whole']} of "
              f"{dates[date]['references_whole']}", file=sys.stderr)
    return {"dates": dates, "decode_ms": _ms(decode),
            "characterize_ms": _ms([d["characterize_s"] for d in dates.values()])}


# ------------------------------------------------------------------------------------------ CWFID
def polygon_centre_radius(poly: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """A polygon's area centroid ``(2,)`` (px; the vertices' mean when it has no area) and its radius: the
    largest distance from that centroid to a vertex (px)."""
    m = cv2.moments(poly.astype(np.float32).reshape(-1, 1, 2))
    c = np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]]) if abs(m["m00"]) > 1e-9 else poly.mean(axis=0)
    return c, float(np.linalg.norm(poly - c, axis=1).max())


def cwfid_camera(mm_per_px: float) -> Camera:
    """The assumed camera: nadir at ``CWFID_HEIGHT_M`` with a focal length giving *mm_per_px* on the ground."""
    return Camera.nadir(CWFID_HEIGHT_M, 1296, 966, CWFID_HEIGHT_M / (mm_per_px * 1e-3))


def cwfid_image(characterizer: Any, img_path: Path, ann_path: Path, mm_per_px: float) -> dict[str, Any]:
    """One image: per annotated crop, its polygon radius and the matched plant's radius and centre (px)."""
    bgr, t_dec = read_bgr(img_path)
    h, w = bgr.shape[:2]
    cam = cwfid_camera(mm_per_px)
    if (w, h) != cam.intrinsics.size:
        cam = cam.scaled_to(w, h)
    polys, kinds = read_cwfid_annotation(ann_path)
    cr = [polygon_centre_radius(p) for p in polys]
    ref_c = np.array([c for c, _ in cr]).reshape(-1, 2)
    ref_r = np.array([r for _, r in cr])
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    t0 = time.perf_counter()
    try:
        plants = characterizer.characterize(rgb, cam)
    except cv2.error as exc:  # reported as a failed image, left out of the scores
        return {"image": img_path.name, "error": str(exc).strip().splitlines()[-1][:200]}
    dt = time.perf_counter() - t0
    uv = centres_px(plants, cam)
    r_px = np.asarray(plants.data["radius_m"], dtype=np.float64) / (mm_per_px * 1e-3) if len(plants) else np.zeros(0)
    rows, cols = match_centres(ref_c, uv, np.maximum(ref_r, 1.0))
    crop = np.array([k == "crop" for k in kinds], dtype=bool)
    det_r = np.full(len(polys), np.nan)
    det_e = np.full(len(polys), np.nan)
    det_r[rows] = r_px[cols]
    det_e[rows] = np.linalg.norm(uv[cols] - ref_c[rows], axis=1)
    return {"image": img_path.name, "plants": len(plants), "annotated": len(polys), "crops": int(crop.sum()),
            "crop": crop, "ref_r_px": ref_r, "det_r_px": det_r, "centre_err_px": det_e,
            "decode_s": t_dec, "characterize_s": dt, "bgr": bgr, "uv": uv, "r_px_all": r_px, "ref_c": ref_c}


def relative_errors(ref_r: NDArray[np.float64], det_r: NDArray[np.float64], centre_err: NDArray[np.float64],
                    ) -> dict[str, float]:
    """The scores of a set of annotated plants (NaN ``det_r``: not matched)."""
    m = np.isfinite(det_r)
    n = len(ref_r)
    if not m.any():
        return {"plants": n, "matched": 0, "matched_fraction": 0.0}
    dr = det_r[m] - ref_r[m]
    rel = np.abs(dr) / ref_r[m]
    ce = centre_err[m] / ref_r[m]
    return {"plants": n, "matched": int(m.sum()), "matched_fraction": float(m.mean()),
            "radius_pooled_rel": float(np.abs(dr).sum() / ref_r[m].sum()),
            "radius_rel_median": _q(rel, 50), "radius_rel_p90": _q(rel, 90),
            "radius_signed_rel_median": _q(dr / ref_r[m], 50),
            "centre_pooled_rel": float(centre_err[m].sum() / ref_r[m].sum()),
            "centre_rel_median": _q(ce, 50), "centre_rel_p90": _q(ce, 90),
            "ref_radius_px_median": _q(ref_r, 50)}


def run_cwfid(characterizer: Any, root: Path, out: Path, mm_per_px: float, pictures: str | None) -> dict[str, Any]:
    """Every annotated CWFID image at the assumed scale; crops scored over all images and the two halves."""
    images = sorted((root / "images").glob("*_image.png"))
    if not images:
        raise SystemExit(f"{root / 'images'}: expected NNN_image.png, got none")
    per: list[dict[str, Any]] = []
    failed: list[dict[str, Any]] = []
    for img in images:
        ann = root / "annotations" / f"{img.name.split('_')[0]}_annotation.yaml"
        if not ann.is_file():
            continue
        r = cwfid_image(characterizer, img, ann, mm_per_px)
        if "error" in r:
            failed.append(r)
            continue
        if pictures:
            red = np.zeros(len(r["uv"]), bool)
            pic = draw(r["bgr"], r["uv"], r["r_px_all"], red, r["ref_c"], 1.0)
            cv2.imwrite(str(out / f"cwfid_{pictures}_{img.name}"), pic)
        del r["bgr"]
        per.append(r)

    def pool(sel: list[dict[str, Any]], crops: bool = True) -> dict[str, float]:
        keep = [p["crop"] if crops else np.ones_like(p["crop"]) for p in sel]
        cat = [np.concatenate([p[k][c] for p, c in zip(sel, keep, strict=True)]) if sel else np.zeros(0)
               for k in ("ref_r_px", "det_r_px", "centre_err_px")]
        return relative_errors(*cat)

    return {"mm_per_px": mm_per_px, "images": len(per), "failed_images": failed,
            "crops_all": pool(per), "crops_split_a": pool(per[0::2]), "crops_split_b": pool(per[1::2]),
            "all_plants": pool(per, crops=False),
            "plants_per_image_median": statistics.median(p["plants"] for p in per) if per else math.nan,
            "decode_ms": _ms([p["decode_s"] for p in per]),
            "characterize_ms": _ms([p["characterize_s"] for p in per])}


# ------------------------------------------------------------------------------------------ report
def _f(v: Any, fmt: str = "{:.3f}") -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def markdown(res: dict[str, Any], command: str) -> str:
    """The results as Markdown tables."""
    lines = [f"`{command}`", ""]
    tray = res.get("tray")
    if tray:
        lines += ["### Lettuce tray (research-only: numbers only; RGB + metric depth 640×480, 5 dates)", "",
                  "Camera from the depth: the raft plane fitted by RANSAC (±2 cm band), height = the camera's "
                  "distance to it, tilt = optical axis vs the plane's normal. Reference plants: the first date's "
                  "colour blobs on the tray (not cut by the border: 'whole'); a plant is found when a "
                  f"characterized centre lies within {MATCH_GATE_M:g} m of its reference (one-to-one). Species: "
                  "the characterizer's red classes against the reference's hue. Radii are of the found whole "
                  "plants (no ground truth: they should grow over the dates).", "",
                  "| date | camera height (m) / tilt (°) | plants | found (whole) | red found | green found | "
                  "unmatched plants | species agree red / green | radius median / p10 / p90 (cm) | red / green "
                  "median (cm) | radius_sd median (cm) |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for date, d in tray["dates"].items():
            r = d["radius_m"]
            lines.append(
                f"| {date} | {d['camera_height_m']:.3f} / {d['camera_tilt_deg']:.1f} | {d['plants']} | "
                f"{d['found_whole']} of {d['references_whole']} | {d['found_whole_red']} of {d['whole_red']} | "
                f"{d['found_whole_green']} of {d['whole_green']} | {d['unmatched_plants']} | "
                f"{_f(d['species_agree_red'], '{:.2f}')} / {_f(d['species_agree_green'], '{:.2f}')} | "
                f"{_f(100 * r['median'], '{:.1f}')} / {_f(100 * r['p10'], '{:.1f}')} / "
                f"{_f(100 * r['p90'], '{:.1f}')} | {_f(100 * r['red_median'], '{:.1f}')} / "
                f"{_f(100 * r['green_median'], '{:.1f}')} | {_f(100 * d['radius_sd_median_m'], '{:.1f}')} |")
        lines += ["", "Against the depth-only radius (the above-raft points in each plant's cell, farthest from "
                  f"their centroid; only plants whose height p90 ≥ {100 * MIN_DEPTH_PLANT_HEIGHT_M:g} cm):", "",
                  "| date | plants compared | depth-only median (cm) | characterizer median (cm) | "
                  "(char − depth) / depth median | |rel| median / p90 |", "|---|---:|---:|---:|---:|---:|"]
        for date, d in tray["dates"].items():
            q = d["depth_radius"]
            lines.append(f"| {date} | {q['plants']} | {_f(100 * q['median_m'], '{:.1f}')} | "
                         f"{_f(100 * q['char_median_m'], '{:.1f}')} | {_f(q['rel_diff_median'], '{:+.2f}')} | "
                         f"{_f(q['rel_abs_diff_median'], '{:.2f}')} / {_f(q['rel_abs_diff_p90'], '{:.2f}')} |")
    for cw in res.get("cwfid", []):
        lines += ["", f"### CWFID crops, {cw['variant']} ({cw['images']} images; camera assumed nadir at "
                  f"{cw['mm_per_px']:g} mm/px; median {cw['plants_per_image_median']:g} plants per image)", "",
                  *([f"**{len(cw['failed_images'])} images failed** (the characterizer raised; left out): "
                     f"{cw['failed_images'][0]['error']}", ""] if cw["failed_images"] else []),
                  "Errors relative to each polygon's radius (largest centroid–vertex distance); matched one-to-one "
                  "by centre distance gated at that radius (all annotated plants take part, crops are scored).", "",
                  "| set | crops | matched | Σ|ΔR| / ΣR | |ΔR|/R median / p90 | ΔR/R median (signed) | "
                  "Σ centre error / ΣR | centre error / R median / p90 |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|"]
        for name, key in (("all 40", "crops_all"), ("split A (even)", "crops_split_a"),
                          ("split B (odd)", "crops_split_b"), ("all plants (crops + weeds)", "all_plants")):
            s = cw[key]
            lines.append(f"| {name} | {s['plants']} | {_f(s['matched_fraction'], '{:.2f}')} | "
                         f"{_f(s.get('radius_pooled_rel'))} | {_f(s.get('radius_rel_median'))} / "
                         f"{_f(s.get('radius_rel_p90'))} | {_f(s.get('radius_signed_rel_median'), '{:+.3f}')} | "
                         f"{_f(s.get('centre_pooled_rel'))} | {_f(s.get('centre_rel_median'))} / "
                         f"{_f(s.get('centre_rel_p90'))} |")
    lines += ["", "### Time per image (median, ms; this shared machine: upper bounds)", "",
              "| set | decode PNG(s) only | characterize | ratio |", "|---|---:|---:|---:|"]
    sets = ([("lettuce tray (RGB + depth)", tray)] if tray else []) + [
        (f"CWFID, {cw['variant']} ({cw['mm_per_px']:g} mm/px)", cw) for cw in res.get("cwfid", [])]
    for name, s in sets:
        lines.append(f"| {name} | {s['decode_ms']:.1f} | {s['characterize_ms']:.1f} | "
                     f"{s['characterize_ms'] / s['decode_ms']:.1f}× |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, required=True, help="the shared data folder (lettuce_rgbd/, cwfid/)")
    ap.add_argument("--out", type=Path, required=True, help="folder for the overlay pictures (outside the repo)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--markdown", type=Path)
    ap.add_argument("--cwfid-mm-per-px", type=float, nargs="+", default=[0.2],
                    help="assumed ground sampling distance(s) of CWFID, mm per pixel (default 0.2)")
    ap.add_argument("--cwfid-pictures", action="store_true", help="also write CWFID overlays to --out")
    ap.add_argument("--skip", choices=("tray", "cwfid"), action="append", default=[])
    a = ap.parse_args(argv)
    from rowsight.detect.characterize import CharacterizerConfig, PlantCharacterizer

    a.out.mkdir(parents=True, exist_ok=True)
    res: dict[str, Any] = {"config": repr(CharacterizerConfig())}
    if "tray" not in a.skip:
        res["tray"] = run_tray(PlantCharacterizer(CharacterizerConfig()), a.data / "lettuce_rgbd", a.out)
    if "cwfid" not in a.skip:
        res["cwfid"] = []
        for name, overrides in CWFID_VARIANTS.items():
            ch = PlantCharacterizer(CharacterizerConfig(**overrides))
            for s in a.cwfid_mm_per_px:
                tag = f"v{len(res['cwfid'])}" if a.cwfid_pictures else None
                r = run_cwfid(ch, a.data / "cwfid", a.out, s, tag)
                res["cwfid"].append({"variant": name, "overrides": overrides, **r})
    command = "python bench/real_characterize.py " + " ".join(
        str(x) for x in (argv if argv is not None else sys.argv[1:]))
    emit(markdown(res, command), a.markdown, a.json, res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
