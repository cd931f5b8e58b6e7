"""Label conversions between COCO (:mod:`rowsight.io.coco`), YOLO (:mod:`rowsight.io.yolo`) and MOTChallenge
(:mod:`rowsight.io.mot`) files: ``rowsight labels convert``.

The common form is :class:`~rowsight.io.coco.CocoDetections` (file names, image sizes, boxes in pixels, scores,
class ids from 0 and their names, optional RLE masks):

* COCO → YOLO: category ids are renumbered 0..N-1 in id order (names kept); a mask becomes its largest outline
  as a polygon line; ``min_score`` drops weak detections (``rowsight detect``'s output for a labelling tool).
* YOLO → COCO: image sizes are read from the images; polygons become RLE masks; scores are 1.
* MOT → COCO: frame *k* is the sequence's ``img1/00000k.jpg`` (``seqinfo.ini``) or the *k*-th image of an
  image folder (natural order, as ``rowsight detect`` numbered them).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.boxes import xywh_to_xyxy, xyxy_to_xywh
from rowsight.core.errors import InputError
from rowsight.core.files import write_text_atomic
from rowsight.io.coco import (
    CocoAnnotation,
    CocoDetections,
    CocoImage,
    Rle,
    polygon_mask,
    read_coco,
    rle_decode,
    rle_encode,
)
from rowsight.io.images import iter_image_files, read_image
from rowsight.io.mot import read_mot, read_seqinfo
from rowsight.io.yolo import (
    dataset_items,
    dataset_names,
    format_yolo_labels,
    read_yolo_labels,
    write_class_names,
)

FORMATS_IN = ("coco", "yolo", "mot")
FORMATS_OUT = ("coco", "yolo")


# ------------------------------------------------------------------------------------------------ masks
def mask_polygon(mask: NDArray[np.bool_]) -> NDArray[np.float64] | None:
    """The largest outline of an ``(H, W)`` mask as a ``(K, 2)`` polygon in pixels (pixel centres at +0.5), or
    ``None`` for an empty mask or an outline of fewer than 3 points."""
    contours, _ = cv2.findContours(np.asarray(mask, dtype=np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return None
    c = max(contours, key=cv2.contourArea)
    c = cv2.approxPolyDP(c, 0.5, True).reshape(-1, 2)
    return c.astype(np.float64) + 0.5 if len(c) >= 3 else None


# ------------------------------------------------------------------------------------------------ COCO out
def save_coco(coco: CocoDetections, path: str | Path) -> Path:
    """Write *coco* as a detections file (atomically; the layout of :mod:`rowsight.io.coco`)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(coco.as_dict(), separators=(",", ":"), allow_nan=False)
    return write_text_atomic(path, text + "\n", "the COCO file")


def _annotation(aid: int, iid: int, xyxy: NDArray[np.float64], cls: int, score: float = 1.0,
                rle: Rle | None = None) -> CocoAnnotation:
    x, y, w, h = (float(v) for v in xyxy_to_xywh(xyxy.reshape(1, 4))[0])
    area = float(sum(rle["counts"][1::2])) if rle is not None else w * h
    return CocoAnnotation(aid, iid, (x, y, w, h), area, float(score), int(cls), rle)


# ------------------------------------------------------------------------------------------------ YOLO
def yolo_to_coco(root: str | Path) -> CocoDetections:
    """A YOLO dataset folder (:func:`rowsight.io.yolo.dataset_items`) as COCO; ``file_name`` is the image's path
    under ``images/``, image ids count from 1 in natural order.

    Raises:
        InputError: No names file, an undecodable image, or a bad label line (file and line named).
    """
    names = dataset_names(root)
    images: list[CocoImage] = []
    anns: list[CocoAnnotation] = []
    for iid, item in enumerate(dataset_items(root), start=1):
        img = read_image(item.image)
        h, w = img.shape[:2]
        images.append(CocoImage(iid, item.name, w, h))
        if not item.labels.is_file():
            continue
        labels = read_yolo_labels(item.labels, len(names))
        boxes = labels.xyxy_px(w, h)
        for k in range(len(labels)):
            poly = labels.polygons[k]
            rle = rle_encode(polygon_mask(poly * [w, h], (w, h))) if poly is not None else None
            anns.append(_annotation(len(anns) + 1, iid, boxes[k], int(labels.class_ids[k]), rle=rle))
    return CocoDetections(tuple(images), tuple(anns), dict(enumerate(names)))


def _place_image(src: Path, dst: Path, link: bool) -> None:
    if not src.is_file():
        raise InputError(src, "the image named in the labels (--images: the folder holding them)", "no such file")
    dst.parent.mkdir(parents=True, exist_ok=True)
    if dst.exists() or dst.is_symlink():
        dst.unlink()
    if link:
        dst.symlink_to(src.resolve())
    else:
        shutil.copy2(src, dst)


@dataclass(frozen=True)
class Converted:
    """What :func:`convert_labels` (or :func:`coco_to_yolo`) did: images, objects, what it wrote, the classes."""

    images: int
    objects: int
    written: Path
    names: tuple[str, ...]

    def summary(self) -> str:
        return (f"{self.images} images, {self.objects} objects, classes {', '.join(self.names)} → {self.written}")


def coco_to_yolo(coco: CocoDetections, out: str | Path, images: str | Path | None = None, *, link: bool = False,
                 min_score: float = 0.0) -> Converted:
    """Write *coco* as a YOLO dataset folder *out* (``labels/``, ``data.yaml``, ``classes.txt``; with *images*,
    ``images/`` copied — or symlinked with *link* — from that folder by ``file_name``).

    Every image gets a label file (empty when it has no objects: a labelled background image).
    """
    root = Path(out)
    cat_ids = sorted(coco.categories)
    remap = {c: i for i, c in enumerate(cat_ids)}
    names = tuple(coco.categories[c] for c in cat_ids)
    by_image: dict[int, list[CocoAnnotation]] = {}
    for a in coco.annotations:
        if a.score >= min_score:
            by_image.setdefault(a.image_id, []).append(a)
    objects = 0
    for im in coco.images:
        rel = Path(im.file_name)
        if rel.is_absolute() or ".." in rel.parts:
            rel = Path(rel.name)
        anns = by_image.get(im.id, [])
        xyxy = xywh_to_xyxy(np.array([a.bbox for a in anns], dtype=np.float64).reshape(-1, 4))
        polys = [mask_polygon(rle_decode(a.segmentation)) if a.segmentation is not None else None for a in anns]
        text = format_yolo_labels([remap[a.category_id] for a in anns], xyxy, (im.width, im.height), polys)
        label = root / "labels" / rel.with_suffix(".txt")
        label.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(label, text, "the label file")
        objects += len(anns)
        if images is not None:
            _place_image(Path(images) / im.file_name, root / "images" / rel, link)
    write_class_names(root, names)
    return Converted(len(coco.images), objects, root, names)


# ------------------------------------------------------------------------------------------------ MOT
def _frame_images(mot_path: Path, images: Path | None) -> list[CocoImage]:
    """The images frames 1, 2, ... of a MOTChallenge file refer to (file names relative to *images* or the
    sequence's image folder)."""
    if images is not None:
        files = list(iter_image_files(images))
        if not files:
            raise InputError(images, "the frames as image files (--images)", "none")
        out = []
        for k, f in enumerate(files, start=1):
            h, w = read_image(f).shape[:2]
            out.append(CocoImage(k, f.name, w, h))
        return out
    for seq in (mot_path.parent.parent, mot_path.parent):
        if (seq / "seqinfo.ini").is_file():
            info = read_seqinfo(seq)
            return [CocoImage(k, f"{info.im_dir}/{k:06d}{info.im_ext}", info.width_px, info.height_px)
                    for k in range(1, info.seq_length + 1)]
    raise InputError(mot_path, "--images DIR (the frames, in order) or a MOTChallenge sequence with seqinfo.ini "
                     "around the file", "neither")


def mot_to_coco(path: str | Path, images: str | Path | None = None,
                names: Sequence[str] | None = None) -> CocoDetections:
    """A MOTChallenge file (``det.txt``, ``gt.txt`` or tracker output) as COCO.

    Class ids are column 8 (``-1``, as in detection files, is class 0); *names* name them (default ``plant``
    for one class, else ``class0``, ``class1``, ...). Scores are column 7 clipped to 0..1.

    Raises:
        InputError: A frame beyond the images, a class id without a name, or a bad MOT line.
    """
    p = Path(path)
    frames = _frame_images(p, Path(images) if images is not None else None)
    rec = read_mot(p, drop_duplicates=False)
    if len(rec) and rec.max_frame() > len(frames):
        raise InputError(p, f"frame numbers up to {len(frames)} (one per image: {len(frames)} images)",
                         f"frame {rec.max_frame()}")
    classes = np.where(rec.classes < 0, 0, rec.classes)
    n = int(classes.max()) + 1 if len(classes) else 1
    if names is None:
        names = ("plant",) if n == 1 else tuple(f"class{k}" for k in range(n))
    if n > len(names):
        raise InputError(p, f"class ids 0..{len(names) - 1} (the {len(names)} names given)", f"class id {n - 1}")
    order = np.lexsort((rec.ids, rec.frame))
    anns = tuple(_annotation(k + 1, int(rec.frame[i]), rec.xyxy[i], int(classes[i]),
                             float(np.clip(rec.scores[i], 0.0, 1.0))) for k, i in enumerate(order))
    return CocoDetections(tuple(frames), anns, dict(enumerate(names)))


# ------------------------------------------------------------------------------------------------ command
def read_labels(src: str | Path, fmt: str, images: str | Path | None = None,
                names: Sequence[str] | None = None) -> CocoDetections:
    """Read labels of format *fmt* (``coco`` file, ``yolo`` dataset folder, ``mot`` file) as COCO."""
    if fmt == "coco":
        return read_coco(src)
    if fmt == "yolo":
        return yolo_to_coco(src)
    if fmt == "mot":
        return mot_to_coco(src, images, names)
    raise InputError("--from", " or ".join(FORMATS_IN), repr(fmt))


def convert_labels(src: str | Path, src_format: str, dst_format: str, out: str | Path, *,
                   images: str | Path | None = None, names: Sequence[str] | None = None, link: bool = False,
                   min_score: float = 0.0) -> Converted:
    """``rowsight labels convert``: read *src* as *src_format*, write *out* as *dst_format*.

    Args:
        src: A COCO ``.json``, a YOLO dataset folder or a MOTChallenge ``.txt``.
        src_format: ``coco``, ``yolo`` or ``mot``.
        dst_format: ``coco`` (*out* a ``.json`` file) or ``yolo`` (*out* a dataset folder).
        out: Where to write.
        images: The images: for ``mot`` the frames in order; for ``--to yolo`` copied into ``out/images``.
        names: Class names of a MOT file.
        link: Symlink the images instead of copying them.
        min_score: Leave out objects scored below this (detections exported for labelling).
    """
    if dst_format not in FORMATS_OUT:
        raise InputError("--to", " or ".join(FORMATS_OUT), repr(dst_format))
    if not 0.0 <= min_score <= 1.0:
        raise InputError("--min-score", "a score in 0..1", f"{min_score:g}")
    coco = read_labels(src, src_format, images, names)
    if dst_format == "coco":
        kept = tuple(a for a in coco.annotations if a.score >= min_score)
        coco = CocoDetections(coco.images, kept, coco.categories)
        return Converted(len(coco.images), len(kept), save_coco(coco, out), tuple(coco.categories.values()))
    if images is None and src_format == "yolo":
        images = Path(src) / "images"
    return coco_to_yolo(coco, out, images, link=link, min_score=min_score)


__all__ = ["FORMATS_IN", "FORMATS_OUT", "Converted", "coco_to_yolo", "convert_labels", "mask_polygon",
           "mot_to_coco", "read_labels", "save_coco", "yolo_to_coco"]
