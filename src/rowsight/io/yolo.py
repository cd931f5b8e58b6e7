"""YOLO label files and dataset folders (the Ultralytics / Darknet text format).

One text file per image, one object per line, coordinates normalised by the image size (0..1)::

    class cx cy w h                  a box: centre and size
    class x1 y1 x2 y2 x3 y3 ...      a segmentation polygon (at least 3 points); its box is the points' extent

Class names come from ``data.yaml`` (``names:`` a list or an ``{id: name}`` mapping) or ``classes.txt`` (one
name per line, labelImg / CVAT "YOLO 1.1"). A dataset folder is::

    data.yaml  classes.txt
    images/[SPLIT/]NAME.jpg
    labels/[SPLIT/]NAME.txt          (an image without a label file has no objects)

:func:`read_yolo_labels` checks every line and refuses a bad one with the file and line
(``labels/a.txt:3: expected 5 values (class cx cy w h) or a polygon ..., got 4``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from rowsight.core.config import YamlLimitError, load_yaml, read_text_limited, short_repr
from rowsight.core.errors import InputError
from rowsight.core.files import write_text_atomic
from rowsight.io.images import iter_image_files, natural_sort_key

#: Normalised coordinates may stray this far outside 0..1 (rounding in other tools); they are clipped.
COORD_SLACK = 0.01
#: Largest label file read, bytes.
MAX_LABEL_BYTES = 16 * 1024 * 1024
#: Largest class id accepted.
MAX_CLASS_ID = 9999
NAMES_FILE = "classes.txt"
DATA_YAML = "data.yaml"


@dataclass(frozen=True, eq=False)
class YoloLabels:
    """The objects of one label file.

    Attributes:
        class_ids: ``(N,)`` int64.
        cxcywh: ``(N, 4)`` float64 normalised boxes (centre x, centre y, width, height).
        polygons: One ``(K, 2)`` float64 normalised polygon per object, ``None`` for a box-only line.
    """

    class_ids: NDArray[np.int64]
    cxcywh: NDArray[np.float64]
    polygons: tuple[NDArray[np.float64] | None, ...] = field(default=())

    def __len__(self) -> int:
        return len(self.class_ids)

    def xyxy_px(self, width_px: int, height_px: int) -> NDArray[np.float64]:
        """The boxes ``(N, 4)`` in pixels (edges) of a ``width_px × height_px`` image."""
        c = self.cxcywh * np.array([width_px, height_px, width_px, height_px], dtype=np.float64)
        return np.column_stack([c[:, 0] - c[:, 2] / 2, c[:, 1] - c[:, 3] / 2,
                                c[:, 0] + c[:, 2] / 2, c[:, 1] + c[:, 3] / 2]).reshape(-1, 4)


def _line_values(where: str, parts: list[str]) -> tuple[int, NDArray[np.float64]]:
    n = len(parts)
    if n != 5 and (n < 7 or n % 2 == 0):
        raise InputError(where, "5 values (class cx cy w h) or a polygon (class x1 y1 x2 y2 x3 y3 ...)", f"{n}")
    try:
        cls_f = float(parts[0])
        vals = np.array([float(v) for v in parts[1:]], dtype=np.float64)
    except ValueError:
        bad = next(v for v in parts if not _is_float(v))
        raise InputError(where, "numbers", repr(bad)) from None
    if not cls_f.is_integer() or not 0 <= cls_f <= MAX_CLASS_ID:
        raise InputError(where, f"an integer class id in 0..{MAX_CLASS_ID} first", parts[0])
    if not np.all(np.isfinite(vals)) or vals.min() < -COORD_SLACK or vals.max() > 1 + COORD_SLACK:
        raise InputError(where, "normalised coordinates in 0..1 (divided by the image size)",
                         " ".join(parts[1:9]) + (" ..." if n > 9 else ""))
    return int(cls_f), np.clip(vals, 0.0, 1.0)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def parse_yolo_labels(text: str, source: str | Path, n_classes: int | None = None) -> YoloLabels:
    """Parse the text of one label file (see :func:`read_yolo_labels`)."""
    ids: list[int] = []
    boxes: list[NDArray[np.float64]] = []
    polys: list[NDArray[np.float64] | None] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        where = f"{source}:{lineno}"
        cls, vals = _line_values(where, parts)
        if n_classes is not None and cls >= n_classes:
            raise InputError(where, f"a class id in 0..{n_classes - 1} (the dataset's {n_classes} names)", str(cls))
        if len(vals) == 4:
            if vals[2] <= 0 or vals[3] <= 0:
                raise InputError(where, "a box of positive width and height", f"{vals[2]:g} x {vals[3]:g}")
            boxes.append(vals)
            polys.append(None)
        else:
            pts = vals.reshape(-1, 2)
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            boxes.append(np.concatenate([(lo + hi) / 2, hi - lo]))
            polys.append(pts)
        ids.append(cls)
    return YoloLabels(np.asarray(ids, dtype=np.int64), np.asarray(boxes, dtype=np.float64).reshape(-1, 4),
                      tuple(polys))


def read_yolo_labels(path: str | Path, n_classes: int | None = None) -> YoloLabels:
    """Read one label file (blank lines and ``#`` comments ignored).

    Args:
        path: The ``.txt`` file.
        n_classes: The number of class names; a larger class id is refused.

    Raises:
        InputError: Unreadable, or a bad line: one line naming the file and the line number, what was expected
            and what came (a wrong number of values, a non-number, a class id that is not an integer or has no
            name, coordinates outside 0..1, an empty box).
    """
    return parse_yolo_labels(_read_text(Path(path), "YOLO label file"), Path(path), n_classes)


def _read_text(p: Path, what: str) -> str:
    """The text of a label or names file of at most :data:`MAX_LABEL_BYTES`, or a one-line InputError."""
    try:
        return read_text_limited(p, MAX_LABEL_BYTES)
    except (OSError, YamlLimitError) as exc:
        got = "a larger file" if isinstance(exc, YamlLimitError) else exc.strerror or str(exc)
        raise InputError(p, f"a readable {what} of at most {MAX_LABEL_BYTES} bytes", got) from None


def _num(v: float) -> str:
    return f"{v:.6f}".rstrip("0").rstrip(".") or "0"


def format_yolo_labels(class_ids: Sequence[int] | NDArray[np.int64], xyxy_px: NDArray[np.floating],
                       size: tuple[int, int], polygons_px: Sequence[NDArray[np.floating] | None] | None = None
                       ) -> str:
    """The text of one label file.

    Args:
        class_ids: ``(N,)`` class ids.
        xyxy_px: ``(N, 4)`` boxes in pixels (edges); clipped to the image.
        size: ``(width_px, height_px)`` of the image.
        polygons_px: Per object a ``(K, 2)`` polygon in pixels (K ≥ 3) written instead of its box, or ``None``.
    """
    w, h = size
    scale = np.array([w, h, w, h], dtype=np.float64)
    boxes = np.clip(np.asarray(xyxy_px, dtype=np.float64).reshape(-1, 4), 0, scale) / scale
    lines = []
    for k, cls in enumerate(class_ids):
        poly = polygons_px[k] if polygons_px is not None else None
        if poly is not None and len(poly) >= 3:
            pts = np.clip(np.asarray(poly, dtype=np.float64).reshape(-1, 2) / [w, h], 0, 1)
            lines.append(" ".join([str(int(cls)), *(_num(v) for v in pts.reshape(-1))]))
            continue
        x1, y1, x2, y2 = boxes[k]
        vals = ((x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1)
        lines.append(" ".join([str(int(cls)), *(_num(v) for v in vals)]))
    return "".join(line + "\n" for line in lines)


# ------------------------------------------------------------------------------------------------ names
def _names_value(value: Any, source: Path) -> tuple[str, ...]:
    if isinstance(value, Mapping):
        keys = sorted(value, key=lambda k: (not isinstance(k, int), k if isinstance(k, int) else 0))
        if any(isinstance(k, bool) or not isinstance(k, int) for k in keys) or keys != list(range(len(keys))):
            raise InputError(source, "names as {0: name, 1: name, ...} with ids 0..N-1", short_repr(list(value)))
        value = [value[k] for k in keys]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v.strip() for v in value):
        raise InputError(source, "class names: a non-empty list of names or an {id: name} mapping",
                         short_repr(value))
    return tuple(v.strip() for v in value)


def read_class_names(path: str | Path) -> tuple[str, ...]:
    """Class names from a ``data.yaml`` (its ``names``) or a ``classes.txt`` (one per line).

    Raises:
        InputError: The file is missing or malformed, or holds no names.
        ConfigError: The YAML file is unreadable or invalid.
    """
    p = Path(path)
    if p.suffix.lower() in (".yaml", ".yml"):
        doc = load_yaml(p)  # a ConfigError names the file
        if "names" not in doc:
            raise InputError(p, "a 'names' key (the class names)", f"keys {sorted(map(str, doc))}")
        return _names_value(doc["names"], p)
    text = _read_text(p, "class names file (one name per line)")
    return _names_value([s.strip() for s in text.splitlines() if s.strip()], p)


def write_class_names(root: str | Path, names: Sequence[str]) -> tuple[Path, Path]:
    """Write ``data.yaml`` (Ultralytics: ``path``, ``train``, ``val``, ``names``) and ``classes.txt`` in *root*."""
    r = Path(root)
    r.mkdir(parents=True, exist_ok=True)
    doc = {"path": ".", "train": "images", "val": "images", "nc": len(names),
           "names": {i: str(n) for i, n in enumerate(names)}}
    a = write_text_atomic(r / DATA_YAML, yaml.safe_dump(doc, sort_keys=False, allow_unicode=True), "data.yaml")
    b = write_text_atomic(r / NAMES_FILE, "".join(f"{n}\n" for n in names), "classes.txt")
    return a, b


def dataset_names(root: str | Path) -> tuple[str, ...]:
    """The class names of a dataset folder: ``data.yaml``, else ``classes.txt`` (in the folder or ``labels/``).

    Raises:
        InputError: Neither file is there.
    """
    r = Path(root)
    for p in (r / DATA_YAML, r / "data.yml", r / NAMES_FILE, r / "labels" / NAMES_FILE, r / "obj.names"):
        if p.is_file():
            return read_class_names(p)
    raise InputError(r, f"a YOLO dataset folder with {DATA_YAML} or {NAMES_FILE} (the class names)", "neither")


# ------------------------------------------------------------------------------------------------ datasets
@dataclass(frozen=True)
class YoloItem:
    """One image of a dataset folder: the image, its label file (which may be absent: no objects), its name
    relative to ``images/`` (``train/a.jpg``)."""

    image: Path
    labels: Path
    name: str


def dataset_items(root: str | Path) -> list[YoloItem]:
    """The images of a dataset folder (``images/`` and its split folders, natural order) and their label files.

    Raises:
        InputError: No ``images/`` folder, no image in it, or a label file without its image.
    """
    r = Path(root)
    images_dir, labels_dir = r / "images", r / "labels"
    if not images_dir.is_dir():
        raise InputError(r, "a YOLO dataset folder with images/ and labels/", "no images/ folder")
    folders = [images_dir, *sorted((d for d in images_dir.iterdir() if d.is_dir()), key=lambda d: d.name)]
    items: list[YoloItem] = []
    stems: set[str] = set()
    for folder in folders:
        for img in iter_image_files(folder):
            rel = img.relative_to(images_dir)
            label = labels_dir / rel.with_suffix(".txt")
            items.append(YoloItem(img, label, rel.as_posix()))
            stems.add(rel.with_suffix("").as_posix())
    if not items:
        raise InputError(images_dir, "images (jpg, png, ...)", "none")
    if labels_dir.is_dir():
        for lab in sorted(labels_dir.rglob("*.txt"), key=lambda q: natural_sort_key(q.name)):
            rel = lab.relative_to(labels_dir).with_suffix("").as_posix()
            if lab.name != NAMES_FILE and rel not in stems:
                raise InputError(lab, f"an image images/{rel}.* for the label file", "none")
    return items


__all__ = ["DATA_YAML", "NAMES_FILE", "YoloItem", "YoloLabels", "dataset_items", "dataset_names",
           "format_yolo_labels", "parse_yolo_labels", "read_class_names", "read_yolo_labels", "write_class_names"]
