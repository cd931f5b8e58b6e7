"""``Tracks``: the validated struct-of-arrays that leaves every tracker, one row per plant seen now."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError


@dataclass(frozen=True, eq=False)
class Tracks:
    """Plants a tracker reports for one frame.

    Attributes:
        ids: ``(N,)`` int64 plant ids, unique within the frame; an id is never reused for another plant.
        xyxy: ``(N, 4)`` float64 boxes in pixels of the current image.
        scores: ``(N,)`` float64 confidences.
        det_index: ``(N,)`` int64 index of the matched row in this frame's ``Detections``, or -1 when the
            box was predicted (no detection matched this frame).
        xy_field_m: ``(N, 2)`` float64 plant positions in the field frame, NaN when the tracker has none.
        data: per-row extras, each of length N (e.g. ``"radius_m"``, ``"age_frames"``).
        class_ids: ``(N,)`` int64 class of each plant, in the detector's ids (0 = crop/plant by convention,
            1 = weed; zeros when the tracker is given none): the class of the plant's latest matched detection.
    """

    ids: NDArray[np.int64]
    xyxy: NDArray[np.float64]
    scores: NDArray[np.float64] | None = None
    det_index: NDArray[np.int64] | None = None
    xy_field_m: NDArray[np.float64] | None = None
    data: Mapping[str, NDArray[Any]] = field(default_factory=dict)
    class_ids: NDArray[np.int64] | None = None

    def __post_init__(self) -> None:
        ids = np.array(self.ids, dtype=np.int64).reshape(-1)
        n = len(ids)
        xyxy = np.array(self.xyxy, dtype=np.float64).reshape(-1, 4)
        if len(xyxy) != n:
            raise InputError(None, f"Tracks.xyxy of shape ({n}, 4)", f"shape {xyxy.shape}")
        if n > 1:
            srt = np.sort(ids)
            if (srt[1:] == srt[:-1]).any():
                raise InputError(None, "unique track ids within a frame", f"ids {srt.tolist()}")
        if not np.isfinite(xyxy).all():
            raise InputError(None, "finite track boxes", "NaN or inf")
        scores = np.ones(n) if self.scores is None else np.array(self.scores, dtype=np.float64).reshape(-1)
        det = (np.full(n, -1, dtype=np.int64) if self.det_index is None
               else np.array(self.det_index, dtype=np.int64).reshape(-1))
        xy = (np.full((n, 2), np.nan) if self.xy_field_m is None
              else np.array(self.xy_field_m, dtype=np.float64).reshape(-1, 2))
        cls = (np.zeros(n, dtype=np.int64) if self.class_ids is None
               else np.array(self.class_ids, dtype=np.int64).reshape(-1))
        for name, arr in (("scores", scores), ("det_index", det), ("xy_field_m", xy), ("class_ids", cls)):
            if len(arr) != n:
                raise InputError(None, f"Tracks.{name} of length {n}", f"length {len(arr)}")
        if n and det.min() < -1:
            raise InputError(None, "Tracks.det_index of -1 (predicted) or a detection index >= 0",
                             f"{int(det.min())}")
        data: dict[str, NDArray[Any]] = {}
        for key, value in self.data.items():
            arr = np.array(value)
            if arr.ndim == 0 or len(arr) != n:
                raise InputError(None, f"Tracks.data[{key!r}] of length {n}", f"shape {arr.shape}")
            arr.flags.writeable = False
            data[key] = arr
        for arr in (ids, xyxy, scores, det, xy, cls):
            arr.flags.writeable = False
        set_ = object.__setattr__
        set_(self, "ids", ids)
        set_(self, "xyxy", xyxy)
        set_(self, "scores", scores)
        set_(self, "det_index", det)
        set_(self, "xy_field_m", xy)
        set_(self, "data", data)
        set_(self, "class_ids", cls)

    @classmethod
    def empty(cls) -> Tracks:
        return cls(np.zeros(0, dtype=np.int64), np.zeros((0, 4)))

    def __len__(self) -> int:
        return len(self.ids)

    def __getitem__(self, index: Any) -> Tracks:
        if isinstance(index, int | np.integer):
            index = np.array([int(index)])
        return Tracks(
            self.ids[index], self.xyxy[index], self.scores[index], self.det_index[index],
            self.xy_field_m[index], {k: v[index] for k, v in self.data.items()}, self.class_ids[index],
        )

    def __repr__(self) -> str:
        return f"Tracks(n={len(self)}, ids={self.ids.tolist()[:8]}{'…' if len(self) > 8 else ''})"
