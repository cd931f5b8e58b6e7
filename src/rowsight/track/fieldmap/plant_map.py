"""The persistent plant map: every plant ever seen, in field metres (struct-of-arrays, growable)."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

TENTATIVE = -1


class PlantMap:
    """Plants in the field frame, confirmed (with an id) and tentative (id −1, not yet reported).

    Rows are never reordered while a run is in progress except by :meth:`compact`, which only drops
    dead tentative rows; confirmed plants are never removed, so an id always maps to one plant.

    Attributes (each an array over rows):
        ids: int64 plant id, −1 while tentative.
        xy_field_m: ``(N, 2)`` position estimate (running mean of unclipped observations).
        size_px: ``(N, 2)`` smoothed box width and height in pixels (unclipped observations only).
        offset_px: ``(N, 2)`` smoothed offset of the detected box centre from the map's projection
            (what a rigid ground map cannot explain: canopy parallax, leaf motion, annotation habits).
        n_pos: unclipped position observations merged.
        n_size: unclipped size observations merged.
        hits: frames with a matched detection.
        in_view: frames the plant was predicted well inside the image while the pose was trusted.
        misses: consecutive in-view frames without a match.
        first_frame, last_frame: frame numbers of the first and latest match.
        class_id: int64 class of the latest matched detection (what a filled-in box reports).
        alive: False for deleted tentative rows.
    """

    _FIELDS: ClassVar[dict[str, tuple[tuple[int, ...], Any, Any]]] = {
        "ids": ((), np.int64, TENTATIVE),
        "xy_field_m": ((2,), np.float64, np.nan),
        "size_px": ((2,), np.float64, np.nan),
        "offset_px": ((2,), np.float64, 0.0),
        "n_pos": ((), np.int64, 0),
        "n_size": ((), np.int64, 0),
        "hits": ((), np.int64, 0),
        "in_view": ((), np.int64, 0),
        "misses": ((), np.int64, 0),
        "filled": ((), np.int64, 0),
        "first_frame": ((), np.int64, 0),
        "last_frame": ((), np.int64, 0),
        "class_id": ((), np.int64, 0),
        "alive": ((), bool, True),
    }

    def __init__(self, capacity: int = 256) -> None:
        self.n = 0
        self._cap = capacity
        for name, (shape, dtype, fill) in self._FIELDS.items():
            setattr(self, name, np.full((capacity, *shape), fill, dtype=dtype))

    # typed views for readers -------------------------------------------------------
    ids: NDArray[np.int64]
    xy_field_m: NDArray[np.float64]
    size_px: NDArray[np.float64]
    offset_px: NDArray[np.float64]
    n_pos: NDArray[np.int64]
    n_size: NDArray[np.int64]
    hits: NDArray[np.int64]
    in_view: NDArray[np.int64]
    misses: NDArray[np.int64]
    filled: NDArray[np.int64]
    first_frame: NDArray[np.int64]
    last_frame: NDArray[np.int64]
    class_id: NDArray[np.int64]
    alive: NDArray[np.bool_]

    def _grow(self) -> None:
        new_cap = self._cap * 2
        for name, (shape, dtype, fill) in self._FIELDS.items():
            old = getattr(self, name)
            arr = np.full((new_cap, *shape), fill, dtype=dtype)
            arr[: self._cap] = old
            setattr(self, name, arr)
        self._cap = new_cap

    def add(self, xy_field_m: NDArray[np.float64], size_px: NDArray[np.float64], frame: int,
            position_known: bool) -> int:
        """Append a tentative plant; returns its row."""
        if self.n == self._cap:
            self._grow()
        r = self.n
        for name, (_, _, fill) in self._FIELDS.items():
            getattr(self, name)[r] = fill
        self.xy_field_m[r] = xy_field_m
        self.size_px[r] = size_px
        self.n_pos[r] = 1 if position_known else 0
        self.n_size[r] = 1 if position_known else 0
        self.hits[r] = 1
        self.first_frame[r] = frame
        self.last_frame[r] = frame
        self.n += 1
        return r

    def compact(self) -> None:
        """Drop dead tentative rows (confirmed rows are never dead)."""
        keep = np.flatnonzero(self.alive[: self.n])
        if len(keep) == self.n:
            return
        for name in self._FIELDS:
            arr = getattr(self, name)
            arr[: len(keep)] = arr[keep]
        self.n = len(keep)

    def view(self, name: str) -> NDArray[Any]:
        return getattr(self, name)[: self.n]

    def confirmed_rows(self) -> NDArray[np.int64]:
        return np.flatnonzero(self.ids[: self.n] >= 0)

    def state(self) -> dict[str, list[Any]]:
        """Plain lists of every live row (for checkpoints)."""
        keep = np.flatnonzero(self.alive[: self.n])
        out: dict[str, list[Any]] = {}
        for name in self._FIELDS:
            arr = getattr(self, name)[keep]
            if arr.dtype.kind == "f":  # JSON has no NaN: unknown values become null
                arr = np.where(np.isnan(arr), None, arr.astype(object))
            out[name] = arr.tolist()
        return out

    @classmethod
    def from_state(cls, state: dict[str, list[Any]]) -> PlantMap:
        n = len(state["ids"])
        m = cls(capacity=max(256, 2 * n))
        for name, (shape, dtype, _) in cls._FIELDS.items():
            if name in state:
                getattr(m, name)[:n] = np.asarray(state[name], dtype=dtype).reshape((n, *shape))
        m.n = n
        return m
