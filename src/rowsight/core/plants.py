"""``Plants``: plants measured in 3-D at one stop — the boundary between perception and a tool's planner.

A detector gives :class:`~rowsight.core.detections.Detections` (pixels); an RGB-D characterisation step adds
what a tool needs in metres, in one named frame (the weeding app's ``gantry`` frame: origin at the
workspace corner on the nominal soil plane, x and y along the gantry's axes, z up). Planners read
``Plants`` and never go back to pixels.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.arrays import frozen, row_columns
from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.core.transforms import Transform3D

#: ``Plants.class_ids`` values (as ``Detections`` from a ``--crop`` detector: 0 = crop, 1 = weed).
CROP, WEED = 0, 1
#: ``Plants.class_names`` of a crop-versus-weed table (the default).
CROP_WEED_NAMES: tuple[str, ...] = ("crop", "weed")
#: Columns every ``Plants`` has, each ``(N,)`` float64 unless noted.
COLUMNS: tuple[str, ...] = (
    "min_diameter_m", "max_diameter_m", "area_m2", "height_m", "soil_z_m", "top_z_m", "p_crop",
)



@dataclass(frozen=True, eq=False)
class Plants:
    """One row per plant seen at one stop.

    Attributes:
        ids: ``(N,)`` int64 plant ids, unique within the table (the owner's counter; never reused).
        detections: The image-space rows (boxes, masks, centroids in pixels; ``class_ids`` 0 = crop, 1 = weed).
        xyz_m: ``(N, 3)`` float64 centre of mass of the plant's mask projected to the soil under it:
            ``(x, y)`` in *frame*, ``z`` = ``soil_z_m`` (metres).
        min_diameter_m, max_diameter_m: ``(N,)`` minor and major axis of the ellipse fitted to the mask, metres.
        area_m2: ``(N,)`` mask area on the ground, m².
        height_m: ``(N,)`` plant height above the soil around it, metres (NaN: no depth).
        soil_z_m: ``(N,)`` height of the soil around the plant in *frame* (metres; NaN: no depth).
        top_z_m: ``(N,)`` highest leaf in *frame* (a robust maximum, metres; NaN: no depth).
        p_crop: ``(N,)`` P(crop) in [0, 1] from the classifier (1.0 / 0.0 where a rule decided).
        frame: The frame of every metric column.
        data: Per-row extras, each of length N (e.g. ``"row_vetoed"``, ``"fragments"``).
        class_names: Names of the class ids (``class_names[k]`` names id ``k``); every id is below its length.
            The default ``("crop", "weed")``; the fertilisation characterizer's four crop classes
            (:data:`rowsight.detect.characterize.CLASS_NAMES`) have no weed.
    """

    ids: NDArray[np.int64]
    detections: Detections
    xyz_m: NDArray[np.float64]
    min_diameter_m: NDArray[np.float64]
    max_diameter_m: NDArray[np.float64]
    area_m2: NDArray[np.float64]
    height_m: NDArray[np.float64]
    soil_z_m: NDArray[np.float64]
    top_z_m: NDArray[np.float64]
    p_crop: NDArray[np.float64]
    frame: str = "gantry"
    data: Mapping[str, NDArray[Any]] = field(default_factory=dict)
    class_names: tuple[str, ...] = CROP_WEED_NAMES

    def __post_init__(self) -> None:
        if not isinstance(self.detections, Detections):
            raise InputError(None, "Plants.detections as Detections", type(self.detections).__name__)
        n = len(self.detections)
        ids = np.array(self.ids, dtype=np.int64).reshape(-1)
        if ids.shape != (n,):
            raise InputError(None, f"Plants.ids of length {n}", f"shape {ids.shape}")
        if len(np.unique(ids)) != n:
            raise InputError(None, "unique Plants.ids", "repeated ids")
        xyz = np.array(self.xyz_m, dtype=np.float64).reshape(-1, 3)
        if len(xyz) != n:
            raise InputError(None, f"Plants.xyz_m of shape ({n}, 3)", f"{len(xyz)} rows")
        if n and not np.isfinite(xyz[:, :2]).all():
            raise InputError(None, "finite plant positions xyz_m[:, :2]", "NaN or inf")
        for name in COLUMNS:
            arr = np.array(getattr(self, name), dtype=np.float64).reshape(-1)
            if arr.shape != (n,):
                raise InputError(None, f"Plants.{name} of length {n}", f"shape {arr.shape}")
            object.__setattr__(self, name, frozen(arr))
        p = self.p_crop
        if n and not (np.all(p >= 0) and np.all(p <= 1)):
            raise InputError(None, "Plants.p_crop in [0, 1]", f"{p.min():g}..{p.max():g}")
        if not isinstance(self.frame, str) or not self.frame:
            raise InputError(None, "a frame name", repr(self.frame))
        data = row_columns(self.data, n, "Plants")
        names = self.class_names
        if (not isinstance(names, tuple | list) or not names
                or not all(isinstance(c, str) and c for c in names) or len(set(names)) != len(names)):
            raise InputError(None, "Plants.class_names as a tuple of distinct non-empty names", repr(names))
        cls_ids = self.detections.class_ids
        if n and (cls_ids.min() < 0 or cls_ids.max() >= len(names)):
            raise InputError(None, f"class ids in [0, {len(names)}) (class_names {tuple(names)})",
                             f"{cls_ids.min()}..{cls_ids.max()}")
        object.__setattr__(self, "class_names", tuple(names))
        object.__setattr__(self, "ids", frozen(ids))
        object.__setattr__(self, "xyz_m", frozen(xyz))
        object.__setattr__(self, "data", data)

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def class_ids(self) -> NDArray[np.int64]:
        """``(N,)`` class ids named by :attr:`class_names` (default: 0 = crop, 1 = weed)."""
        return self.detections.class_ids

    @property
    def is_crop(self) -> NDArray[np.bool_]:
        """``(N,)`` True for every plant not of the class named ``"weed"`` (all, when there is none)."""
        if "weed" not in self.class_names:
            return np.ones(len(self), dtype=bool)
        return self.detections.class_ids != self.class_names.index("weed")

    def in_frame(self, T_new_old: Transform3D, frame: str) -> Plants:
        """The same plants with their metric columns in another frame whose z axis is this frame's z axis.

        ``xyz_m`` is rotated and translated; ``soil_z_m`` and ``top_z_m`` shift by the translation's z;
        diameters, areas and heights (differences within the plant) are unchanged; data columns are copied
        as they are (metric data columns are radii and spreads, frame-free).

        Args:
            T_new_old: Maps points of :attr:`frame` into *frame* (its rotation must keep z up: a yaw only).
            frame: The new frame's name.

        Raises:
            InputError: The rotation tilts the vertical (heights would no longer be heights), or *frame* is
                not a name.
        """
        if not isinstance(T_new_old, Transform3D):
            raise InputError(None, "T_new_old as a Transform3D", type(T_new_old).__name__)
        if not isinstance(frame, str) or not frame:
            raise InputError(None, "a frame name", repr(frame))
        R, t = T_new_old.R, T_new_old.t_m
        if abs(R[2, 2] - 1.0) > 1e-6:
            tilt = math.degrees(math.acos(float(np.clip(R[2, 2], -1.0, 1.0))))
            raise InputError(None, f"a transform {self.frame!r} -> {frame!r} that keeps z up (a yaw only)",
                             f"the vertical tilted by {tilt:.3g} deg")
        xyz = self.xyz_m @ R.T + t
        dz = float(t[2])
        return Plants(self.ids, self.detections, xyz, self.min_diameter_m, self.max_diameter_m, self.area_m2,
                      self.height_m, self.soil_z_m + dz, self.top_z_m + dz, self.p_crop, frame, dict(self.data),
                      self.class_names)

    def __getitem__(self, index: ArrayLike) -> Plants:
        idx = np.asarray(index)
        if idx.ndim == 0:
            idx = idx.reshape(1)
        return Plants(
            ids=self.ids[idx], detections=self.detections[idx], xyz_m=self.xyz_m[idx],
            min_diameter_m=self.min_diameter_m[idx], max_diameter_m=self.max_diameter_m[idx],
            area_m2=self.area_m2[idx], height_m=self.height_m[idx], soil_z_m=self.soil_z_m[idx],
            top_z_m=self.top_z_m[idx], p_crop=self.p_crop[idx], frame=self.frame,
            data={k: v[idx] for k, v in self.data.items()}, class_names=self.class_names,
        )

    def with_data(self, **columns: ArrayLike) -> Plants:
        """A copy with extra (or replaced) per-row data columns."""
        data = dict(self.data)
        data.update({k: np.asarray(v) for k, v in columns.items()})
        return Plants(self.ids, self.detections, self.xyz_m, self.min_diameter_m, self.max_diameter_m,
                      self.area_m2, self.height_m, self.soil_z_m, self.top_z_m, self.p_crop, self.frame, data,
                      self.class_names)

    def __repr__(self) -> str:
        if "weed" not in self.class_names:
            return f"Plants(n={len(self)}, classes={list(self.class_names)}, frame={self.frame!r})"
        crops = int(self.is_crop.sum())
        return f"Plants(n={len(self)}, crops={crops}, weeds={len(self) - crops}, frame={self.frame!r})"

    @classmethod
    def empty(cls, frame: str = "gantry", class_names: tuple[str, ...] = CROP_WEED_NAMES) -> Plants:
        z = np.zeros(0)
        return cls(np.zeros(0, dtype=np.int64), Detections.empty(), np.zeros((0, 3)), z, z, z, z, z, z, z, frame,
                   class_names=class_names)
