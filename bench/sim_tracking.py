"""Simulated tracking benchmark over random field looks: scenarios × look seeds × motion seeds.

Each run draws a whole field look from its look seed (:func:`rowsight.sim.topdown.random_look`: crop
species, leaf colour and form, growth stage and size, soil palette and texture, 640×480-1920×1080
portrait or landscape, camera height 0.8-2 m and lens, 2-4 rows, weeds, residue, light), drives a
scenario over it and renders the frames. Every frame takes a JPEG round trip (quality 90, what
``rowsight simulate topdown`` writes), so a ``--save``d sequence gives ``rowsight track`` the very
pixels scored here. On the frames:

* detectors ``crops`` (vegetation + size prior) and ``vegetation`` (what ``rowsight track`` uses when a
  sequence has no ``det/det.txt``), both with their default configuration and the run's camera;
* trackers ``fieldmap`` (with the images, for image ego-motion), ``lettucetrack`` and ``sort``, each on
  each detector's identical detections (images are passed to every tracker, as ``rowsight track`` does);
* a reference, ``naive+perfect``: naive ExG (``2G − R − B``) + Otsu connected components (8-connected,
  ≥ 50 px, no blur, no morphology) with perfect association — each component box takes the ground-truth id it
  overlaps best (Hungarian, IoU ≥ 0.5); the others are false positives with fresh ids (one overlapping
  a false positive of the previous frame at IoU ≥ 0.5 keeps its id; ids unused for a frame are recycled,
  which keeps TrackEval's memory bounded). Otsu's threshold is floored at 20 (the ``exg_rgb`` floor of
  the ``vegetation`` detector): without it a frame of bare soil splits its noise into thousands of blobs.
  A per-run ceiling-ish peer of the detector + tracker numbers.

Scores (:func:`rowsight.eval.mot.evaluate_mot`) against MOTChallenge-style ground truth — crops less than
30 % visible removed, so a box on a plant mostly cut by the image border is a false positive — and
against the full ground truth (every crop in view). Detection diagnostics split each detector's false
positives (boxes on cut plants, weeds, parts of a crop, several crops merged, bare soil) and misses
(cut at the border, interior; for ``crops`` also the plants its size prior rejected that ``vegetation``
found).

Split (fixed, so tuning cannot leak into the reported numbers): look seeds ≡ 0 (mod 4) are for tuning,
all others for reporting. ``--split tune`` / ``--split report`` take the first ``--looks`` seeds of that
split; ``--split all`` takes look seeds ``0 … looks-1`` and labels each run with its split.

    python bench/sim_tracking.py --split all --looks 8 --jobs 2 \\
        --markdown bench/results/sim_tracking.md --json bench/results/sim_tracking.json
    python bench/sim_tracking.py --look-seeds 5 --scenarios stop-and-go --save runs/   # one run, kept
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit

MOT_VISIBILITY = 0.3
TRACKERS = ("fieldmap", "lettucetrack", "sort")
DETECTORS = ("crops", "vegetation")
NAIVE = "naive+perfect"
NAIVE_MIN_AREA_PX = 50
NAIVE_MIN_LEVEL = 20
JPEG_QUALITY = 90
TARGET_HOTA = 90.0
# Natural scenario lengths at the default speeds (leave-reenter grows with the footprint): job ordering only.
_NATURAL_FRAMES = {"straight": 286, "back-and-forth": 550, "stop-and-go": 449, "leave-reenter": 850}


def split_of(look_seed: int) -> str:
    """``"tune"`` for look seeds ≡ 0 (mod 4), else ``"report"``."""
    return "tune" if look_seed % 4 == 0 else "report"


def look_seeds(split: str, looks: int) -> list[int]:
    """The first *looks* look seeds of *split* (``all``: ``0 … looks-1``)."""
    if split == "all":
        return list(range(looks))
    out, k = [], 0
    while len(out) < looks:
        if split_of(k) == split:
            out.append(k)
        k += 1
    return out


# ------------------------------------------------------------------------------------------ naive
def naive_boxes(image: np.ndarray) -> np.ndarray:
    """ExG ``2G − R − B`` (clipped to 0-255) → Otsu (≥ 20) → 8-connected components ≥ 50 px: ``(n, 4)``."""
    import cv2

    e = image[..., 1].astype(np.int16)
    e *= 2
    e -= image[..., 0]
    e -= image[..., 2]
    exg = np.clip(e, 0, 255).astype(np.uint8)
    level, _ = cv2.threshold(exg, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    _, mask = cv2.threshold(exg, max(level, NAIVE_MIN_LEVEL), 255, cv2.THRESH_BINARY)
    _, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    st = stats[1:]
    st = st[st[:, cv2.CC_STAT_AREA] >= NAIVE_MIN_AREA_PX]
    x, y, w, h = (st[:, k].astype(np.float64) for k in range(4))
    return np.column_stack([x, y, x + w, y + h]).reshape(-1, 4)


def _match(gt_xyxy: np.ndarray, det_xyxy: np.ndarray, thr: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Hungarian matches at IoU ≥ thr: ``(pairs (k, 2) gt→det, iou (n_gt, n_det))``."""
    from rowsight.core.assignment import assign_max_matches
    from rowsight.core.boxes import box_iou

    iou = box_iou(gt_xyxy, det_xyxy)
    if iou.size == 0:
        return np.zeros((0, 2), np.int64), iou
    return assign_max_matches(1.0 - iou, max_cost=1.0 - thr).matches, iou


# ------------------------------------------------------------------------------------------ diagnostics
_DIAG_KEYS = ("tp_mot", "fp_mot", "fn_mot", "tp_full", "fp_full", "fn_full", "fp_cut", "fp_weed", "fp_partial",
              "fp_merged", "fp_soil", "fn_cut", "fn_border", "fn_interior", "iou_sum")


def _diagnose(acc: dict[str, int], det: np.ndarray, crop_xyxy: np.ndarray, crop_vis: np.ndarray,
              weed_xyxy: np.ndarray) -> np.ndarray:
    """Add one frame's detection counts to *acc*; returns the matched crop rows."""
    from rowsight.core.boxes import box_centers, box_iou

    pairs, iou = _match(crop_xyxy, det)
    matched_gt = pairs[:, 0] if len(pairs) else np.zeros(0, np.int64)
    matched_det = np.zeros(len(det), bool)
    matched_det[pairs[:, 1]] = True
    cut = crop_vis < MOT_VISIBILITY
    acc["tp_full"] += len(pairs)
    acc["iou_sum"] += float(iou[pairs[:, 0], pairs[:, 1]].sum()) if len(pairs) else 0.0
    acc["fp_full"] += int((~matched_det).sum())
    acc["fn_full"] += len(crop_xyxy) - len(pairs)
    on_cut = int(cut[matched_gt].sum())
    acc["fp_cut"] += on_cut
    acc["tp_mot"] += len(pairs) - on_cut
    unmatched_gt = np.setdiff1d(np.arange(len(crop_xyxy)), matched_gt)
    acc["fn_cut"] += int(cut[unmatched_gt].sum())
    acc["fn_border"] += int(((crop_vis[unmatched_gt] >= MOT_VISIBILITY) & (crop_vis[unmatched_gt] < 1.0)).sum())
    acc["fn_interior"] += int((crop_vis[unmatched_gt] >= 1.0).sum())
    acc["fn_mot"] += int((~cut[unmatched_gt]).sum())
    um = np.flatnonzero(~matched_det)
    if len(um):
        d = det[um]
        centres = box_centers(crop_xyxy) if len(crop_xyxy) else np.zeros((0, 2))
        inside = ((centres[None, :, 0] >= d[:, None, 0]) & (centres[None, :, 0] <= d[:, None, 2])
                  & (centres[None, :, 1] >= d[:, None, 1]) & (centres[None, :, 1] <= d[:, None, 3]))
        merged = inside.sum(axis=1) >= 2
        partial = (iou[:, um] > 0.1).any(axis=0) if iou.size else np.zeros(len(um), bool)
        weed = (box_iou(weed_xyxy, d) >= 0.3).any(axis=0) if len(weed_xyxy) else np.zeros(len(um), bool)
        acc["fp_merged"] += int(merged.sum())
        acc["fp_partial"] += int((partial & ~merged).sum())
        acc["fp_weed"] += int((weed & ~partial & ~merged).sum())
        acc["fp_soil"] += int((~weed & ~partial & ~merged).sum())
    acc["fp_mot"] += len(um) + on_cut
    return matched_gt


def _rates(acc: dict[str, int]) -> dict[str, float]:
    def ratio(a: int, b: int) -> float:
        return a / b if b else 1.0

    return {"precision_mot": ratio(acc["tp_mot"], acc["tp_mot"] + acc["fp_mot"]),
            "recall_mot": ratio(acc["tp_mot"], acc["tp_mot"] + acc["fn_mot"]),
            "precision_full": ratio(acc["tp_full"], acc["tp_full"] + acc["fp_full"]),
            "recall_full": ratio(acc["tp_full"], acc["tp_full"] + acc["fn_full"]),
            "mean_iou": acc["iou_sum"] / acc["tp_full"] if acc["tp_full"] else 0.0}


# ------------------------------------------------------------------------------------------ one run
def _records(frames: list[int], ids: list[np.ndarray], boxes: list[np.ndarray]):
    from rowsight.io.mot import MotRecords

    n = sum(len(i) for i in ids)
    if n == 0:
        return MotRecords.empty()
    return MotRecords(np.concatenate([np.full(len(i), f, np.int64) for f, i in zip(frames, ids, strict=True)]),
                      np.concatenate(ids).astype(np.int64), np.concatenate(boxes).reshape(n, 4), np.ones(n))


def _metrics(m: Any) -> dict[str, Any]:
    d = {k: v for k, v in m.as_dict().items() if k != "spray"}
    d["spray"] = {k: v for k, v in m.spray.as_dict().items() if not isinstance(v, dict)}
    return d


def run_name(scenario: str, look: int, seed: int) -> str:
    return f"{scenario}-look{look}-seed{seed}"


def run_one(job: dict[str, Any]) -> dict[str, Any]:
    """Simulate, detect, track and score one (scenario, look seed, motion seed)."""
    import cv2

    from rowsight.core.config import to_mapping
    from rowsight.core.frame import Frame
    from rowsight.detect.base import create_detector
    from rowsight.eval.mot import evaluate_mot
    from rowsight.io.mot import detections_to_mot, tracks_to_mot, write_mot
    from rowsight.sim.registry import SIMULATORS
    from rowsight.sim.topdown import describe_look, gt_records, random_look, write_sequence
    from rowsight.track.base import create_tracker

    t0, c0 = time.perf_counter(), time.process_time()
    sc, look, seed = job["scenario"], job["look"], job["seed"]
    cfg = random_look(look)
    sim = SIMULATORS.build("topdown", cfg)
    run = sim.run(sc, seed=seed)
    natural = len(run)
    capped = job["max_frames"] is not None and natural > job["max_frames"]
    if capped:
        run = sim.run(sc, seed=seed, frames=job["max_frames"])
    n = len(run)
    cam = run.camera
    detectors = {name: create_detector(name, **({"camera": cam} if name == "crops" else {}))
                 for name in job["detectors"]}
    methods = [f"{d}+{t}" for d in job["detectors"] for t in job["trackers"]]
    trackers = {m: create_tracker(m.split("+")[1], camera=cam) for m in methods}
    out_tracks: dict[str, dict[int, Any]] = {m: {} for m in methods}
    dets_by: dict[str, dict[int, Any]] = {d: {} for d in job["detectors"]}
    naive_f: list[int] = []
    naive_ids: list[np.ndarray] = []
    naive_boxes_l: list[np.ndarray] = []
    next_fp_id = 1_000_000
    prev_fp_boxes, prev_fp_ids = np.zeros((0, 4)), np.zeros(0, np.int64)
    free_ids: list[int] = []
    diag = {d: dict.fromkeys(_DIAG_KEYS, 0) for d in [*job["detectors"], NAIVE]}
    size_prior = {"rejected": 0, "gained": 0, "rejected_diam_m": []}
    save = Path(job["save"]) / run_name(sc, look, seed) if job["save"] else None
    if save is not None:
        (save / "img1").mkdir(parents=True, exist_ok=True)
    params = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]
    mpp = cam.metres_per_pixel()
    for i in range(n):
        src = run.frame(i)
        _, buf = cv2.imencode(".jpg", src.image, params)
        if save is not None:
            (save / "img1" / f"{i + 1:06d}.jpg").write_bytes(buf.tobytes())
        img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        frame = Frame(img, i, src.t_s, src.odometry, name=src.name)
        truth = run.truth(i)
        crops_t = truth.crops()
        weeds_xyxy = truth.xyxy[truth.class_ids != 0]
        f = i + 1
        matched: dict[str, set[int]] = {}
        for dname, det in detectors.items():
            d = det.detect(frame)
            dets_by[dname][f] = d
            rows = _diagnose(diag[dname], d.xyxy, crops_t.xyxy, crops_t.visibility, weeds_xyxy)
            matched[dname] = {int(r) for r in rows if crops_t.visibility[r] >= MOT_VISIBILITY}
            for m in methods:
                if m.startswith(dname + "+"):
                    out_tracks[m][f] = trackers[m].update(
                        d, image=img, odometry=frame.odometry if job["odometry"] else None, t_s=frame.t_s)
        if "crops" in matched and "vegetation" in matched:
            lost = matched["vegetation"] - matched["crops"]
            size_prior["rejected"] += len(lost)
            size_prior["gained"] += len(matched["crops"] - matched["vegetation"])
            for r in lost:
                x0, y0, x1, y1 = crops_t.xyxy[r]
                size_prior["rejected_diam_m"].append(float(max(x1 - x0, y1 - y0) * mpp))
        nb = naive_boxes(img)
        _diagnose(diag[NAIVE], nb, crops_t.xyxy, crops_t.visibility, weeds_xyxy)
        pairs, _ = _match(crops_t.xyxy, nb)
        ids = np.full(len(nb), -1, np.int64)
        ids[pairs[:, 1]] = crops_t.ids[pairs[:, 0]]
        # False positives get fresh ids; one that overlaps (IoU ≥ 0.5) a false positive of the previous
        # frame keeps its id, and an id left unused for a frame is recycled. Scores hardly depend on
        # false positives' ids (CLEAR, Identity and HOTA at α ≥ 0.5 never pair them with ground truth),
        # but TrackEval's Identity step needs memory quadratic in the number of ids.
        fp = np.flatnonzero(ids < 0)
        if len(fp) and len(prev_fp_boxes):
            link, _ = _match(prev_fp_boxes, nb[fp])
            ids[fp[link[:, 1]]] = prev_fp_ids[link[:, 0]]
        for k in np.flatnonzero(ids < 0):
            if free_ids:
                ids[k] = free_ids.pop()
            else:
                ids[k] = next_fp_id
                next_fp_id += 1
        free_ids.extend(int(x) for x in np.setdiff1d(prev_fp_ids, ids[fp]))  # reusable from the next frame on
        prev_fp_boxes, prev_fp_ids = nb[fp], ids[fp]
        naive_f.append(f)
        naive_ids.append(ids)
        naive_boxes_l.append(nb)
    gts = {"mot": gt_records(run, MOT_VISIBILITY), "full": gt_records(run)}
    recs = {m: tracks_to_mot(out_tracks[m]) for m in methods}
    recs[NAIVE] = _records(naive_f, naive_ids, naive_boxes_l)
    tracking = {m: {g: _metrics(evaluate_mot(gt, rec, num_frames=n)) for g, gt in gts.items()}
                for m, rec in recs.items()}
    detection = {d: {**diag[d], **_rates(diag[d])} for d in diag}
    if size_prior["rejected_diam_m"]:
        size_prior["rejected_median_diam_m"] = float(np.median(size_prior["rejected_diam_m"]))
    size_prior.pop("rejected_diam_m")
    if save is not None:
        write_sequence(run, save, min_visibility=MOT_VISIBILITY, jpeg_quality=JPEG_QUALITY,
                       extra_meta={"look_seed": look}, write_images=False)
        write_mot(save / "gt" / "gt_all.txt", gts["full"], kind="gt")
        for dname, per in dets_by.items():
            write_mot(save / "bench" / f"{dname}.det.txt", detections_to_mot(per), kind="det")
        for m, rec in recs.items():
            write_mot(save / "bench" / f"{m}.txt", rec, kind="tracks")
    k = cam.intrinsics
    return {"scenario": sc, "look": look, "seed": seed, "split": split_of(look), "frames": n,
            "natural_frames": natural, "capped": capped, "look_desc": describe_look(cfg),
            "resolution": [k.width_px, k.height_px], "mm_per_px": 1e3 * mpp,
            "detection": detection, "size_prior": size_prior, "tracking": tracking,
            "seconds": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
            "look_config": to_mapping(cfg)}


# ------------------------------------------------------------------------------------------ pool
def _init_worker(cores: Any) -> None:
    import cv2

    cv2.setNumThreads(1)
    core = cores.get()
    if hasattr(os, "sched_setaffinity") and core is not None:
        os.sched_setaffinity(0, {core})


def run_all(jobs: list[dict[str, Any]], n_jobs: int) -> list[dict[str, Any]]:
    """Run *jobs* on *n_jobs* processes (one core each); progress on stderr."""
    results: list[dict[str, Any]] = []
    t0 = time.perf_counter()

    def report(r: dict[str, Any]) -> None:
        results.append(r)
        tr = r["tracking"]
        parts = [f"{m} {tr[m]['mot']['hota']:.1f}" for m in tr if m.endswith("fieldmap") or m == NAIVE]
        print(f"[{len(results)}/{len(jobs)} {time.perf_counter() - t0:5.0f}s] {r['scenario']} look {r['look']} "
              f"seed {r['seed']} ({r['frames']} frames, {r['seconds']:.0f}s): HOTA " + ", ".join(parts),
              file=sys.stderr, flush=True)

    # longest first (frames × pixels), for an even load
    order = sorted(jobs, key=lambda j: -j["cost"])
    if n_jobs <= 1:
        import cv2

        cv2.setNumThreads(1)
        for j in order:
            report(run_one(j))
    else:
        ctx = mp.get_context("spawn")
        cores = ctx.Queue()
        avail = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        for k in range(n_jobs):
            cores.put(avail[k % len(avail)] if avail else None)
        with ctx.Pool(n_jobs, initializer=_init_worker, initargs=(cores,)) as pool:
            for r in pool.imap_unordered(run_one, order, chunksize=1):
                report(r)
    return sorted(results, key=lambda r: (r["look"], r["scenario"], r["seed"]))


# ------------------------------------------------------------------------------------------ tables
def _cmd(r: dict[str, Any], max_frames: int | None) -> str:
    name = run_name(r["scenario"], r["look"], r["seed"])
    frames = f" --frames {r['frames']}" if r["capped"] else ""
    return (f"`rowsight simulate topdown --scenario {r['scenario']} --seed {r['seed']} --look-seed {r['look']}"
            f"{frames} --min-visibility 0.3 --out runs/{name}` then `rowsight track runs/{name} --tracker "
            f"fieldmap --out runs/{name}.txt` (vegetation detector) or `python bench/sim_tracking.py --look-seeds "
            f"{r['look']} --scenarios {r['scenario']} --seeds {r['seed']}"
            f"{'' if max_frames == 600 else f' --max-frames {max_frames}'} --save runs`")


def _summary_rows(results: list[dict[str, Any]], methods: list[str], gt: str) -> list[str]:
    lines = ["| method | runs | min HOTA | median HOTA | spread (min–max) | min DetA | min AssA | max dup. sprays "
             "| max merged ids | runs HOTA < 90 | runs with a duplicate | total dup. / plants |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for m in methods:
        ms = [r["tracking"][m][gt] for r in results]
        if not ms:
            continue
        h = np.array([x["hota"] for x in ms])
        dup = [x["spray"]["duplicates"] for x in ms]
        plants = sum(x["spray"]["plants"] for x in ms)
        lines.append(
            f"| {m} | {len(ms)} | {h.min():.1f} | {np.median(h):.1f} | {h.min():.1f}–{h.max():.1f} "
            f"| {min(x['deta'] for x in ms):.1f} | {min(x['assa'] for x in ms):.1f} | {max(dup)} "
            f"| {max(x['spray']['merged_ids'] for x in ms)} | {int((h < TARGET_HOTA).sum())} "
            f"| {sum(d > 0 for d in dup)} | {sum(dup)} / {plants} |")
    return lines


def _worst(results: list[dict[str, Any]], method: str, k: int, max_frames: int | None) -> list[str]:
    rs = sorted(results, key=lambda r: r["tracking"][method]["mot"]["hota"])[:k]
    lines = [f"Worst {len(rs)} runs of **{method}** (MOTChallenge GT):", "",
             "| scenario | look | seed | split | HOTA | DetA | AssA | dup. | merged | naive+perfect HOTA "
             "| look |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rs:
        m = r["tracking"][method]["mot"]
        lines.append(f"| {r['scenario']} | {r['look']} | {r['seed']} | {r['split']} | {m['hota']:.1f} "
                     f"| {m['deta']:.1f} | {m['assa']:.1f} | {m['spray']['duplicates']} | {m['spray']['merged_ids']} "
                     f"| {r['tracking'][NAIVE]['mot']['hota']:.1f} | {r['look_desc']} |")
    lines += ["", "Re-create them:", ""] + [f"* {r['scenario']} look {r['look']} seed {r['seed']}: "
                                            f"{_cmd(r, max_frames)}" for r in rs]
    return lines


def _per_look(results: list[dict[str, Any]], methods: list[str]) -> list[str]:
    looks = sorted({r["look"] for r in results})
    show = [m for m in methods if m.endswith("fieldmap")] + [NAIVE]
    lines = ["| look | split | " + " | ".join(f"{m} min HOTA (DetA/AssA)" for m in show)
             + " | look |", "|---|---|" + "---|" * len(show) + "---|"]
    for lk in looks:
        rs = [r for r in results if r["look"] == lk]
        cells = []
        for m in show:
            worst = min(rs, key=lambda r: r["tracking"][m]["mot"]["hota"])["tracking"][m]["mot"]
            cells.append(f"{worst['hota']:.1f} ({worst['deta']:.1f}/{worst['assa']:.1f})")
        lines.append(f"| {lk} | {rs[0]['split']} | " + " | ".join(cells) + f" | {rs[0]['look_desc']} |")
    return lines


def _loca(results: list[dict[str, Any]], methods: list[str]) -> list[str]:
    """LocA of every method, and the detectors' own mean IoU: box fit (detector) versus box reporting (tracker)."""
    looks = sorted({r["look"] for r in results})
    dets = sorted({d for r in results for d in r["detection"]})
    lines = ["| look | " + " | ".join(f"{m} LocA" for m in methods) + " | "
             + " | ".join(f"{d} mean IoU" for d in dets) + " |", "|---|" + "---|" * (len(methods) + len(dets))]
    for lk in looks:
        rs = [r for r in results if r["look"] == lk]
        loca = [np.mean([r["tracking"][m]["mot"]["loca"] for r in rs]) for m in methods]
        miou = []
        for d in dets:
            tp = sum(r["detection"][d]["tp_full"] for r in rs)
            miou.append(sum(r["detection"][d]["iou_sum"] for r in rs) / tp if tp else 0.0)
        lines.append(f"| {lk} | " + " | ".join(f"{x:.1f}" for x in loca) + " | "
                     + " | ".join(f"{x:.3f}" for x in miou) + " |")
    return lines


def _detection_table(results: list[dict[str, Any]], detectors: list[str]) -> list[str]:
    looks = sorted({r["look"] for r in results})
    lines = ["| look | detector | P (MOT) | R (MOT) | P (full) | R (full) | mean IoU | FP: cut <30 % | FP: weed "
             "| FP: part of a crop | FP: merged crops | FP: soil | FN: cut <30 % | FN: border | FN: interior "
             "| size prior rejected (median size) |", "|---|---|" + "---|" * 14]
    for lk in looks:
        rs = [r for r in results if r["look"] == lk]
        for d in [*detectors, NAIVE]:
            acc = {k: sum(r["detection"][d][k] for r in rs) for k in _DIAG_KEYS}
            rt = _rates(acc)
            sp = ""
            if d == "crops" and "vegetation" in detectors:
                rej = sum(r["size_prior"]["rejected"] for r in rs)
                diam = [r["size_prior"].get("rejected_median_diam_m") for r in rs]
                diam = [x for x in diam if x is not None]
                sp = f"{rej} of {acc['tp_mot'] + acc['fn_mot']}" + (f" ({100 * np.median(diam):.1f} cm)" if diam
                                                                     else "")
            lines.append(
                f"| {lk} | {d} | {rt['precision_mot']:.3f} | {rt['recall_mot']:.3f} | {rt['precision_full']:.3f} "
                f"| {rt['recall_full']:.3f} | {rt['mean_iou']:.3f} | {acc['fp_cut']} | {acc['fp_weed']} "
                f"| {acc['fp_partial']} "
                f"| {acc['fp_merged']} | {acc['fp_soil']} | {acc['fn_cut']} | {acc['fn_border']} "
                f"| {acc['fn_interior']} | {sp} |")
    return lines


def render(results: list[dict[str, Any]], args: argparse.Namespace, wall_s: float) -> str:
    methods = [f"{d}+{t}" for d in args.detectors for t in args.trackers] + [NAIVE]
    report = [r for r in results if r["split"] == "report"]
    frames = sum(r["frames"] for r in results)
    cpu = sum(r["cpu_s"] for r in results)
    out = ["# Simulated tracking over random looks\n",
           f"`python bench/sim_tracking.py {' '.join(args.argv)}` — {len(results)} runs "
           f"({len({r['look'] for r in results})} looks × {len(args.scenarios)} scenarios × {len(args.seeds)} "
           f"seeds), {frames} frames, at most {args.max_frames} frames a run; {wall_s / 60:.1f} min wall on "
           f"{args.jobs} process(es), {cpu / 60:.1f} CPU-min ({1e3 * cpu / max(frames, 1):.0f} ms a frame for "
           f"rendering, JPEG, 3 detectors, {len(methods) - 1} trackers, scoring). "
           f"Frames take a JPEG q{JPEG_QUALITY} round trip. MOTChallenge GT: crops "
           f"< 30 % visible removed (boxes on them count as false positives); full GT: every crop in view. "
           f"Split: look seeds ≡ 0 (mod 4) tune, the others report. Target: HOTA ≥ {TARGET_HOTA:.0f} and no "
           f"duplicate spray on every run.\n"]
    for title, rs in (("report looks", report), ("all looks", results)):
        if not rs or (title == "all looks" and len(rs) == len(report)):
            continue
        out += [f"## MOTChallenge GT, {title} ({len(rs)} runs)\n", *_summary_rows(rs, methods, "mot"), ""]
        out += [f"## Full GT, {title} ({len(rs)} runs)\n", *_summary_rows(rs, methods, "full"), ""]
    out += ["## Per look: worst scenario (MOTChallenge GT)\n", *_per_look(results, methods), ""]
    out += ["## Per look: localisation (mean over scenarios, MOTChallenge GT)\n", *_loca(results, methods), ""]
    for m in methods:
        if m.endswith("fieldmap"):
            out += [f"## Worst runs: {m}\n", *_worst(results, m, args.worst, args.max_frames), ""]
    out += ["## Detection diagnostics per look (all scenarios)\n",
            "FP: cut = a box on a crop less than 30 % visible (a false positive only for the MOTChallenge GT); "
            "weed = IoU ≥ 0.3 with a weed; part of a crop = IoU 0.1–0.5 with a crop (fragment, loose box); "
            "merged = the box holds the centres of ≥ 2 crops; soil = none of these. FN: cut/border/interior "
            "by the missed crop's visible fraction (< 0.3 / 0.3–1 / 1). Size prior rejected: crops ≥ 30 % "
            "visible that `vegetation` matched and `crops` did not (median longest side on the ground).\n",
            *_detection_table(results, args.detectors), ""]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    from rowsight.sim.topdown import SCENARIOS, random_look

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--split", choices=("tune", "report", "all"), default="all",
                   help="look seeds: tune (≡ 0 mod 4), report (the others) or all (0 … looks-1)")
    p.add_argument("--looks", type=int, default=8, help="number of look seeds")
    p.add_argument("--look-seeds", type=int, nargs="+", help="explicit look seeds (overrides --split/--looks)")
    p.add_argument("--scenarios", nargs="+", default=SCENARIOS.names())
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="motion/field seeds")
    p.add_argument("--max-frames", type=int, default=600,
                   help="cap on frames per run; longer scenarios are planned to fill this many (0: none)")
    p.add_argument("--trackers", nargs="+", default=list(TRACKERS))
    p.add_argument("--detectors", nargs="+", default=list(DETECTORS))
    p.add_argument("--odometry", action="store_true", help="also give the trackers the simulated wheel odometry")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (one core each)")
    p.add_argument("--worst", type=int, default=8, help="worst runs listed per fieldmap method")
    p.add_argument("--save", type=Path, help="write every run's MOTChallenge folder (gt.txt MOTChallenge style, "
                                             "gt/gt_all.txt full, bench/*.det.txt and bench/<method>.txt) here")
    p.add_argument("--markdown", type=Path)
    p.add_argument("--json", type=Path)
    a = p.parse_args(argv)
    a.argv = list(sys.argv[1:] if argv is None else argv)
    a.max_frames = a.max_frames or None
    looks = a.look_seeds if a.look_seeds else look_seeds(a.split, a.looks)
    jobs = []
    for lk in looks:
        cfg = random_look(lk)
        px = cfg.width_px * cfg.height_px
        for sc in a.scenarios:
            for seed in a.seeds:
                est = min(_NATURAL_FRAMES.get(sc, 600), a.max_frames or 10**6)
                jobs.append({"scenario": sc, "look": lk, "seed": seed, "max_frames": a.max_frames,
                             "trackers": list(a.trackers), "detectors": list(a.detectors),
                             "odometry": a.odometry, "save": str(a.save) if a.save else None,
                             "cost": px * est})
    print(f"{len(jobs)} runs: looks {looks}, scenarios {a.scenarios}, seeds {a.seeds}, {a.jobs} process(es)",
          file=sys.stderr)
    t0 = time.perf_counter()
    results = run_all(jobs, a.jobs)
    wall = time.perf_counter() - t0
    text = render(results, a, wall)
    data = {"args": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(a).items()},
            "wall_s": wall, "split_rule": "tune: look seed % 4 == 0; report: the others", "runs": results}
    emit(text, a.markdown, a.json, data)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
