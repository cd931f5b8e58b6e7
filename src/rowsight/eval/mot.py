"""Multi-object tracking metrics (HOTA, CLEAR, Identity), plus spray-once counts.

The scoring is done by a metrics library with TrackEval's metric classes and numbers:

* ``motrics`` (default, a dependency of rowsight): a compiled reimplementation of TrackEval's HOTA, CLEAR
  and Identity (``motrics.compat.trackeval.metrics``), numpy-only, MIT-licensed;
  ``tests/eval/test_mot_parity.py`` holds its numbers to TrackEval 1.3.0's within 1e-6.
* ``trackeval``: TrackEval 1.3.0 itself, the reference (optional: its wheel requires the GUI
  ``opencv-python``, so it is installed with ``pip install --no-deps trackeval==1.3.0``).

Both take the per-sequence data dict of TrackEval's metrics (``eval_sequence``) and combine sequences
with their own ``combine_sequences``. This module parses and cleans the input itself instead of using
TrackEval's file-based dataset classes (which raise on the slips real files have).

Preprocessing follows TrackEval's ``MotChallenge2DBox.get_preprocessed_seq_data``, adapted to plant
ground truth, which has no distractor classes:

* Ground-truth rows count when their class (column 8) is 1, or -1 when the file has no class column,
  and their "consider" flag (column 7) is not 0. Other rows are dropped from the ground truth with a
  warning; a tracker box on such an object is a false positive (TrackEval does the same for classes that
  are not distractors). No tracker box is removed.
* The tracker class column is ignored (TrackEval refuses classes above 1).
* Rows with a negative id (detections, not tracks) or a frame number below 1 are ignored with a warning
  that names the file; tracks in which *every* row has a negative id are refused (:class:`InputError`):
  a detection file scores 0 and says nothing about a tracker.
* A repeated ``(frame, id)`` pair keeps its first row, with a warning (TrackEval raises).
* Ids are relabelled ``0..n-1`` per sequence; similarity is box IoU.
* Sequence length (``num_frames``): the argument, else ``seqLength`` of ``seqinfo.ini`` (path route),
  else the last ground-truth frame. Ground-truth rows past it extend the sequence (warning: the length
  was wrong, the ground truth is not). Tracker rows past it are dropped (warning): no ground truth says
  whether they are right (TrackEval raises).
* Files (path route) whose rows have different numbers of values are read row by row (``read_mot``)
  with a warning naming the file and the first odd line.

Scores are percentages (0–100) as in the MOTChallenge kit; HOTA, DetA, AssA, AssRe, AssPr and LocA are
means over TrackEval's 19 IoU thresholds α = 0.05…0.95. With no tracker box at all TrackEval reports
LocA = 100 and MOTP = 0.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import logging
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.boxes import box_iou
from rowsight.core.errors import InputError, RowsightError
from rowsight.eval.spray_once import SprayOnceCounts, spray_once_counts
from rowsight.io.mot import MotRecords, keep_first_rows, read_mot, read_seqinfo

log = logging.getLogger(__name__)

#: The metric backends: name → (module with TrackEval's ``metrics.HOTA/CLEAR/Identity``, how to install it).
BACKENDS: dict[str, tuple[str, str]] = {
    "motrics": ("motrics.compat.trackeval", "it is a dependency of rowsight: pip install ."),
    "trackeval": ("trackeval", "pip install --no-deps trackeval==1.3.0 (the reference; its wheel pulls the GUI "
                               "opencv-python, which rowsight does not use)"),
}
DEFAULT_BACKEND = "motrics"
COMBINED = "COMBINED"
_PLANT_CLASSES = (1, -1)
_METRIC_CONFIG = {"THRESHOLD": 0.5, "PRINT_CONFIG": False}
_SEPARATORS = re.compile(r"[\s;]+")


#: MOTChallenge-style ground truth leaves out objects less visible than this (fraction of the box in view).
MOT_MIN_VISIBILITY = 0.3


def visible_ground_truth(gt: MotRecords, min_visibility: float = MOT_MIN_VISIBILITY) -> MotRecords:
    """*gt* without the rows whose visibility (9th column) is known and below *min_visibility*.

    Rows with no visibility (``-1``, as in LettuceMOT's ``gt.txt``) are kept: nothing says they are cut.
    """
    return gt.select((gt.visibility < 0) | (gt.visibility >= min_visibility))


@dataclass(frozen=True)
class MotMetrics:
    """Tracking scores of one sequence, or of several combined.

    Attributes:
        hota: Higher Order Tracking Accuracy, % (geometric mean of DetA and AssA).
        deta: Detection accuracy, %.
        assa: Association accuracy, %.
        assre: Association recall, %.
        asspr: Association precision, %.
        loca: Localisation accuracy (mean IoU of matched boxes), %.
        mota: Multiple Object Tracking Accuracy, % (can be negative).
        motp: Multiple Object Tracking Precision (mean IoU of CLEAR matches at IoU ≥ 0.5), %.
        idf1: Identity F1, %.
        idp: Identity precision, %.
        idr: Identity recall, %.
        idsw: Identity switches (CLEAR), count.
        frag: Track fragmentations (CLEAR), count.
        num_gt_ids: Ground-truth plants evaluated.
        num_tracker_ids: Tracker ids evaluated.
        num_frames: Frames in the sequence(s).
        spray: Spray-once counts (:mod:`rowsight.eval.spray_once`, IoU ≥ 0.5, one frame suffices).
    """

    hota: float
    deta: float
    assa: float
    assre: float
    asspr: float
    loca: float
    mota: float
    motp: float
    idf1: float
    idp: float
    idr: float
    idsw: int
    frag: int
    num_gt_ids: int
    num_tracker_ids: int
    num_frames: int
    spray: SprayOnceCounts

    def as_dict(self) -> dict[str, Any]:
        """Plain ``dict``: the scores and counts, with ``"spray"`` as a nested dict."""
        out: dict[str, Any] = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "spray"}
        out["spray"] = self.spray.as_dict()
        return out


def _import_backend(backend: str) -> ModuleType:
    """The module holding *backend*'s ``metrics.HOTA``, ``CLEAR`` and ``Identity``, imported quietly.

    Raises:
        InputError: *backend* is not one of :data:`BACKENDS`.
        RowsightError: The backend is not installed (one line saying how to install it).
    """
    if backend not in BACKENDS:
        raise InputError("MOT metrics backend", f"one of {', '.join(BACKENDS)}", repr(backend))
    module, hint = BACKENDS[backend]
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # TrackEval's __init__ prints about pycocotools
            return importlib.import_module(module)
    except ImportError as exc:
        raise RowsightError(f"MOT metrics backend {backend!r} is not installed ({exc}); {hint}") from None


def _drop(rec: MotRecords, bad: NDArray[np.bool_], what: str, why: str) -> MotRecords:
    n = int(bad.sum())
    if n == 0:
        return rec
    log.warning("%s: ignored %d row(s) %s", what, n, why)
    return rec.select(np.flatnonzero(~bad))


@dataclass(frozen=True)
class _Sources:
    """What warnings and errors call the ground truth and the tracks (file paths on the path route)."""

    gt: str
    tracks: str

    @staticmethod
    def named(name: str) -> _Sources:
        return _Sources(f"{name} ground truth", f"{name} tracks")


def _prepare(
    gt: MotRecords, tracks: MotRecords, num_frames: int | None, src: _Sources
) -> tuple[MotRecords, MotRecords, int]:
    """Clean ground truth and tracks as the module docstring says; returns them and the frame count."""
    if num_frames is not None and (int(num_frames) != num_frames or num_frames < 0):
        raise InputError(src.tracks, "num_frames as an integer >= 0", repr(num_frames))
    if len(tracks) and (tracks.ids < 0).all():
        raise InputError(src.tracks, "tracker rows with track ids >= 0",
                         f"a negative id on all {len(tracks)} rows (a detection file? `rowsight track` "
                         "gives one id per plant)")
    g, t = src.gt, src.tracks
    gt = _drop(gt, gt.frame < 1, g, "with a frame number < 1 (frames are 1-based)")
    tracks = _drop(tracks, tracks.frame < 1, t, "with a frame number < 1 (frames are 1-based)")
    gt = _drop(gt, ~np.isin(gt.classes, _PLANT_CLASSES), g, "whose class is not a plant (1 or -1)")
    gt = _drop(gt, gt.scores == 0, g, "marked 0 in the 'consider' column")
    gt = keep_first_rows(_drop(gt, gt.ids < 0, g, "with a negative id"), g)
    tracks = keep_first_rows(_drop(tracks, tracks.ids < 0, t, "with a negative id (detections, not tracks; "
                                                              "they count as nothing)"), t)
    if num_frames is None:
        n = gt.max_frame() if len(gt) else tracks.max_frame()
    else:
        n = int(num_frames)
        if gt.max_frame() > n:
            log.warning("%s: rows up to frame %d, past the %d-frame sequence; sequence extended",
                        g, gt.max_frame(), n)
            n = gt.max_frame()
    tracks = _drop(tracks, tracks.frame > n, t, f"past the last frame ({n})")
    return gt, tracks, n


def _metric_data(
    gt: MotRecords, tracks: MotRecords, num_frames: int, name: str, *, similarity: bool = True
) -> dict[str, Any]:
    """The per-sequence dict TrackEval's metrics read (ids relabelled to ``0..n-1``, IoU similarity).

    Boxes (``gt_dets``, ``tracker_dets``) are ``xyxy``: motrics computes its IoU from them, TrackEval
    reads ``similarity_scores`` (left empty when *similarity* is false).
    """
    gt_ids, gt_lab = np.unique(gt.ids, return_inverse=True)
    tr_ids, tr_lab = np.unique(tracks.ids, return_inverse=True)
    gt_rows, tr_rows = gt.by_frame(), tracks.by_frame()
    none = np.zeros(0, dtype=np.int64)
    data: dict[str, Any] = {k: [] for k in ("gt_ids", "tracker_ids", "gt_dets", "tracker_dets",
                                            "tracker_confidences", "similarity_scores")}
    for frame in range(1, num_frames + 1):
        gi, ti = gt_rows.get(frame, none), tr_rows.get(frame, none)
        data["gt_ids"].append(gt_lab[gi].astype(np.int64))
        data["tracker_ids"].append(tr_lab[ti].astype(np.int64))
        data["gt_dets"].append(np.ascontiguousarray(gt.xyxy[gi]))
        data["tracker_dets"].append(np.ascontiguousarray(tracks.xyxy[ti]))
        data["tracker_confidences"].append(tracks.scores[ti])
        if similarity:
            data["similarity_scores"].append(box_iou(gt.xyxy[gi], tracks.xyxy[ti]))
    data.update(
        num_timesteps=num_frames, num_gt_ids=len(gt_ids), num_tracker_ids=len(tr_ids),
        num_gt_dets=len(gt), num_tracker_dets=len(tracks), seq=name,
    )
    return data


def _needs_similarity(backend: ModuleType) -> bool:
    """Whether *backend*'s metrics read ``similarity_scores`` (TrackEval) rather than the boxes (motrics)."""
    return not backend.__name__.startswith("motrics")


def _metric_objects(backend: ModuleType) -> dict[str, Any]:
    with contextlib.redirect_stdout(io.StringIO()):
        return {
            "HOTA": backend.metrics.HOTA(),
            "CLEAR": backend.metrics.CLEAR(dict(_METRIC_CONFIG)),
            "Identity": backend.metrics.Identity(dict(_METRIC_CONFIG)),
        }


def _pct(x: Any) -> float:
    return float(100.0 * np.mean(x))


def _summary(
    res: Mapping[str, Mapping[str, Any]], counts: tuple[int, int, int], spray: SprayOnceCounts
) -> MotMetrics:
    h, c, i = res["HOTA"], res["CLEAR"], res["Identity"]
    return MotMetrics(
        hota=_pct(h["HOTA"]), deta=_pct(h["DetA"]), assa=_pct(h["AssA"]), assre=_pct(h["AssRe"]),
        asspr=_pct(h["AssPr"]), loca=_pct(h["LocA"]), mota=_pct(c["MOTA"]), motp=_pct(c["MOTP"]),
        idf1=_pct(i["IDF1"]), idp=_pct(i["IDP"]), idr=_pct(i["IDR"]), idsw=int(c["IDSW"]),
        frag=int(c["Frag"]), num_gt_ids=counts[0], num_tracker_ids=counts[1], num_frames=counts[2],
        spray=spray,
    )


@dataclass(frozen=True)
class _SeqResult:
    metrics: MotMetrics
    raw: dict[str, dict[str, Any]]  # the backend's per-metric result dicts, for combine_sequences


def _evaluate(
    backend: ModuleType, gt: MotRecords, tracks: MotRecords, num_frames: int | None, name: str, src: _Sources
) -> _SeqResult:
    gt, tracks, n = _prepare(gt, tracks, num_frames, src)
    data = _metric_data(gt, tracks, n, name, similarity=_needs_similarity(backend))
    with contextlib.redirect_stdout(io.StringIO()):
        raw = {k: m.eval_sequence(data) for k, m in _metric_objects(backend).items()}
    spray = spray_once_counts(gt, tracks)
    return _SeqResult(_summary(raw, (data["num_gt_ids"], data["num_tracker_ids"], n), spray), raw)


def evaluate_mot(
    gt: MotRecords,
    tracks: MotRecords,
    *,
    num_frames: int | None = None,
    name: str = "seq",
    backend: str = DEFAULT_BACKEND,
) -> MotMetrics:
    """Score one sequence of tracker output against ground truth.

    Args:
        gt: Ground-truth rows (1-based frames, plant ids, boxes in pixels), e.g. from ``read_mot``.
        tracks: Tracker rows in the same form.
        num_frames: Frames in the sequence (``seqLength``); ``None`` takes the last ground-truth frame.
            Frames without rows count as empty. Tracker rows past it are ignored with a warning.
        name: Sequence name used in warnings.
        backend: ``"motrics"`` (default) or ``"trackeval"`` (the reference, when installed); see
            :data:`BACKENDS`. Both give TrackEval's numbers.

    Returns:
        Scores (percent), error counts and spray-once counts.

    Raises:
        RowsightError: The backend is not installed (the message says how to install it).
        InputError: *num_frames* is negative or not an integer, *backend* is unknown, or every tracker
            row has a negative id (detections, not tracks).
    """
    module = _import_backend(backend)
    return _evaluate(module, gt, tracks, num_frames, name, _Sources.named(name)).metrics


@dataclass(frozen=True)
class _SeqFiles:
    name: str
    gt_file: Path
    num_frames: int | None


def _sequence(folder: Path, gt_file: Path) -> _SeqFiles:
    if (folder / "seqinfo.ini").is_file():
        return _SeqFiles(folder.name, gt_file, read_seqinfo(folder).seq_length)
    log.warning("%s: no seqinfo.ini; sequence length taken from the last ground-truth frame", folder)
    return _SeqFiles(folder.name, gt_file, None)


def _find_sequences(gt: Path) -> list[_SeqFiles]:
    if gt.is_file():
        folder = gt.parent.parent if gt.parent.name == "gt" else gt.parent
        return [_sequence(folder, gt)]
    if (gt / "gt" / "gt.txt").is_file():
        return [_sequence(gt, gt / "gt" / "gt.txt")]
    if gt.is_dir():
        folders = [d for d in sorted(gt.iterdir()) if (d / "gt" / "gt.txt").is_file()]
        seqs = [_sequence(d, d / "gt" / "gt.txt") for d in folders]
        if seqs:
            return seqs
        raise InputError(gt, "a MOTChallenge sequence folder (gt/gt.txt, seqinfo.ini) or a folder of them",
                         "no gt/gt.txt inside")
    raise InputError(gt, "a MOTChallenge sequence folder or gt.txt file", "no such file or folder")


def _tracker_files(tracks: Path, seqs: list[_SeqFiles]) -> Iterator[tuple[_SeqFiles, Path]]:
    if tracks.is_file():
        if len(seqs) != 1:
            raise InputError(tracks, f"a folder of <sequence>.txt files for the {len(seqs)} sequences",
                             "a single file")
        yield seqs[0], tracks
        return
    if not tracks.is_dir():
        raise InputError(tracks, "a tracker file or a folder of <sequence>.txt files",
                         "no such file or folder")
    for seq in seqs:
        for candidate in (tracks / f"{seq.name}.txt", tracks / "data" / f"{seq.name}.txt"):
            if candidate.is_file():
                yield seq, candidate
                break
        else:
            raise InputError(tracks, f"a tracker file {seq.name}.txt for sequence {seq.name!r}", "none")


def _warn_mixed_columns(path: Path) -> None:
    """Warn, naming the file and the first odd line, when a file's rows have different numbers of values.

    Every row of a gt, det or tracker file normally has the same layout; ``read_mot`` reads each row on
    its own (absent columns 7–10 read as -1), but a file that mixes layouts was probably written by two
    tools or edited by hand, and its scores deserve a second look. Blank lines and ``#`` comments are
    skipped; an unreadable file is left to ``read_mot``, which names the problem.
    """
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return
    first: tuple[int, int] | None = None
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        n = len(s.split(",")) if "," in s else len([x for x in _SEPARATORS.split(s) if x])
        if first is None:
            first = (lineno, n)
        elif n != first[1]:
            log.warning("%s:%d: %d values in this row but %d on line %d; each row is read on its own "
                        "(absent columns 7-10 read as -1, values after the 10th are ignored)",
                        path, lineno, n, first[1], first[0])
            return


def _read(path: Path) -> MotRecords:
    _warn_mixed_columns(path)
    return read_mot(path)


def evaluate_mot_paths(
    gt: str | Path, tracks: str | Path, *, backend: str = DEFAULT_BACKEND
) -> dict[str, MotMetrics]:
    """Score tracker files against MOTChallenge ground truth on disk.

    Args:
        gt: A sequence folder (``gt/gt.txt`` and ``seqinfo.ini``), a folder of such folders, or a
            ``gt.txt`` file. Without ``seqinfo.ini`` the sequence ends at its last ground-truth frame.
        tracks: A tracker file (one sequence only) or a folder of ``<sequence>.txt`` files (TrackEval's
            ``<tracker>/data/`` sub-folder is looked into too). Sequence names are folder names.
        backend: ``"motrics"`` (default) or ``"trackeval"``; see :func:`evaluate_mot`.

    Returns:
        Metrics per sequence name, plus ``"COMBINED"`` when there are several (TrackEval's
        ``combine_sequences``: detection-weighted for HOTA, summed counts for CLEAR and Identity).

    Raises:
        RowsightError: The backend is not installed.
        InputError: A path is missing, a tracker file is missing for a sequence, a file is malformed, or
            a tracker file holds only negative ids.
    """
    module = _import_backend(backend)
    seqs = _find_sequences(Path(gt))
    results: dict[str, _SeqResult] = {}
    for seq, track_file in list(_tracker_files(Path(tracks), seqs)):
        gt_rec, tr_rec = _read(seq.gt_file), _read(track_file)
        src = _Sources(str(seq.gt_file), str(track_file))
        results[seq.name] = _evaluate(module, gt_rec, tr_rec, seq.num_frames, seq.name, src)
    out = {name: r.metrics for name, r in results.items()}
    if len(results) > 1:
        out[COMBINED] = _combine(module, list(results.values()))
    return out


def _combine(backend: ModuleType, parts: list[_SeqResult]) -> MotMetrics:
    raw = {
        key: metric.combine_sequences({str(i): p.raw[key] for i, p in enumerate(parts)})
        for key, metric in _metric_objects(backend).items()
    }
    counts = (
        sum(p.metrics.num_gt_ids for p in parts),
        sum(p.metrics.num_tracker_ids for p in parts),
        sum(p.metrics.num_frames for p in parts),
    )
    return _summary(raw, counts, SprayOnceCounts.combine(p.metrics.spray for p in parts))
