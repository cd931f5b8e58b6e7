"""MOTChallenge files: ``seqinfo.ini``, ``gt/gt.txt``, ``det/det.txt`` and tracker output.

Rows are ``frame,id,left,top,width,height,score,class,visibility[,z]`` with 1-based frames. Detection
files use ``id = -1``; tracker files use ``-1`` for the last three columns.
"""

from __future__ import annotations

import configparser
import logging
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.boxes import xywh_to_xyxy, xyxy_to_xywh
from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.core.files import write_text_atomic
from rowsight.core.rig import DEFAULT_FRAME_RATE_HZ
from rowsight.core.tracks import Tracks

log = logging.getLogger(__name__)

#: Largest frame number accepted in a MOTChallenge file (about 9 hours at 30 Hz). Consumers build
#: per-frame tables up to the largest frame, so one stray row at frame 99,999,999 would hang them.
MAX_FRAME_NUMBER = 1_000_000
#: Largest absolute box coordinate or size, pixels.
MAX_COORD_PX = 1e6
#: Largest absolute object id (ids are stored as int64 and written with %d).
MAX_ID = 2**31 - 1

_COLUMNS = ("frame", "id", "left", "top", "width", "height", "score", "class", "visibility", "z")
_SEPARATORS = re.compile(r"[\s;]+")
_KINDS = ("tracks", "det", "gt")


@dataclass(frozen=True)
class SeqInfo:
    """The ``[Sequence]`` section of a MOTChallenge ``seqinfo.ini``."""

    name: str
    seq_length: int
    width_px: int
    height_px: int
    frame_rate_hz: float = DEFAULT_FRAME_RATE_HZ
    im_dir: str = "img1"
    im_ext: str = ".jpg"


def read_seqinfo(path: str | Path) -> SeqInfo:
    """Read ``seqinfo.ini`` (a file or a sequence folder containing one).

    Keys are matched case-insensitively. ``name`` defaults to the folder name, ``frameRate`` to 30,
    ``imDir`` to ``img1`` and ``imExt`` to ``.jpg`` (a missing leading dot is added).

    Raises:
        InputError: The file is missing, not INI, has no ``[Sequence]`` section, lacks ``seqLength``,
            ``imWidth`` or ``imHeight``, or a number is malformed or not positive. The one-line message
            names the file and the key, e.g.
            ``seq/seqinfo.ini: expected key 'imWidth' as int, got 'wide'``.
    """
    p = Path(path)
    if p.is_dir():
        p = p / "seqinfo.ini"
    if not p.is_file():
        raise InputError(p, "a MOTChallenge seqinfo.ini file", "no such file")
    parser = configparser.ConfigParser(interpolation=None)
    parser.optionxform = str  # type: ignore[assignment,method-assign]
    try:
        parser.read_string(p.read_text(errors="replace"))
    except configparser.Error as exc:
        raise InputError(p, "an INI file with a [Sequence] section", _ini_problem(exc)) from None
    except OSError as exc:
        raise InputError(p, "a readable seqinfo.ini file", exc.strerror or str(exc)) from None
    if not parser.has_section("Sequence"):
        raise InputError(p, "a [Sequence] section", f"sections {parser.sections()}")
    sec = parser["Sequence"]
    lower = {k.lower(): v for k, v in sec.items()}

    def get(key: str, conv: type, default: object = None) -> object:
        raw = lower.get(key.lower())
        if raw is not None and not raw.strip() and default is not None:
            raw = None  # an empty optional key takes its default
        if raw is None:
            if default is None:
                raise InputError(p, f"key {key!r} in [Sequence]", "none")
            return default
        try:
            value = conv(raw.strip())
        except ValueError:
            raise InputError(p, f"key {key!r} as {conv.__name__}", repr(raw)) from None
        if conv in (int, float) and (not math.isfinite(float(value)) or float(value) <= 0):  # type: ignore[arg-type]
            raise InputError(p, f"key {key!r} > 0", repr(raw))
        top = _SEQINFO_MAX.get(key)
        if top is not None and float(value) > top:  # type: ignore[arg-type]
            raise InputError(p, f"key {key!r} at most {top:g}", repr(raw))
        return value

    return SeqInfo(
        name=str(get("name", str, p.parent.name)),
        seq_length=int(get("seqLength", int)),  # type: ignore[call-overload]
        width_px=int(get("imWidth", int)),  # type: ignore[call-overload]
        height_px=int(get("imHeight", int)),  # type: ignore[call-overload]
        frame_rate_hz=float(get("frameRate", float, DEFAULT_FRAME_RATE_HZ)),  # type: ignore[arg-type]
        im_dir=str(get("imDir", str, "img1")),
        im_ext=_dotted(str(get("imExt", str, ".jpg"))),
    )


#: Upper bounds of seqinfo.ini's numbers (a length or size from input bounds every table built from it).
_SEQINFO_MAX: dict[str, float] = {
    "seqLength": MAX_FRAME_NUMBER, "imWidth": 65_535, "imHeight": 65_535, "frameRate": 1000.0,
}


def _dotted(ext: str) -> str:
    return ext if ext.startswith(".") else "." + ext


def _ini_problem(exc: configparser.Error) -> str:
    """A short description of a configparser error, with its line number."""
    if isinstance(exc, configparser.MissingSectionHeaderError):
        return f"text before any [section] header (line {exc.lineno})"
    if isinstance(exc, configparser.DuplicateOptionError):
        return f"key {exc.option!r} twice in [{exc.section}] (line {exc.lineno})"
    if isinstance(exc, configparser.DuplicateSectionError):
        return f"section [{exc.section}] twice (line {exc.lineno})"
    if isinstance(exc, configparser.ParsingError) and exc.errors:
        lineno, line = exc.errors[0]
        shown = str(line).replace("\\n", "")  # configparser keeps repr(line), newline included
        return f"an unparsable line {lineno}: {shown}"
    return type(exc).__name__


def write_seqinfo(path: str | Path, info: SeqInfo) -> None:
    p = Path(path)
    if p.is_dir():
        p = p / "seqinfo.ini"
    p.write_text(
        "[Sequence]\n"
        f"name={info.name}\nimDir={info.im_dir}\nframeRate={info.frame_rate_hz:g}\n"
        f"seqLength={info.seq_length}\nimWidth={info.width_px}\nimHeight={info.height_px}\n"
        f"imExt={info.im_ext}\n"
    )


@dataclass(frozen=True, eq=False)
class MotRecords:
    """Rows of a MOTChallenge file as struct-of-arrays (read-only).

    Attributes:
        frame: ``(N,)`` int64 1-based frame numbers.
        ids: ``(N,)`` int64 object ids (-1 in detection files).
        xyxy: ``(N, 4)`` float64 boxes in pixels.
        scores: ``(N,)`` float64 (confidence; 1 in ground truth).
        classes: ``(N,)`` int64 (column 8; -1 if absent).
        visibility: ``(N,)`` float64 (column 9; -1 if absent).
    """

    frame: NDArray[np.int64]
    ids: NDArray[np.int64]
    xyxy: NDArray[np.float64]
    scores: NDArray[np.float64]
    classes: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    visibility: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        n = len(self.frame)
        cols = {
            "frame": np.asarray(self.frame, dtype=np.int64).reshape(-1),
            "ids": np.asarray(self.ids, dtype=np.int64).reshape(-1),
            "xyxy": np.asarray(self.xyxy, dtype=np.float64).reshape(-1, 4),
            "scores": np.asarray(self.scores, dtype=np.float64).reshape(-1),
            "classes": np.asarray(self.classes, dtype=np.int64).reshape(-1)
            if len(self.classes)
            else np.full(n, -1, dtype=np.int64),
            "visibility": np.asarray(self.visibility, dtype=np.float64).reshape(-1)
            if len(self.visibility)
            else np.full(n, -1.0),
        }
        for k, v in cols.items():
            if len(v) != n:
                raise InputError(None, f"MotRecords.{k} of length {n}", str(len(v)))
            v.setflags(write=False)
            object.__setattr__(self, k, v)

    @staticmethod
    def empty() -> MotRecords:
        return MotRecords(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4)), np.zeros(0))

    def __len__(self) -> int:
        return len(self.frame)

    def select(self, mask: NDArray[np.bool_] | NDArray[np.integer]) -> MotRecords:
        return MotRecords(
            self.frame[mask], self.ids[mask], self.xyxy[mask], self.scores[mask],
            self.classes[mask], self.visibility[mask],
        )

    def frames(self) -> NDArray[np.int64]:
        """Sorted unique frame numbers present."""
        return np.unique(self.frame)

    def by_frame(self) -> dict[int, NDArray[np.int64]]:
        """Row indices for each frame number (rows in file order)."""
        if len(self) == 0:
            return {}
        order = np.argsort(self.frame, kind="stable")
        f = self.frame[order]
        cuts = np.flatnonzero(np.diff(f)) + 1
        return {int(g[0]): order[s:e] for g, s, e in zip(
            np.split(f, cuts), np.r_[0, cuts], np.r_[cuts, len(f)], strict=True)}

    def max_frame(self) -> int:
        return int(self.frame.max()) if len(self) else 0


def read_mot(path: str | Path, *, drop_duplicates: bool = True, max_frame: int | None = None) -> MotRecords:
    """Read a MOTChallenge text file (gt, det or tracker output).

    Args:
        path: The file.
        drop_duplicates: Keep only the first row of a repeated ``(frame, id)`` pair (ids ≥ 0), with a
            warning. Real ground truth has such slips (LettuceMOT B&F1 lists plant 14 twice at frame 41).
        max_frame: Largest frame number allowed, e.g. ``seqinfo.ini``'s ``seqLength`` (see
            :func:`read_sequence_mot`); ``None``: :data:`MAX_FRAME_NUMBER`.

    Values are comma-separated (whitespace- or semicolon-separated files are accepted too). Empty
    values in columns 7–10 read as -1. Rows may have different numbers of values (6–10; further values
    are ignored): each row is read on its own.

    Raises:
        InputError: Unreadable file, a row with fewer than 6 values, a non-numeric or non-finite value
            in the first 6 columns, a negative width or height, a non-integer id, a frame number that is
            not a 1-based integer or is beyond *max_frame* (or :data:`MAX_FRAME_NUMBER`), or a box
            coordinate beyond :data:`MAX_COORD_PX`. The message names the file and line, e.g.
            ``gt.txt:12: expected 1-based integer frame numbers, got 0``.
    """
    p = Path(path)
    limit = MAX_FRAME_NUMBER if max_frame is None else min(int(max_frame), MAX_FRAME_NUMBER)
    try:
        text = p.read_text(errors="replace")
    except OSError as exc:
        raise InputError(p, "a readable MOTChallenge text file", exc.strerror or str(exc)) from None
    a = _parse_uniform(text, limit)
    if a is None:
        a = _parse_rows(p, text, limit, "seqLength in seqinfo.ini" if limit != MAX_FRAME_NUMBER else None)
    if a is None:
        return MotRecords.empty()
    rec = MotRecords(
        frame=a[:, 0].astype(np.int64),
        ids=a[:, 1].astype(np.int64),
        xyxy=xywh_to_xyxy(a[:, 2:6]),
        scores=a[:, 6],
        classes=a[:, 7].astype(np.int64),
        visibility=a[:, 8],
    )
    return keep_first_rows(rec, p) if drop_duplicates else rec


def _parse_uniform(text: str, max_frame: int = MAX_FRAME_NUMBER) -> NDArray[np.float64] | None:
    """Fast path: every line has the same number (6–10) of comma-separated finite numbers that pass the
    checks of :func:`_parse_rows`. Returns ``(N, 9)``, or ``None`` to fall back to the line-by-line parser
    (which also produces the exact error message)."""
    lines = text.split("\n")
    if lines and lines[-1].strip() == "":
        lines.pop()
    if not lines or any(not ln or ln[0] == "#" for ln in lines):
        return None
    ncol = lines[0].count(",") + 1
    if not 6 <= ncol <= 10 or text.count(",") != len(lines) * (ncol - 1):
        return None
    if any(ln.count(",") != ncol - 1 for ln in lines):  # equal totals can hide rows of different lengths
        return None
    try:
        a = np.array(",".join(lines).replace("\r", "").split(","), dtype=np.float64).reshape(len(lines), ncol)
    except ValueError:
        return None
    if not np.isfinite(a).all() or (a[:, 0] < 1).any() or (a[:, 0] != np.round(a[:, 0])).any():
        return None
    if (a[:, 1] != np.round(a[:, 1])).any() or (a[:, 4] < 0).any() or (a[:, 5] < 0).any():
        return None
    if (a[:, 0] > max_frame).any() or (np.abs(a[:, 1]) > MAX_ID).any() or (np.abs(a[:, 2:6]) > MAX_COORD_PX).any():
        return None
    if ncol < 9:
        a = np.hstack([a, np.full((len(a), 9 - ncol), -1.0)])
    return a[:, :9]


def _parse_rows(p: Path, text: str, max_frame: int = MAX_FRAME_NUMBER,
                limit_name: str | None = None) -> NDArray[np.float64] | None:
    """Line-by-line parser with one-line errors naming file, line and column."""
    rows: list[list[float]] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        where = f"{p}:{lineno}"
        if "," in s:
            parts = [x.strip() for x in s.split(",")]
        else:
            parts = [x for x in _SEPARATORS.split(s) if x]
        if len(parts) < 6:
            raise InputError(where, "at least 6 comma-separated values (frame,id,left,top,width,height)",
                             f"{len(parts)}")
        vals: list[float] = []
        for i, x in enumerate(parts[:10]):
            if x == "" and i >= 6:
                vals.append(-1.0)
                continue
            try:
                v = float(x)
            except ValueError:
                raise InputError(where, f"a number in column {i + 1} ({_COLUMNS[i]})", repr(x)) from None
            if not math.isfinite(v):
                raise InputError(where, f"a finite number in column {i + 1} ({_COLUMNS[i]})", repr(x))
            vals.append(v)
        if vals[0] < 1 or vals[0] != round(vals[0]):
            raise InputError(where, "1-based integer frame numbers", parts[0])
        if vals[0] > max_frame:
            bound = f"{max_frame} ({limit_name or 'rowsight.io.mot.MAX_FRAME_NUMBER'})"
            raise InputError(where, f"frame numbers up to {bound}", parts[0])
        if vals[1] != round(vals[1]):
            raise InputError(where, "an integer id", parts[1])
        if abs(vals[1]) > MAX_ID:
            raise InputError(where, f"an id within ±{MAX_ID}", parts[1])
        if vals[4] < 0 or vals[5] < 0:
            raise InputError(where, "non-negative width and height", f"{vals[4]:g}, {vals[5]:g}")
        if max(abs(v) for v in vals[2:6]) > MAX_COORD_PX:
            raise InputError(where, f"box values (left, top, width, height) within ±{MAX_COORD_PX:g} px",
                             ", ".join(parts[2:6]))
        vals += [-1.0] * (9 - len(vals))
        rows.append(vals[:9])
    return np.asarray(rows, dtype=np.float64) if rows else None


def read_sequence_mot(path: str | Path, seq_length: int | None, *, drop_duplicates: bool = True) -> MotRecords:
    """Read a sequence's ``det.txt`` / ``gt.txt`` with frame numbers bounded by its ``seqLength``.

    Args:
        path: The MOTChallenge file.
        seq_length: ``SeqInfo.seq_length`` of the sequence (``None``: :data:`MAX_FRAME_NUMBER` only).
        drop_duplicates: As in :func:`read_mot`.

    Raises:
        InputError: As :func:`read_mot`; a row beyond ``seqLength`` is refused with its line, e.g.
            ``det.txt:301: expected frame numbers up to 300 (seqLength in seqinfo.ini), got 99999999``.
    """
    return read_mot(path, drop_duplicates=drop_duplicates, max_frame=seq_length)


def keep_first_rows(rec: MotRecords, source: str | Path) -> MotRecords:
    """Drop repeated ``(frame, id)`` rows (ids ≥ 0), keeping the first of each, with one warning naming
    *source*. Rows with id −1 (detections) are never duplicates of each other."""
    if len(rec) < 2:
        return rec
    keyed = np.flatnonzero(rec.ids >= 0)
    keep = rec.ids < 0
    if len(keyed):
        _, first = np.unique(np.column_stack([rec.frame[keyed], rec.ids[keyed]]), axis=0, return_index=True)
        keep[keyed[first]] = True
    dups = int((~keep).sum())
    if not dups:
        return rec
    i = int(np.flatnonzero(~keep)[0])
    log.warning("%s: %d repeated (frame, id) row(s), first: frame %d id %d; kept the first of each",
                source, dups, rec.frame[i], rec.ids[i])
    return rec.select(np.flatnonzero(keep))


def format_mot_rows(rec: MotRecords, kind: str = "tracks") -> str:
    """Text of a MOTChallenge file, rows sorted by frame then id; boxes with 2 decimals.

    Args:
        rec: The rows.
        kind: ``"tracks"`` (``frame,id,box,score,-1,-1,-1``; the 9th column holds the visible fraction of
            the plant's box, 0–1, when the rows carry one), ``"det"`` (id written as -1) or ``"gt"``
            (``frame,id,box,flag,class,visibility``: the score column is the MOTChallenge "consider"
            flag and is written as it is, class -1 becomes 1).

    Raises:
        InputError: An unknown *kind*.
    """
    if kind not in _KINDS:
        raise InputError("kind", f"one of {', '.join(map(repr, _KINDS))}", repr(kind))
    if len(rec) == 0:
        return ""
    xywh = xyxy_to_xywh(rec.xyxy)
    order = np.lexsort((rec.ids, rec.frame))
    n = len(order)
    if kind == "gt":
        classes = np.where(rec.classes >= 0, rec.classes, 1)
        cols: list[Any] = [rec.frame[order], rec.ids[order], *xywh[order].T, rec.scores[order], classes[order],
                           rec.visibility[order]]
        row = "%d,%d,%.2f,%.2f,%.2f,%.2f,%g,%d,%.3g\n"
    else:
        ids = np.full(n, -1) if kind == "det" else rec.ids[order]
        cols = [rec.frame[order], ids, *xywh[order].T, rec.scores[order]]
        row = "%d,%d,%.2f,%.2f,%.2f,%.2f,%.4f,-1,-1,-1\n"
        vis = rec.visibility[order]
        if kind == "tracks" and (vis >= 0).any():  # the visible fraction in the 9th column, as in ground truth
            cols.append(np.round(vis, 3))
            row = "%d,%d,%.2f,%.2f,%.2f,%.2f,%.4f,-1,%.3g,-1\n"
    # one C-level formatting pass over all values (a Python loop per row is ten times slower)
    flat = [v for r in zip(*(c.tolist() for c in cols), strict=True) for v in r]
    return (row * n) % tuple(flat)


def write_mot(path: str | Path, rec: MotRecords, kind: str = "tracks") -> None:
    """Write a MOTChallenge file atomically (temporary file, then rename).

    *kind* is as in :func:`format_mot_rows`; an unknown kind raises before anything is written.
    """
    text = format_mot_rows(rec, kind)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(p, text, "the MOTChallenge file")


def detections_to_mot(detections: Mapping[int, Detections]) -> MotRecords:
    """Per-frame detections as MOTChallenge ``det.txt`` rows (id -1; frames as given, 1-based).

    Write them with :func:`write_mot` (``kind="det"``).
    """
    frames = sorted(detections)
    parts = [detections[f] for f in frames]
    counts = [len(d) for d in parts]
    if sum(counts) == 0:
        return MotRecords.empty()
    frame = np.repeat(np.asarray(frames, dtype=np.int64), counts)
    return MotRecords(
        frame=frame,
        ids=np.full(len(frame), -1, dtype=np.int64),
        xyxy=np.concatenate([d.xyxy for d in parts]),
        scores=np.concatenate([d.scores for d in parts]),
        classes=np.concatenate([d.class_ids for d in parts]),
        visibility=np.full(len(frame), -1.0),
    )


def tracks_to_mot(tracks: Mapping[int, Tracks]) -> MotRecords:
    """Per-frame :class:`~rowsight.core.tracks.Tracks` as MOTChallenge tracker rows."""
    frames = sorted(tracks)
    parts = [tracks[f] for f in frames]
    counts = [len(t) for t in parts]
    if sum(counts) == 0:
        return MotRecords.empty()
    return MotRecords(
        frame=np.repeat(np.asarray(frames, dtype=np.int64), counts),
        ids=np.concatenate([t.ids for t in parts]),
        xyxy=np.concatenate([t.xyxy for t in parts]),
        scores=np.concatenate([t.scores for t in parts]),
        visibility=np.concatenate([np.asarray(t.data["visibility"], dtype=np.float64) if "visibility" in t.data
                                   else np.full(len(t), -1.0) for t in parts]),
    )
