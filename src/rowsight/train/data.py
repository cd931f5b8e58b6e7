"""Training samples for the learned plant detector: the simulator, CWFID and the Skopje carrot images.

Every sample is one image with one box and one class per plant. The class names are those of the shipped
model (:data:`CLASS_NAMES`): the species the simulator draws (oakleaf lettuce is a ``lettuce``), ``carrot``
from the two real carrot sets, and ``weed`` for every other plant.

* **Simulator** (:func:`sim_samples`): random field looks (:func:`rowsight.sim.topdown.random_look`), a frame
  from the middle of a straight drive, the exact boxes of every plant more than a quarter in view.
* **CWFID** (:func:`cwfid_samples`): the per-plant polygons, each box the vegetation pixels inside its polygon
  (:func:`rowsight.eval.segmentation.vegetation_boxes`); crop = carrot. Its images are false-colour
  (B = R, G behaves like NIR): a domain of its own, kept as it is.
* **Skopje** (:func:`skopje_samples`): the per-pixel labels (0 soil, 1 weed, 2 carrot); a plant is a connected
  component of one class after closing the gaps between its leaves (*join_px*).

The real sets are read in place; the caller chooses which images (a cross-validation fold) with *select*.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError

#: Class names of the shipped model, in class-id order.
CLASS_NAMES: tuple[str, ...] = ("carrot", "lettuce", "cabbage", "spinach", "endive", "weed")
#: Simulator species → class name.
SIM_SPECIES_CLASS = {"lettuce": "lettuce", "oakleaf": "lettuce", "cabbage": "cabbage", "spinach": "spinach",
                     "endive": "endive"}
WEED = CLASS_NAMES.index("weed")
CARROT = CLASS_NAMES.index("carrot")


@dataclass(frozen=True, eq=False)
class Sample:
    """One training or evaluation image.

    Attributes:
        image_bgr: ``(H, W, 3)`` uint8 BGR image.
        xyxy: ``(N, 4)`` float64 plant boxes, pixel edges.
        class_ids: ``(N,)`` int64 indices into :data:`CLASS_NAMES`.
        source: ``"sim"``, ``"cwfid"`` or ``"skopje"``.
        name: The image's name (file stem, or the simulator look and seed).
        labels: ``(H, W)`` uint8 per-pixel classes where known (Skopje: 0 soil, 1 weed, 2 crop), else ``None``.
    """

    image_bgr: NDArray[np.uint8]
    xyxy: NDArray[np.float64]
    class_ids: NDArray[np.int64]
    source: str
    name: str
    labels: NDArray[np.uint8] | None = None

    def __post_init__(self) -> None:
        if self.xyxy.shape != (len(self.class_ids), 4):
            raise InputError(self.name, "one (x1, y1, x2, y2) box per class id",
                             f"{self.xyxy.shape} boxes for {len(self.class_ids)} ids")


def _read_image(path: Path) -> NDArray[np.uint8]:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(path, "an image OpenCV can decode", "an unreadable file")
    return img


def sim_samples(n: int, seed: int = 0, min_visibility: float = 0.25) -> Iterator[Sample]:
    """*n* simulator images, one per random look ``seed, seed + 1, …`` (frame from a straight drive).

    Args:
        n: Number of images.
        seed: First look seed (looks ≡ 0 mod 4 are the tracking benchmark's tune looks; any seed is fine here:
            the detector's numbers are measured on real images).
        min_visibility: Plants less than this fraction inside the image get no box (they are too cut to
            name); raising it teaches the model to ignore border-cut plants.
    """
    from rowsight.sim.registry import SIMULATORS
    from rowsight.sim.topdown import random_look

    for k in range(n):
        look = seed + k
        cfg = random_look(look)
        run = SIMULATORS.build("topdown", cfg).run("straight", seed=look, frames=40)
        i = int(np.random.default_rng(look).integers(5, len(run)))
        frame = run.frame(i)
        truth = run.truth(i)
        keep = truth.visibility >= min_visibility
        crop_cls = CLASS_NAMES.index(SIM_SPECIES_CLASS[cfg.crop])
        cls = np.where(truth.class_ids[keep] == 0, crop_cls, WEED).astype(np.int64)
        yield Sample(frame.image, truth.xyxy[keep].astype(np.float64), cls, "sim", f"look{look}")


def cwfid_samples(root: str | Path, select: Callable[[str], bool] = lambda _: True) -> Iterator[Sample]:
    """CWFID images (name order) whose number *select* accepts; crop → ``carrot``, weed → ``weed``."""
    from rowsight.eval.segmentation import read_cwfid, vegetation_boxes

    for s in read_cwfid(root):
        if not select(s.name) or not s.polygons:
            continue
        img = _read_image(s.image_path)
        boxes = vegetation_boxes(s.polygons, s.vegetation)
        cls = np.array([CARROT if k == "crop" else WEED for k in s.kinds], dtype=np.int64)
        ok = (boxes[:, 2] - boxes[:, 0] >= 2) & (boxes[:, 3] - boxes[:, 1] >= 2)
        yield Sample(img, boxes[ok], cls[ok], "cwfid", s.name)


def skopje_names(root: str | Path) -> list[str]:
    """Stems of the Skopje images that have a label map, in name order."""
    r = Path(root)
    names = [p.stem for p in sorted((r / "images").glob("*.jpg")) if (r / "labels" / f"{p.stem}.png").is_file()]
    if not names:
        raise InputError(r, "a Skopje folder with images/NAME.jpg and labels/NAME.png", "no labelled image")
    return names


def label_instances(labels: NDArray[np.uint8], join_px: int, min_area_px: int) -> tuple[NDArray[np.float64],
                                                                                        NDArray[np.int64]]:
    """Plant boxes ``(N, 4)`` and classes ``(N,)`` (weed / carrot) from a Skopje label map.

    Args:
        labels: ``(H, W)`` uint8, 0 soil, 1 weed, 2 carrot.
        join_px: Closing disk diameter joining the leaves of one plant (full-res px). Larger joins
            neighbouring plants; smaller splits one plant into its leaves.
        min_area_px: Components with fewer pixels are dropped (specks).
    """
    boxes: list[NDArray[np.float64]] = []
    classes: list[int] = []
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (join_px, join_px))
    for value, cls in ((1, WEED), (2, CARROT)):
        m = cv2.morphologyEx((labels == value).astype(np.uint8), cv2.MORPH_CLOSE, k)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        for j in range(1, n):
            x, y, w, h, a = stats[j]
            if a < min_area_px:
                continue
            inside = (lab[y:y + h, x:x + w] == j) & (labels[y:y + h, x:x + w] == value)
            ys, xs = np.nonzero(inside)
            if len(xs) == 0:
                continue
            boxes.append(np.array([x + xs.min(), y + ys.min(), x + xs.max() + 1, y + ys.max() + 1], np.float64))
            classes.append(cls)
    if not boxes:
        return np.zeros((0, 4)), np.zeros(0, np.int64)
    return np.stack(boxes), np.array(classes, np.int64)


def skopje_samples(root: str | Path, select: Callable[[str], bool] = lambda _: True, join_px: int = 25,
                   min_area_px: int = 150) -> Iterator[Sample]:
    """Skopje carrot images whose stem *select* accepts, with plants from their label maps."""
    r = Path(root)
    for name in skopje_names(r):
        if not select(name):
            continue
        img = _read_image(r / "images" / f"{name}.jpg")
        lab = cv2.imread(str(r / "labels" / f"{name}.png"), cv2.IMREAD_GRAYSCALE)
        if lab is None or lab.shape != img.shape[:2]:
            raise InputError(r / "labels" / f"{name}.png", f"a label map of {img.shape[1]}×{img.shape[0]}",
                             "an unreadable file" if lab is None else f"{lab.shape[1]}×{lab.shape[0]}")
        if int(lab.max()) > 2:
            raise InputError(r / "labels" / f"{name}.png", "labels 0 (soil), 1 (weed), 2 (carrot)",
                             f"a label {int(lab.max())}")
        boxes, cls = label_instances(lab, join_px, min_area_px)
        yield Sample(img, boxes, cls, "skopje", name, lab)


def fold_of(index: int, folds: int) -> int:
    """Cross-validation fold of the *index*-th image in name order (round robin)."""
    return index % folds


def training_names(names: list[str], folds: int, hold_out_fold: int | None) -> set[str]:
    """The names (in name order) outside the held-out fold (``None``: all of them)."""
    return {n for i, n in enumerate(names) if hold_out_fold is None or fold_of(i, folds) != hold_out_fold}


def real_samples(cwfid: str | Path | None, skopje: str | Path | None, folds: int, hold_out_fold: int | None,
                 record: dict[str, Any]) -> Iterator[Sample]:
    """The CWFID and Skopje images (those folders given) outside the held-out fold, in name order; *record*
    gets, per set, the names ``trained_on`` and ``held_out``."""
    if cwfid is not None:
        from rowsight.eval.segmentation import read_cwfid

        names = [s.name for s in read_cwfid(cwfid) if s.polygons]
        keep = training_names(names, folds, hold_out_fold)
        record["cwfid"] = {"trained_on": sorted(keep), "held_out": sorted(set(names) - keep)}
        yield from cwfid_samples(cwfid, lambda n: n in keep)
    if skopje is not None:
        names = skopje_names(skopje)
        keep = training_names(names, folds, hold_out_fold)
        record["skopje"] = {"trained_on": sorted(keep), "held_out": sorted(set(names) - keep)}
        yield from skopje_samples(skopje, lambda n: n in keep)


__all__ = [
    "CARROT",
    "CLASS_NAMES",
    "SIM_SPECIES_CLASS",
    "WEED",
    "Sample",
    "cwfid_samples",
    "fold_of",
    "label_instances",
    "real_samples",
    "sim_samples",
    "skopje_names",
    "skopje_samples",
    "training_names",
]
