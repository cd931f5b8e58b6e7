"""LettuceMOT replay benchmark: trackers on many trajectories, seeds and noise models; worst case and spread.

The real LettuceMOT B&F1 trajectory (boxes only) is turned into 13 trajectories
(:func:`rowsight.sim.trajectories.standard_trajectories`: original, reversed, sub-sampled ×2 and ×3,
late start, start at the turnaround, two spatial crops, two mirrors, stops, zig-zag, reverse-forward-
reverse) and replayed through two noise models (:data:`rowsight.sim.replay.NOISE_PRESETS`: ``white``,
independent jitter/misses/false positives; ``field``, correlated jitter, burst and shadow misses, weeds
fixed in the field and merged neighbours) at 1×, 2× and 4× strength, with many seeds. Every tracker
sees the same detections; metrics come from TrackEval (:mod:`rowsight.eval.mot`) with the spray-once
counts. A reference row, ``oracle``, scores the detections themselves labelled with their true source
(plants keep their ids, each weed gets its own, random false positives are dropped; no prediction
through misses): what the detections allow without any tracking error. Tables give, per tracker, the
worst case, the median and the best of HOTA and IDF1, the most duplicate sprays and merged ids of any
run, and how many runs miss the targets (0 duplicate sprays, IDF1 ≥ 97, HOTA ≥ 85; the targets are for
1×). Latency is the time spent in ``update`` per frame, one pinned core per process.

Split: the tuning set is the seeds :data:`TUNE_SEEDS` on the trajectories :data:`TUNE_TRAJECTORIES`;
every other (trajectory, seed) is the report set, so seven trajectories are never tuned on and every
trajectory has report seeds. Tune with ``--split tune``, publish ``--split report`` (or ``all``, which
shows both and counts failures per split).

Run (the peers need their own venv, see ``bench/peers.py``; without it they are reported "not run")::

    python bench/lettucemot.py ../shared/data/lettucemot/BF1/gt.txt --jobs 2 \\
        --markdown bench/results/lettucemot.md --json bench/results/lettucemot.json
    python bench/lettucemot.py ../shared/data/lettucemot/BF1/gt.txt --trackers fieldmap --scales 1 --jobs 2
    python bench/lettucemot.py ../shared/data/lettucemot/BF1/gt.txt --case zigzag:7:field:1   # one run, detail
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import emit
from peers import PEERS, Run, _pin_one_core, peer_status, run_peer, run_rowsight
from rowsight.core.assignment import assign_max_matches
from rowsight.core.boxes import box_iou
from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.io.mot import MotRecords, read_mot
from rowsight.sim.replay import (
    NOISE_PRESETS,
    ORIGIN_MERGED,
    ORIGIN_RANDOM_FP,
    ORIGIN_WEED,
    noise_preset,
    replay_detections,
)
from rowsight.sim.trajectories import STANDARD_NAMES, Trajectory, standard_trajectories

OURS = ("fieldmap", "lettucetrack", "sort")
#: Pseudo-tracker: the detections with their true ids (:func:`oracle_tracks`), a reference row.
ORACLE = "oracle"
ORACLE_WEED_ID0 = 1_000_000
DEFAULT_GT = Path(os.environ.get("ROWSIGHT_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")) / (
    "lettucemot/BF1/gt.txt"
)
IMAGE_SIZE = (810, 1080)
#: The tuning set: these seeds on these trajectories. Everything else is the report set.
TUNE_TRAJECTORIES = ("original", "reversed", "sub2", "late_start", "mirror_x", "stops")
TUNE_SEEDS = (0, 1, 2, 3, 4)
#: Targets on every run at 1× noise.
TARGET_HOTA, TARGET_IDF1, TARGET_DUPLICATES = 85.0, 97.0, 0
#: Noise presets the HOTA and IDF1 targets apply to (the duplicate target applies to all).
SCORE_TARGET_NOISES = ("white",)


def split_of(trajectory: str, seed: int) -> str:
    """``"tune"`` for the tuning set (:data:`TUNE_SEEDS` × :data:`TUNE_TRAJECTORIES`), else ``"report"``."""
    return "tune" if trajectory in TUNE_TRAJECTORIES and seed in TUNE_SEEDS else "report"


@dataclass(frozen=True)
class Case:
    """One replay: a trajectory, a seed, a noise preset and its strength."""

    trajectory: str
    seed: int
    noise: str
    scale: float

    @property
    def key(self) -> str:
        """``TRAJ:SEED:NOISE:SCALE``, what ``--case`` takes."""
        return f"{self.trajectory}:{self.seed}:{self.noise}:{self.scale:g}"

    @staticmethod
    def parse(text: str) -> Case:
        parts = text.split(":")
        if len(parts) != 4:
            raise ValueError(f"expected TRAJ:SEED:NOISE:SCALE, got {text!r}")
        return Case(parts[0], int(parts[1]), parts[2], float(parts[3]))


_TRAJECTORIES: dict[Path, dict[str, Trajectory]] = {}


def trajectories(gt_path: Path = DEFAULT_GT) -> dict[str, Trajectory]:
    """The standard trajectories of the ground truth at *gt_path* (read once per process)."""
    key = Path(gt_path).resolve()
    if key not in _TRAJECTORIES:
        _TRAJECTORIES[key] = standard_trajectories(read_mot(key), IMAGE_SIZE)
    return _TRAJECTORIES[key]


def _tracker_kwargs(name: str, size: tuple[int, int]) -> dict[str, Any]:
    """Tell the tracker the image size when it is not LettuceMOT's (the spatial crops)."""
    if tuple(size) == IMAGE_SIZE:
        return {}
    kwargs: dict[str, Any] = {"camera": Camera.nadir(width_px=size[0], height_px=size[1])}
    if name == "lettucetrack":
        kwargs["image_size"] = tuple(size)
    return kwargs


def _matches(gt: MotRecords, tracks: MotRecords) -> np.ndarray:
    """``(K, 3)`` (frame, plant id, track id): the spray-once matching of :mod:`rowsight.eval.spray_once`
    (per frame, IoU ≥ 0.5, most pairs then largest total IoU)."""
    out = []
    tr = tracks.by_frame()
    for f, gi in gt.by_frame().items():
        ti = tr.get(f)
        if ti is None:
            continue
        iou = box_iou(gt.xyxy[gi], tracks.xyxy[ti])
        a = assign_max_matches(np.where(iou > 0, 1.0 - iou, np.inf), max_cost=0.5 + 1e-12)
        out.append(np.column_stack([np.full(len(a.rows), f), gt.ids[gi[a.rows]], tracks.ids[ti[a.cols]]]))
    return np.concatenate(out) if out else np.zeros((0, 3), dtype=np.int64)


def _ranges(frames: Iterable[int]) -> str:
    """``"3-7, 12, 20-21"``."""
    f = sorted(set(int(x) for x in frames))
    if not f:
        return "-"
    cuts = np.flatnonzero(np.diff(f) > 1) + 1
    parts = np.split(np.asarray(f), cuts)
    return ", ".join(f"{p[0]}" if len(p) == 1 else f"{p[0]}-{p[-1]}" for p in parts)


def _treating(spray: Any) -> dict[int, list[int]]:
    """Plant → the ids that treat it (covering ids less merged ids that treated another plant first)."""
    first = getattr(spray, "first_plant_per_merged_id", {}) or {}
    return {p: [t for t in ids if t not in first or first[t] == p] for p, ids in spray.ids_per_plant.items()}


def oracle_tracks(detections: Mapping[int, Detections]) -> MotRecords:
    """The replay's detections labelled with their true source: plant boxes (and merged boxes) keep the
    plant id, a weed's boxes get one id per weed (``ORACLE_WEED_ID0 +`` its index), random false
    positives are left out. No prediction through misses: a reference for what the detections allow."""
    frames, ids, boxes = [], [], []
    for f in sorted(detections):
        d = detections[f]
        origin = d.data["origin"]
        keep = origin != ORIGIN_RANDOM_FP
        tid = np.where(origin == ORIGIN_WEED, ORACLE_WEED_ID0 + d.data["origin_id"], d.data["gt_id"])[keep]
        tid, first = np.unique(tid, return_index=True)  # one box per id and frame
        frames.append(np.full(len(tid), f, dtype=np.int64))
        ids.append(tid)
        boxes.append(d.xyxy[keep][first])
    if not frames:
        return MotRecords.empty()
    return MotRecords(np.concatenate(frames), np.concatenate(ids), np.concatenate(boxes).reshape(-1, 4),
                      np.ones(sum(len(i) for i in ids)))


def _run(name: str, dets: Mapping[int, Detections], size: tuple[int, int]) -> Run:
    if name == ORACLE:
        return Run(name, "ok", oracle_tracks(dets), np.zeros(len(dets)))
    if name in PEERS:
        return run_peer(name, dets)
    return run_rowsight(name, dets, **_tracker_kwargs(name, size))


def _score(name: str, case: Case, traj: Trajectory, dets: Any, detail: bool) -> dict[str, Any]:
    from rowsight.eval.mot import evaluate_mot

    run = _run(name, dets, traj.image_size)
    row: dict[str, Any] = {"tracker": name, "case": case.key, "trajectory": case.trajectory, "seed": case.seed,
                           "noise": case.noise, "scale": case.scale,
                           "split": split_of(case.trajectory, case.seed), "status": run.status}
    if run.status != "ok":
        return row
    m = evaluate_mot(traj.gt, run.records, num_frames=traj.num_frames, name=case.key)
    spray = m.spray.as_dict()
    treating = _treating(m.spray)
    row.update(
        hota=m.hota, deta=m.deta, assa=m.assa, idf1=m.idf1, mota=m.mota, idsw=m.idsw, ids=m.num_tracker_ids,
        **{k: v for k, v in spray.items() if isinstance(v, int)},
        duplicate_plants={str(p): ids for p, ids in treating.items() if len(ids) > 1},
        merged={str(t): p for t, p in m.spray.plants_per_merged_id.items()},
        median_ms=1e3 * float(np.median(run.latency_s)), p99_ms=1e3 * float(np.percentile(run.latency_s, 99)),
    )
    row["fails"] = failures(row)
    if detail:
        row["detail"] = _detail(traj.gt, run.records, dets, m.spray, treating)
    return row


def _source(d: Detections, box: np.ndarray) -> str:
    """What the detection under a track box came from (best IoU ≥ 0.3), for the ``--case`` detail."""
    if len(d) == 0:
        return "no detection"
    iou = box_iou(box[None], d.xyxy)[0]
    k = int(np.argmax(iou))
    if iou[k] < 0.3:
        return "no detection"
    origin, gid, oid = (int(d.data[c][k]) for c in ("origin", "gt_id", "origin_id"))
    if origin == ORIGIN_WEED:
        return f"weed {oid}"
    if origin == ORIGIN_RANDOM_FP:
        return "random FP"
    if origin == ORIGIN_MERGED:
        return f"merged box of plants {gid}+{oid}"
    return f"plant {gid}"


def _sources(tracks: MotRecords, dets: Mapping[int, Detections], tid: int) -> str:
    """``"plant 28: 108-150; weed 3: 147-148"``: the detections a track id sat on, frame by frame."""
    rows = np.flatnonzero(tracks.ids == tid)
    seen: dict[str, list[int]] = {}
    for r in rows:
        f = int(tracks.frame[r])
        seen.setdefault(_source(dets[f], tracks.xyxy[r]) if f in dets else "no detection", []).append(f)
    return "; ".join(f"{k}: {_ranges(v)}" for k, v in seen.items())


def _detail(gt: MotRecords, tracks: MotRecords, dets: Mapping[int, Detections], spray: Any,
            treating: dict[int, list[int]]) -> list[str]:
    """Lines: for every plant treated twice or more and every merged id, when each id was matched to
    which plant, and which detections (plant, weed, merged box, random false positive) the id sat on."""
    trip = np.unique(_matches(gt, tracks), axis=0)
    lines = []
    dup = [p for p, ids in treating.items() if len(ids) > 1]
    for p in dup:
        lines.append(f"plant {p}: in view frames {_ranges(gt.frame[gt.ids == p])}; treated by ids {treating[p]}")
        for t in treating[p]:
            on = trip[(trip[:, 1] == p) & (trip[:, 2] == t), 0]
            lines.append(f"  id {t}: matched to plant {p} in {len(on)} frame(s): {_ranges(on)}; "
                         f"id alive frames {_ranges(tracks.frame[tracks.ids == t])}")
            lines.append(f"    id {t} sat on: {_sources(tracks, dets, t)}")
    for t in sorted(spray.plants_per_merged_id):
        others = trip[trip[:, 2] == t]
        plants = sorted(set(others[:, 1].tolist()))
        lines.append(f"merged id {t} covers plants {plants}: " + "; ".join(
            f"plant {p} in {_ranges(others[others[:, 1] == p, 0])}" for p in plants))
        lines.append(f"    id {t} sat on: {_sources(tracks, dets, t)}")
    return lines


def failures(row: dict[str, Any]) -> list[str]:
    """Which targets a run misses (empty when it meets them all).

    Under ``white`` noise every target applies. Under ``field`` noise only the spray-once target does: its
    persistent weeds are detections a tracker must keep (a weed detected in most frames looks like a plant),
    so even the true ids (the oracle) stay below IDF1 97 in almost every run; the tables show the oracle's
    scores beside the trackers' instead.
    """
    out = []
    if row["duplicates"] > TARGET_DUPLICATES:
        out.append("duplicates")
    if row.get("noise", "white") in SCORE_TARGET_NOISES:
        if row["idf1"] < TARGET_IDF1:
            out.append("idf1")
        if row["hota"] < TARGET_HOTA:
            out.append("hota")
    return out


def _case_rows(case: Case, trackers: Sequence[str], gt_path: Path, detail: bool = False) -> list[dict[str, Any]]:
    traj = trajectories(gt_path)[case.trajectory]
    noise = noise_preset(case.noise, case.scale)
    dets = replay_detections(traj.gt, noise, case.seed, traj.image_size, traj.num_frames)
    return [_score(name, case, traj, dets, detail) for name in trackers]


def evaluate_case(
    tracker_name: str, trajectory: str, noise: str, scale: float, seed: int, *, gt_path: Path = DEFAULT_GT,
    detail: bool = False,
) -> dict[str, Any]:
    """Run one tracker on one replay and score it.

    Args:
        tracker_name: A rowsight tracker (``fieldmap``, ``lettucetrack``, ``sort``) or a peer.
        trajectory: One of :data:`rowsight.sim.trajectories.STANDARD_NAMES`.
        noise: A preset of :data:`rowsight.sim.replay.NOISE_PRESETS` (``white``, ``field``).
        scale: Noise strength (1 is the targets' level).
        seed: Replay seed.
        gt_path: The ground truth the trajectories are made from (LettuceMOT B&F1 by default).
        detail: Add ``"detail"``: lines saying, for every plant treated twice or more, when it was in view
            and in which frames each of its ids was matched to it, and which plants each merged id covered.

    Returns:
        ``{"tracker", "case", "split", "status", "hota", "idf1", …, "duplicates", "merged_ids",
        "duplicate_plants": {plant: ids}, "merged": {id: plants}, "fails": [targets missed]}``.
    """
    return _case_rows(Case(trajectory, int(seed), noise, float(scale)), [tracker_name], gt_path, detail)[0]


_CORES: list[int] = []


def _init_worker() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"
    ident = mp.current_process()._identity
    if _CORES and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {_CORES[(ident[0] - 1 if ident else 0) % len(_CORES)]})
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:
        pass


def _work(args: tuple[Case, tuple[str, ...], Path]) -> list[dict[str, Any]]:
    t0 = time.process_time()
    rows = _case_rows(*args)
    for r in rows:
        r["case_cpu_s"] = time.process_time() - t0  # the whole case (replay and every tracker)
    return rows


def run_all(cases: list[Case], trackers: Sequence[str], gt_path: Path, jobs: int) -> list[dict[str, Any]]:
    """Every case with every tracker, on *jobs* processes (one pinned core each); progress on stderr."""
    trajectories(gt_path)  # read before forking: the workers inherit it
    tasks = [(c, tuple(trackers), gt_path) for c in cases]
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()

    def report(i: int, got: list[dict[str, Any]]) -> None:
        rows.extend(got)
        el = time.perf_counter() - t0
        eta = el / i * (len(tasks) - i)
        worst = min((r for r in got if "hota" in r), key=lambda r: r["idf1"], default=None)
        what = (f"worst {worst['tracker']} HOTA {worst['hota']:.1f} IDF1 {worst['idf1']:.1f} "
                f"dup {worst['duplicates']}" if worst else "")
        print(f"[{i}/{len(tasks)}] {got[0]['case']:28s} {what}  ({el:.0f} s, eta {eta:.0f} s)", file=sys.stderr)

    if jobs <= 1:
        _pin_one_core()
        for i, t in enumerate(tasks, 1):
            report(i, _work(t))
    else:
        _CORES[:] = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        with mp.get_context("fork").Pool(jobs, initializer=_init_worker) as pool:
            for i, got in enumerate(pool.imap_unordered(_work, tasks), 1):
                report(i, got)
    order = {c.key: k for k, c in enumerate(cases)}
    return sorted(rows, key=lambda r: (order[r["case"]], trackers.index(r["tracker"])))


# ---------------------------------------------------------------------------------------- tables


def _trio(v: list[float]) -> str:
    return f"{min(v):.1f} / {np.median(v):.1f} / {max(v):.1f}"


def _fails(rows: list[dict[str, Any]]) -> str:
    n = [r for r in rows if r["fails"]]
    tune = sum(1 for r in n if r["split"] == "tune")
    return f"{len(n)} ({tune} + {len(n) - tune})"


def _summary_table(rows: list[dict[str, Any]], trackers: Sequence[str]) -> list[str]:
    out = ["| tracker | runs | HOTA worst / median / best | IDF1 worst / median / best | duplicate sprays: max "
           "(runs with any) | merged ids max | missed max | runs failing targets (tune + report) | "
           "median ms/frame |", "|---|---|---|---|---|---|---|---|---|"]
    for name in trackers:
        rs = [r for r in rows if r["tracker"] == name and "hota" in r]
        if not rs:
            continue
        dups = [r["duplicates"] for r in rs]
        out.append(f"| {name} | {len(rs)} | {_trio([r['hota'] for r in rs])} | {_trio([r['idf1'] for r in rs])} | "
                   f"{max(dups)} ({sum(d > 0 for d in dups)}) | {max(r['merged_ids'] for r in rs)} | "
                   f"{max(r['missed'] for r in rs)} | {_fails(rs)} | "
                   + ("- |" if name == ORACLE else f"{np.median([r['median_ms'] for r in rs]):.2f} |"))
    return out


def _per_trajectory(rows: list[dict[str, Any]], name: str) -> list[str]:
    oracle = any(r["tracker"] == ORACLE and "hota" in r for r in rows)
    extra = (" oracle HOTA / IDF1 median |", "---|") if oracle else ("", "")
    out = [f"Per trajectory ({name}):", "", "| trajectory | runs (tune) | HOTA worst / median | IDF1 worst / median | "
           "duplicate sprays max | merged ids max | runs failing |" + extra[0],
           "|---|---|---|---|---|---|---|" + extra[1]]
    for traj in STANDARD_NAMES:
        rs = [r for r in rows if r["tracker"] == name and r["trajectory"] == traj and "hota" in r]
        if not rs:
            continue
        h, i = [r["hota"] for r in rs], [r["idf1"] for r in rs]
        line = (f"| {traj} | {len(rs)} ({sum(r['split'] == 'tune' for r in rs)}) | {min(h):.1f} / "
                f"{np.median(h):.1f} | {min(i):.1f} / {np.median(i):.1f} | {max(r['duplicates'] for r in rs)} | "
                f"{max(r['merged_ids'] for r in rs)} | {sum(bool(r['fails']) for r in rs)} |")
        if oracle:
            orc = [r for r in rows if r["tracker"] == ORACLE and r["trajectory"] == traj and "hota" in r]
            line += (f" {np.median([r['hota'] for r in orc]):.1f} / {np.median([r['idf1'] for r in orc]):.1f} |"
                     if orc else " - |")
        out.append(line)
    return out


def _worst_runs(rows: list[dict[str, Any]], name: str, n: int) -> list[str]:
    rs = [r for r in rows if r["tracker"] == name and "hota" in r and r["scale"] == 1.0]
    bad = sorted(rs, key=lambda r: (-r["duplicates"], -r["merged_ids"], r["idf1"], r["hota"]))
    failing = [r for r in bad if r["fails"]]
    shown = failing[:n] if failing else bad[: min(n, 5)]
    head = (f"Runs of {name} at 1× that miss the targets ({len(failing)} of {len(rs)}; worst first, "
            f"{len(shown)} shown)" if failing else f"No run of {name} at 1× misses the targets; the 5 lowest IDF1")
    out = [head + "; reproduce with `--case CASE`:", "",
           "| case | split | HOTA | IDF1 | duplicate sprays | plants treated twice+ (plant: ids) | merged ids "
           "(id: plants) | misses |", "|---|---|---|---|---|---|---|---|"]
    for r in shown:
        dup = ", ".join(f"{p}: {ids}" for p, ids in r["duplicate_plants"].items()) or "-"
        mer = ", ".join(f"{t}: {p}" for t, p in r["merged"].items()) or "-"
        out.append(f"| `{r['case']}` | {r['split']} | {r['hota']:.1f} | {r['idf1']:.1f} | {r['duplicates']} | "
                   f"{dup} | {mer} | {', '.join(r['fails']) or '-'} |")
    return out


def render(rows: list[dict[str, Any]], trackers: Sequence[str], header: list[str], worst: int) -> str:
    lines = list(header)
    focus = next((t for t in ("fieldmap", *trackers)
                  if t != ORACLE and any(r["tracker"] == t and "hota" in r for r in rows)), None)
    scales = sorted({r["scale"] for r in rows})
    noises = [n for n in NOISE_PRESETS if any(r["noise"] == n for r in rows)]
    for scale in scales:
        for noise in noises:
            sel = [r for r in rows if r["scale"] == scale and r["noise"] == noise]
            lines += [f"**Noise {noise} {scale:g}×**" + (" (targets apply)" if scale == 1.0 else ""), ""]
            lines += [*_summary_table(sel, trackers), ""]
            if focus is not None:
                lines += [*_per_trajectory(sel, focus), ""]
    if focus is not None and 1.0 in scales:
        lines += [*_worst_runs(rows, focus, worst), ""]
    return "\n".join(lines)


def _header(gt_path: Path, cases: list[Case], trackers: Sequence[str], split: str, elapsed_s: float,
            jobs: int, cpu_s: float) -> list[str]:
    trajs = trajectories(gt_path)
    seeds = sorted({c.seed for c in cases})
    used = sorted({c.trajectory for c in cases}, key=STANDARD_NAMES.index)
    return [
        f"LettuceMOT B&F1 replay ({trajs['original'].num_frames} frames, "
        f"{len(np.unique(trajs['original'].gt.ids))} plants): {len(used)} trajectories × {len(seeds)} seeds "
        f"({seeds[0]}–{seeds[-1]}) × noise {', '.join(sorted({c.noise for c in cases}))} × scales "
        f"{', '.join(f'{s:g}×' for s in sorted({c.scale for c in cases}))}; split **{split}**; "
        f"{len(cases)} replays, {len(cases) * len(trackers)} tracker runs, {elapsed_s:.0f} s with --jobs {jobs} "
        f"({cpu_s:.0f} CPU s).",
        "",
        f"Trajectories (frames): {', '.join(f'{t} ({trajs[t].num_frames})' for t in used)}.",
        f"Tuning set: seeds {', '.join(map(str, TUNE_SEEDS))} on {', '.join(TUNE_TRAJECTORIES)}; "
        "everything else is the report set.",
        f"Targets (every run at 1×): 0 duplicate sprays; under white noise also IDF1 ≥ {TARGET_IDF1:g} and "
        f"HOTA ≥ {TARGET_HOTA:g} (under field noise the persistent weeds keep even the true ids, the oracle, "
        "below IDF1 97: compare with its row). Worst / median / best are over runs; failing counts are tune + "
        "report runs.",
        "",
    ]


def _print_case(rows: list[dict[str, Any]]) -> None:
    for r in rows:
        if r["status"] != "ok":
            print(f"{r['tracker']}: not run: {r['status']}")
            continue
        print(f"{r['tracker']} on {r['case']} ({r['split']} set): HOTA {r['hota']:.2f} IDF1 {r['idf1']:.2f} "
              f"IDSW {r['idsw']} ids {r['ids']}; duplicate sprays {r['duplicates']}, sprayed twice+ "
              f"{r['sprayed_multiple']}, missed {r['missed']}, merged ids {r['merged_ids']}; "
              f"misses targets: {', '.join(r['fails']) or 'none'}")
        for line in r.get("detail", []):
            print("  " + line)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("gt", type=Path, help="MOTChallenge gt.txt (LettuceMOT BF1/gt.txt)")
    p.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    p.add_argument("--scales", type=float, nargs="+", default=[1.0, 2.0, 4.0], help="noise multipliers")
    p.add_argument("--noise", nargs="+", default=list(NOISE_PRESETS), choices=list(NOISE_PRESETS))
    p.add_argument("--trajectories", nargs="+", default=list(STANDARD_NAMES), choices=list(STANDARD_NAMES))
    p.add_argument("--trackers", nargs="+", default=None,
                   help=f"default: {' '.join((*OURS, *PEERS, ORACLE))} ({ORACLE}: detections with their true ids)")
    p.add_argument("--split", choices=("tune", "report", "all"), default="all")
    p.add_argument("--jobs", type=int, default=1, help="processes, one pinned core each")
    p.add_argument("--case", help="run one case TRAJ:SEED:NOISE:SCALE and print the spray-once detail")
    p.add_argument("--worst", type=int, default=20, help="failing runs to list")
    p.add_argument("--markdown", type=Path)
    p.add_argument("--json", type=Path)
    a = p.parse_args(argv)
    if not a.gt.is_file():
        print(f"error: {a.gt}: expected a MOTChallenge gt.txt, got no such file", file=sys.stderr)
        return 2
    if a.case:
        try:
            case = Case.parse(a.case)
        except ValueError:
            case = Case("", 0, "", 1.0)
        if case.trajectory not in STANDARD_NAMES or case.noise not in NOISE_PRESETS:
            print(f"error: --case {a.case}: expected TRAJ:SEED:NOISE:SCALE with a trajectory of "
                  f"{', '.join(STANDARD_NAMES)} and a noise of {', '.join(NOISE_PRESETS)}", file=sys.stderr)
            return 2
        _pin_one_core()
        _print_case(_case_rows(case, a.trackers or ["fieldmap"], a.gt, detail=True))
        return 0
    trackers = list(a.trackers or (*OURS, *PEERS, ORACLE))
    status = {t: peer_status(t) for t in trackers if t in PEERS}
    runnable = [t for t in trackers if status.get(t, "ok") == "ok"]
    cases = [Case(t, s, n, sc) for sc in a.scales for n in a.noise for t in a.trajectories for s in a.seeds
             if a.split == "all" or split_of(t, s) == a.split]
    if not cases:
        print("error: no (trajectory, seed) in that split", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    rows = run_all(cases, runnable, a.gt, a.jobs) if runnable else []
    elapsed = time.perf_counter() - t0
    for r in rows:
        status.setdefault(r["tracker"], r["status"])
    cpu = sum({r["case"]: r.get("case_cpu_s", 0.0) for r in rows}.values())
    text = render(rows, runnable, _header(a.gt, cases, runnable, a.split, elapsed, a.jobs, cpu), a.worst)
    missing = {k: v for k, v in status.items() if v != "ok"}
    if missing:
        text += "\nNot run: " + "; ".join(f"{k}: {v}" for k, v in missing.items())
    data = {
        "gt": str(a.gt), "split": a.split, "jobs": a.jobs, "elapsed_s": elapsed, "cpu_s": cpu, "status": status,
        "tune": {"trajectories": list(TUNE_TRAJECTORIES), "seeds": list(TUNE_SEEDS)},
        "targets": {"hota": TARGET_HOTA, "idf1": TARGET_IDF1, "duplicates": TARGET_DUPLICATES},
        "noise": {f"{n}:{s:g}": noise_preset(n, s).as_dict() for n in a.noise for s in a.scales},
        "trajectories": {t: {"frames": tr.num_frames, "image_size": list(tr.image_size), "rows": len(tr.gt)}
                         for t, tr in trajectories(a.gt).items() if t in a.trajectories},
        "runs": rows,
    }
    emit(text, a.markdown, a.json, data)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
