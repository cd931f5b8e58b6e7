"""Builders shared by the weeding tests (no tests here): plants, layouts, a fake wrist check and camera."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from rowsight.act.weeding import PickTarget, WristObservation
from rowsight.core.camera import Camera, CameraIntrinsics
from rowsight.core.detections import Detections
from rowsight.core.plants import CROP, WEED, Plants
from rowsight.core.rgbd import RGBDImage
from rowsight.core.transforms import Transform3D

NAN = float("nan")


def make_plants(rows: Sequence[Mapping[str, float]]) -> Plants:
    """Plants from dicts with ``x, y`` and optionally ``crop`` (bool), ``d`` (diameter), ``h`` (height),
    ``soil`` (soil z), ``id``. Defaults: a weed of 40 mm diameter, 80 mm tall, on soil at z = 0."""
    n = len(rows)
    ids = [int(r.get("id", 100 + i)) for i, r in enumerate(rows)]
    cls = [CROP if r.get("crop", False) else WEED for r in rows]
    d = np.array([float(r.get("d", 0.04)) for r in rows])
    h = np.array([float(r.get("h", 0.08)) for r in rows])
    soil = np.array([float(r.get("soil", 0.0)) for r in rows])
    xyz = np.array([[float(r["x"]), float(r["y"]), float(r.get("soil", 0.0))] for r in rows]).reshape(-1, 3)
    boxes = np.column_stack([np.arange(n) * 10.0, np.zeros(n), np.arange(n) * 10.0 + 5, np.full(n, 5.0)])
    det = Detections(boxes.reshape(-1, 4), np.ones(n), np.array(cls, dtype=np.int64))
    top = soil + h
    return Plants(np.array(ids, dtype=np.int64), det, xyz, 0.8 * d, d, np.pi * (d / 2) ** 2, h, soil, top,
                  np.array([1.0 if c == CROP else 0.0 for c in cls]))


def crop_grid(spacing: float = 0.25, d: float = 0.07, h: float = 0.12, start_id: int = 1) -> list[dict]:
    """12 crops: 3 rows (y) × 4 along x, as in the paper's greenhouse patch."""
    out = []
    k = start_id
    for y in (0.15, 0.40, 0.65):
        for x in (0.10, 0.10 + spacing, 0.10 + 2 * spacing, 0.10 + 3 * spacing):
            out.append({"x": x, "y": y, "crop": True, "d": d, "h": h, "id": k})
            k += 1
    return out


def random_layout(seed: int, weeds: int = 10, crops: bool = True) -> Plants:
    """The crop grid plus *weeds* weeds at random positions (some near crops, some out of reach)."""
    rng = np.random.default_rng(seed)
    rows = crop_grid() if crops else []
    for i in range(weeds):
        rows.append({"x": float(rng.uniform(0.02, 0.78)), "y": float(rng.uniform(0.02, 0.78)),
                     "d": float(rng.uniform(0.015, 0.05)), "h": float(rng.uniform(0.055, 0.12)),
                     "soil": float(rng.uniform(-0.01, 0.01)), "id": 200 + i})
    return make_plants(rows)


def free_weeds_layout(seed: int, weeds: int = 10) -> Plants:
    """The crop grid and *weeds* weeds in the inter-rows, all pickable."""
    rng = np.random.default_rng(seed)
    rows = crop_grid()
    for i in range(weeds):
        rows.append({"x": float(rng.uniform(0.05, 0.75)), "y": float(rng.choice([0.275, 0.525, 0.03, 0.77])),
                     "d": 0.02, "h": 0.08, "id": 200 + i})
    return make_plants(rows)


class FakeWrist:
    """A wrist check answering from a table ``plant id → WristObservation`` (default: weed, no refinement)."""

    def __init__(self, answers: Mapping[int, WristObservation] | None = None) -> None:
        self.answers = dict(answers or {})
        self.calls: list[tuple[int, tuple[float, float, float]]] = []

    def check(self, target: PickTarget, rgbd: RGBDImage) -> WristObservation:
        self.calls.append((target.plant_id, tuple(float(v) for v in rgbd.camera.T_robot_camera.t_m)))
        return self.answers.get(target.plant_id, WristObservation("weed"))


def fake_capture(T_gantry_camera: Transform3D) -> RGBDImage:
    """An 8×6 image of flat soil 0.3 m below whatever pose it is taken at."""
    cam = Camera(CameraIntrinsics(8, 6, 5.0, 5.0, 3.5, 2.5), T_gantry_camera)
    return RGBDImage(np.zeros((6, 8, 3), dtype=np.uint8), np.full((6, 8), 0.3, dtype=np.float32), cam)
