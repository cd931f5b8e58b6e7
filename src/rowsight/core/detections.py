"""``Detections``: the validated struct-of-arrays that leaves every detector."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.arrays import frozen, row_columns
from rowsight.core.boxes import box_centers
from rowsight.core.errors import InputError

Index = int | slice | NDArray[np.bool_] | NDArray[np.integer] | list[int] | list[bool]



@dataclass(frozen=True, eq=False)
class Detections:
    """Objects found in one image, one row per object.

    Arrays are read-only; stages build new ``Detections`` rather than editing one.

    Attributes:
        xyxy: ``(N, 4)`` float64 boxes ``[x1, y1, x2, y2]`` in pixels.
        scores: ``(N,)`` float64 confidences in ``[0, 1]``.
        class_ids: ``(N,)`` int64 class ids (0 = crop/plant by convention, 1 = weed).
        masks: ``(N, H, W)`` bool instance masks, or ``None``.
        centroids: ``(N, 2)`` float64 ``(u, v)`` pixel centroids (mask centroid, else box centre).
        areas: ``(N,)`` float64 areas in pixels² (mask area, else box area).
        data: per-row extras, each an array of length N (e.g. ``"lane"``, ``"clipped"``).
    """

    xyxy: NDArray[np.float64]
    scores: NDArray[np.float64] | None = None
    class_ids: NDArray[np.int64] | None = None
    masks: NDArray[np.bool_] | None = None
    centroids: NDArray[np.float64] | None = None
    areas: NDArray[np.float64] | None = None
    data: Mapping[str, NDArray[Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        xyxy = np.array(self.xyxy, dtype=np.float64).reshape(-1, 4)
        n = len(xyxy)
        wh = xyxy[:, 2:4] - xyxy[:, 0:2]
        if n and not (wh >= 0).all():  # also false for NaN; inf - inf is NaN
            bad = "NaN or inf" if not np.isfinite(xyxy).all() else "an inverted box"
            raise InputError(None, "finite boxes with x2 >= x1 and y2 >= y1", bad)
        if n and not np.isfinite(wh).all():
            raise InputError(None, "finite boxes with x2 >= x1 and y2 >= y1", "NaN or inf")

        def vec(name: str, value: ArrayLike | None, default: NDArray[Any], dtype: Any) -> NDArray[Any]:
            arr = default if value is None else np.array(value, dtype=dtype).reshape(-1)
            if arr.shape != (n,):
                raise InputError(None, f"Detections.{name} of length {n}", f"shape {arr.shape}")
            return arr

        scores = vec("scores", self.scores, np.ones(n), np.float64)
        class_ids = vec("class_ids", self.class_ids, np.zeros(n, dtype=np.int64), np.int64)
        masks = None
        if self.masks is not None:
            masks = np.array(self.masks, dtype=bool)
            if masks.ndim != 3 or len(masks) != n:
                raise InputError(None, f"masks of shape ({n}, H, W)", f"shape {masks.shape}")
        if self.centroids is None:
            if masks is not None and n:
                centroids = _mask_centroids(masks, xyxy)
            else:
                centroids = (xyxy[:, 0:2] + xyxy[:, 2:4]) * 0.5
        else:
            centroids = np.array(self.centroids, dtype=np.float64).reshape(-1, 2)
            if len(centroids) != n:
                raise InputError(None, f"centroids of shape ({n}, 2)", f"shape {centroids.shape}")
        if self.areas is None:
            if masks is not None:  # explicit row length: reshape(0, -1) fails on an empty stack
                areas = masks.reshape(n, masks.shape[1] * masks.shape[2]).sum(axis=1).astype(np.float64)
            else:
                areas = wh[:, 0] * wh[:, 1]
        else:
            areas = vec("areas", self.areas, np.zeros(n), np.float64)
        data = row_columns(self.data, n, "Detections")
        object.__setattr__(self, "xyxy", frozen(xyxy))
        object.__setattr__(self, "scores", frozen(scores))
        object.__setattr__(self, "class_ids", frozen(class_ids))
        object.__setattr__(self, "masks", None if masks is None else frozen(masks))
        object.__setattr__(self, "centroids", frozen(centroids))
        object.__setattr__(self, "areas", frozen(areas))
        object.__setattr__(self, "data", data)

    # ------------------------------------------------------------------ builders
    @classmethod
    def empty(cls, with_masks_shape: tuple[int, int] | None = None) -> Detections:
        """No detections (optionally with an empty ``(0, H, W)`` mask stack)."""
        masks = None if with_masks_shape is None else np.zeros((0, *with_masks_shape), dtype=bool)
        return cls(np.zeros((0, 4)), masks=masks)

    @classmethod
    def merge(cls, parts: Iterable[Detections]) -> Detections:
        """Concatenate several ``Detections`` (same data keys; masks kept only if all have them)."""
        items = list(parts)
        if not items:
            return cls.empty()
        keys = set(items[0].data)
        for d in items[1:]:
            if set(d.data) != keys:
                raise InputError(None, f"the same data keys {sorted(keys)}", str(sorted(d.data)))
        have_masks = all(d.masks is not None for d in items)
        masks = None
        if have_masks:
            shapes = {d.masks.shape[1:] for d in items if d.masks is not None}
            if len(shapes) > 1:
                raise InputError(None, "masks of one image size", str(sorted(shapes)))
            masks = np.concatenate([d.masks for d in items if d.masks is not None])
        return cls(
            np.concatenate([d.xyxy for d in items]),
            scores=np.concatenate([d.scores for d in items]),
            class_ids=np.concatenate([d.class_ids for d in items]),
            masks=masks,
            centroids=np.concatenate([d.centroids for d in items]),
            areas=np.concatenate([d.areas for d in items]),
            data={k: np.concatenate([d.data[k] for d in items]) for k in keys},
        )

    def with_data(self, **columns: ArrayLike) -> Detections:
        """A copy with extra (or replaced) per-row data columns."""
        data = dict(self.data)
        data.update({k: np.asarray(v) for k, v in columns.items()})
        return Detections(
            self.xyxy, self.scores, self.class_ids, self.masks, self.centroids, self.areas, data
        )

    def without_masks(self) -> Detections:
        return Detections(self.xyxy, self.scores, self.class_ids, None, self.centroids, self.areas, self.data)

    # ------------------------------------------------------------------ access
    def __len__(self) -> int:
        return len(self.xyxy)

    def __getitem__(self, index: Index) -> Detections:
        if isinstance(index, int | np.integer):
            index = np.array([int(index)])
        elif isinstance(index, list):
            index = np.asarray(index)
        if isinstance(index, np.ndarray) and index.dtype == bool and index.shape != (len(self),):
            raise IndexError(f"boolean index of length {len(index)} for {len(self)} detections")
        return Detections(
            self.xyxy[index],
            scores=self.scores[index],
            class_ids=self.class_ids[index],
            masks=None if self.masks is None else self.masks[index],
            centroids=self.centroids[index],
            areas=self.areas[index],
            data={k: v[index] for k, v in self.data.items()},
        )

    def __iter__(self) -> Iterator[Detections]:
        for i in range(len(self)):
            yield self[i]

    def __repr__(self) -> str:
        masks = "none" if self.masks is None else "x".join(map(str, self.masks.shape[1:]))
        return f"Detections(n={len(self)}, masks={masks}, data={sorted(self.data)})"

    def union_mask(self, shape: tuple[int, int] | None = None) -> NDArray[np.bool_]:
        """All instance masks OR-ed into one ``(H, W)`` mask."""
        if self.masks is None:
            raise InputError(None, "Detections with masks", "no masks")
        if len(self) == 0:
            return np.zeros(shape or self.masks.shape[1:], dtype=bool)
        return np.any(self.masks, axis=0)


def _mask_centroids(masks: NDArray[np.bool_], xyxy: NDArray[np.float64]) -> NDArray[np.float64]:
    n, _, _ = masks.shape
    out = box_centers(xyxy)
    for i in range(n):
        ys, xs = np.nonzero(masks[i])
        if len(xs):
            out[i] = (xs.mean(), ys.mean())
    return out
