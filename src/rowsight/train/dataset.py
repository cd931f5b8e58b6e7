"""A user's labelled dataset as training samples: a YOLO dataset folder or a COCO ``.json`` (``--dataset``).

The labels are read by :mod:`rowsight.io.labels` (one home for COCO, YOLO and MOT files); the images from the
YOLO folder's ``images/``, or for COCO from ``images`` (default: the ``.json``'s folder) by ``file_name``.

Class names: trained on the dataset alone, the model gets the dataset's names. Trained together with the
simulator or the real sets, the dataset's names must be classes of the shipped model (:data:`CLASS_NAMES`), and
its ids are renumbered to them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rowsight.core.boxes import xywh_to_xyxy
from rowsight.core.errors import InputError
from rowsight.io.images import read_image
from rowsight.io.labels import read_labels
from rowsight.train.data import CLASS_NAMES, Sample


def dataset_format(path: Path) -> str:
    """``yolo`` for a folder, ``coco`` for a ``.json`` file.

    Raises:
        InputError: Neither.
    """
    if path.is_dir():
        return "yolo"
    if path.suffix.lower() == ".json" and path.is_file():
        return "coco"
    raise InputError(path, "a YOLO dataset folder or a COCO .json file (--dataset)",
                     "no such file" if not path.exists() else f"a {path.suffix or 'suffix-less'} file")


def labelled_samples(path: str | Path, images: str | Path | None = None
                     ) -> tuple[tuple[str, ...], list[Sample]]:
    """The class names and one :class:`Sample` per image of a dataset (source ``"dataset"``).

    Raises:
        InputError: Bad labels (the file and entry or line named) or a missing or undecodable image.
    """
    p = Path(path)
    fmt = dataset_format(p)
    coco = read_labels(p, fmt)
    root = p / "images" if fmt == "yolo" else Path(images) if images is not None else p.parent
    cat_ids = sorted(coco.categories)
    remap = {c: i for i, c in enumerate(cat_ids)}
    by_image: dict[int, list[int]] = {}
    for k, a in enumerate(coco.annotations):
        by_image.setdefault(a.image_id, []).append(k)
    samples = []
    for im in coco.images:
        anns = [coco.annotations[k] for k in by_image.get(im.id, [])]
        img = read_image(root / im.file_name)
        xyxy = xywh_to_xyxy(np.array([a.bbox for a in anns], dtype=np.float64).reshape(-1, 4))
        cls = np.array([remap[a.category_id] for a in anns], dtype=np.int64)
        samples.append(Sample(img, xyxy, cls, "dataset", im.file_name))
    return tuple(coco.categories[c] for c in cat_ids), samples


def onto_class_names(names: Sequence[str], samples: list[Sample], target: Sequence[str] = CLASS_NAMES,
                     source: str | Path | None = None) -> list[Sample]:
    """*samples* labelled with *names* renumbered to the classes *target*.

    Raises:
        InputError: A name that is not in *target* (train on the dataset alone to keep its own classes).
    """
    unknown = [n for n in names if n not in target]
    if unknown:
        raise InputError(source, f"dataset classes among the shipped model's ({', '.join(target)}) to train with "
                         "the simulator or CWFID/Skopje; or the dataset alone (--sim-images 0) for its own classes",
                         f"{', '.join(map(repr, unknown))}")
    ids = np.array([list(target).index(n) for n in names], dtype=np.int64)
    return [Sample(s.image_bgr, s.xyxy, ids[s.class_ids] if len(s.class_ids) else s.class_ids, s.source, s.name,
                   s.labels) for s in samples]


__all__ = ["dataset_format", "labelled_samples", "onto_class_names"]
