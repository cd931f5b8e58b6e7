"""Strip-cropping scene folders (format ``rowsight-strips-scene``, version 1): reader, writer, ground truth.

A robot drives along strips of green and red cabbage and stops every few decimetres; at each stop its tilted
camera takes colour, red-band and NIR reflectance (pixel-registered) and depth::

    SCENE/scene.json            format, version, seed, simulated, frames [{index, stem, t_s, T_field_robot}],
                                T_robot_arm (4x4), depth_scale_m, bands {"nir", "red"}, depth, ms_map, ...
    SCENE/calib.yaml            OpenCV YAML: camera_matrix, distortion_coefficients, size, T_robot_camera
    SCENE/rgb/<stem>.png        colour, 8-bit (BGR on disk; FrameImages.rgb is RGB)
    SCENE/nir/<stem>.png        uint16 NIR reflectance x 10000;  SCENE/red/<stem>.png: the red band, the same
    SCENE/depth/<stem>.png      uint16 depth along the optical axis in depth_scale_m units, 0 = none
    SCENE/ms_map/               the earlier nadir NDVI map (rowsight.io.ms_map), in the survey's ``map`` frame
    SCENE/gt/plants.json        GroundTruthStripPlant rows;  gt/T_field_map.json {"x_m", "y_m", "yaw_rad"}
    SCENE/gt/instances/<stem>.png  uint16 plant id (0 = none; weeds are 0);  gt/classes/<stem>.png uint8:
                                0 soil, 1..4 = CLASS_NAMES[0..3], 5 weed

A real scene is the same folder without ``gt/`` (``"simulated": false``). Frames: ``field`` (x along the
strips, y left, z up, origin at the start of the strips on the soil), ``robot`` (REP-103), ``camera``
(OpenCV optical), ``arm`` (the arm's base), ``map`` (the survey's).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.errors import InputError
from rowsight.core.files import write_text_atomic
from rowsight.core.georaster import GeoRaster
from rowsight.core.transforms import Pose2D, Transform3D
from rowsight.io.calibration import load_camera, save_opencv_yaml
from rowsight.io.images import read_raster
from rowsight.io.jsonfiles import read_json, read_scene_header
from rowsight.io.ms_map import read_ms_map, write_ms_map

FORMAT = "rowsight-strips-scene"
VERSION = 1
#: The paper's four classes (the same data as ``rowsight.detect.characterize.CLASS_NAMES``; a test keeps them equal).
CLASS_NAMES = ("cabbage", "red_cabbage", "small_cabbage", "small_red_cabbage")
#: A plant is "small" when its canopy diameter is below this, metres.
SMALL_DIAMETER_M = 0.25
SPECIES = ("cabbage", "red_cabbage")
#: ``gt/classes`` codes: soil, then CLASS_NAMES[i] → i + 1, then weeds.
SOIL_CODE, WEED_CODE = 0, 5
#: Reflectance images store reflectance x this.
REFLECTANCE_SCALE = 10000.0
MAX_FRAMES = 100_000
_STEM = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


def plant_class(species: str, radius_m: float) -> str:
    """The paper's class of a plant: its species, ``small_`` when the canopy diameter is below 0.25 m."""
    if species not in SPECIES:
        raise InputError(None, f"a species in {SPECIES}", repr(species))
    return ("small_" if 2.0 * radius_m < SMALL_DIAMETER_M else "") + species


def class_code(name: str) -> int:
    """The ``gt/classes`` code of a class name (1..4)."""
    return CLASS_NAMES.index(name) + 1


@dataclass(frozen=True)
class GroundTruthStripPlant:
    """One crop plant of a simulated scene (a row of ``gt/plants.json``).

    Attributes:
        id: Instance id (1-65535; the value in ``gt/instances``).
        plant_class: One of :data:`CLASS_NAMES` (``"class"`` on disk).
        species: ``"cabbage"`` or ``"red_cabbage"``.
        centre_xy_field_m: The stem on the soil, field ``(x, y)`` metres.
        radius_m: Canopy radius: the largest horizontal leaf-tip distance from the centre, metres.
        height_m: Highest leaf point above the soil, metres.
        ndvi: True mean canopy NDVI (area-weighted over the leaves seen from above).
        needs_fertilizer: Whether the plant is nitrogen-deficient.
        strip: Strip index (0 = smallest field y).
        row: Row index over the whole field (0 = smallest field y).
    """

    id: int
    plant_class: str
    species: str
    centre_xy_field_m: tuple[float, float]
    radius_m: float
    height_m: float
    ndvi: float
    needs_fertilizer: bool
    strip: int
    row: int

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "class": self.plant_class, "species": self.species,
                "centre_xy_field_m": [round(float(v), 6) for v in self.centre_xy_field_m],
                "radius_m": round(self.radius_m, 6), "height_m": round(self.height_m, 6),
                "ndvi": round(self.ndvi, 6), "needs_fertilizer": bool(self.needs_fertilizer),
                "strip": int(self.strip), "row": int(self.row)}


@dataclass(frozen=True)
class StripsFrame:
    """One stop: frame index, file stem, time (s) and the robot's exact pose in the field."""

    index: int
    stem: str
    t_s: float
    T_field_robot: Pose2D

    def to_json(self) -> dict[str, Any]:
        return {"index": self.index, "stem": self.stem, "t_s": round(self.t_s, 6),
                "T_field_robot": [round(v, 9) for v in self.T_field_robot.as_tuple()]}


@dataclass(frozen=True, eq=False)
class FrameImages:
    """One frame's images, pixel-registered.

    Attributes:
        rgb: ``(H, W, 3)`` uint8 RGB.
        nir: ``(H, W)`` float32 NIR reflectance, or ``None``.
        red: ``(H, W)`` float32 red-band reflectance, or ``None``.
        depth_m: ``(H, W)`` float32 depth along the optical axis, metres, NaN = none; or ``None``.
    """

    rgb: NDArray[np.uint8]
    nir: NDArray[np.float32] | None = None
    red: NDArray[np.float32] | None = None
    depth_m: NDArray[np.float32] | None = None


@dataclass(frozen=True, eq=False)
class StripsScene:
    """A scene folder read by :func:`read_strips_scene` (images load per frame with :meth:`load`)."""

    path: Path
    seed: int | None
    simulated: bool
    camera: Camera
    T_robot_arm: Transform3D
    frames: list[StripsFrame]
    depth_scale_m: float
    bands: dict[str, str | None]
    depth_dir: str | None
    ms_map: GeoRaster | None
    gt_plants: tuple[GroundTruthStripPlant, ...] = ()
    gt_T_field_map: Pose2D | None = None
    illuminance_lux: float | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)

    def _frame(self, i: int) -> StripsFrame:
        if not 0 <= i < len(self.frames):
            raise InputError(self.path, f"a frame index in [0, {len(self.frames)})", str(i))
        return self.frames[i]

    def load(self, i: int) -> FrameImages:
        """Frame *i*'s images (colour always; the bands and depth when the scene has them)."""
        fr = self._frame(i)
        size = self.camera.intrinsics.size
        bgr = _image(self.path / "rgb" / f"{fr.stem}.png", "an 8-bit colour image", np.uint8, 3, size)
        bands: dict[str, NDArray[np.float32] | None] = {}
        for band in ("nir", "red"):
            d = self.bands.get(band)
            if d is None:
                bands[band] = None
                continue
            raw = _image(self.path / d / f"{fr.stem}.png", f"a uint16 {band} reflectance image", np.uint16, 1, size)
            bands[band] = raw.astype(np.float32) / np.float32(REFLECTANCE_SCALE)
        depth = None
        if self.depth_dir is not None:
            raw = _image(self.path / self.depth_dir / f"{fr.stem}.png", "a uint16 depth image", np.uint16, 1, size)
            depth = raw.astype(np.float32) * np.float32(self.depth_scale_m)
            depth[raw == 0] = np.nan
        return FrameImages(np.ascontiguousarray(bgr[:, :, ::-1]), bands["nir"], bands["red"], depth)

    def gt_labels(self, i: int) -> tuple[NDArray[np.uint16], NDArray[np.uint8]]:
        """Frame *i*'s ``(instances, classes)`` (simulated scenes only)."""
        fr = self._frame(i)
        if not self.simulated or not (self.path / "gt" / "instances").is_dir():
            raise InputError(self.path / "gt", "ground-truth labels (a simulated scene)", "none")
        size = self.camera.intrinsics.size
        inst = _image(self.path / "gt" / "instances" / f"{fr.stem}.png", "a uint16 instance image", np.uint16, 1,
                      size)
        cls = _image(self.path / "gt" / "classes" / f"{fr.stem}.png", "a uint8 class image", np.uint8, 1, size)
        if int(cls.max(initial=0)) > WEED_CODE:
            raise InputError(self.path / "gt" / "classes" / f"{fr.stem}.png", "codes 0..5", f"{int(cls.max())}")
        return inst, cls


# ----------------------------------------------------------------------------------------------- reading
def _image(path: Path, what: str, dtype: type, channels: int, size: tuple[int, int]) -> NDArray[Any]:
    return read_raster(path, what, dtype, channels, size, "the camera's (calib.yaml)")


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _pose(src: Path, v: Any, what: str) -> Pose2D:
    if isinstance(v, Mapping):
        v = [v.get("x_m"), v.get("y_m"), v.get("yaw_rad")]
    if not (isinstance(v, list) and len(v) == 3 and all(_finite(c) for c in v)):
        raise InputError(src, f"{what}: [x_m, y_m, yaw_rad] finite numbers", repr(v)[:60])
    return Pose2D(float(v[0]), float(v[1]), float(v[2]))


def _transform(src: Path, m: Any, key: str) -> Transform3D:
    try:
        a = np.array(m, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(src, f"'{key}': a 4x4 matrix of numbers", repr(m)[:60]) from None
    if a.shape != (4, 4) or not np.isfinite(a).all() or not np.allclose(a[3], [0, 0, 0, 1]):
        raise InputError(src, f"'{key}': a finite 4x4 homogeneous matrix", repr(m)[:60])
    try:
        return Transform3D.from_matrix(a)
    except InputError as exc:
        raise InputError(src, f"'{key}': {exc.expected}", exc.got) from None


def _frames(src: Path, v: Any) -> list[StripsFrame]:
    if not isinstance(v, list) or len(v) > MAX_FRAMES:
        raise InputError(src, f"'frames': a list of at most {MAX_FRAMES} frames", type(v).__name__)
    out: list[StripsFrame] = []
    for i, row in enumerate(v):
        ok = isinstance(row, Mapping) and row.get("index") == i and isinstance(row.get("stem"), str) \
            and _STEM.match(row["stem"]) is not None and _finite(row.get("t_s"))
        if not ok:
            raise InputError(src, f"frame {i}: index {i}, stem (letters, digits, _.-), finite t_s", repr(row)[:80])
        if out and row["t_s"] < out[-1].t_s:
            raise InputError(src, f"frame {i}: t_s not before frame {i - 1}'s", repr(row["t_s"]))
        out.append(StripsFrame(i, row["stem"], float(row["t_s"]), _pose(src, row.get("T_field_robot"),
                                                                          f"frame {i} T_field_robot")))
    if len({f.stem for f in out}) != len(out):
        raise InputError(src, "unique frame stems", "repeated stems")
    return out


def _dir(folder: Path, src: Path, v: Any, key: str) -> str | None:
    if v is None:
        return None
    if not isinstance(v, str) or not _STEM.match(v) or v in (".", ".."):
        raise InputError(src, f"'{key}': a folder name inside the scene, or null", repr(v)[:60])
    if not (folder / v).is_dir():
        raise InputError(folder / v, f"the '{key}' folder named in scene.json", "no such folder")
    return v


def _plants(path: Path) -> tuple[GroundTruthStripPlant, ...]:
    doc = read_json(path, "a JSON list of plants")
    if not isinstance(doc, list):
        raise InputError(path, "a JSON list of plants", type(doc).__name__)
    out: list[GroundTruthStripPlant] = []
    for i, row in enumerate(doc):
        try:
            if not isinstance(row, Mapping):
                raise TypeError
            pid, cls, sp, xy = row["id"], row["class"], row["species"], row["centre_xy_field_m"]
            nums = [row[k] for k in ("radius_m", "height_m", "ndvi")]
            ok = (isinstance(pid, int) and not isinstance(pid, bool) and 0 < pid < 65536 and cls in CLASS_NAMES
                  and sp in SPECIES and isinstance(xy, list) and len(xy) == 2 and all(_finite(c) for c in xy)
                  and all(_finite(c) for c in nums) and nums[0] >= 0 and nums[1] >= 0 and -1 <= nums[2] <= 1
                  and isinstance(row["needs_fertilizer"], bool) and isinstance(row["strip"], int)
                  and isinstance(row["row"], int))
            if not ok:
                raise ValueError
        except (KeyError, TypeError, ValueError):
            raise InputError(path, f"plant {i}: id (1-65535), class in CLASS_NAMES, species, centre_xy_field_m "
                                   "[x, y], radius_m, height_m, ndvi, needs_fertilizer, strip, row",
                             repr(row)[:80]) from None
        out.append(GroundTruthStripPlant(pid, cls, sp, (float(xy[0]), float(xy[1])), float(nums[0]),
                                         float(nums[1]), float(nums[2]), row["needs_fertilizer"], row["strip"],
                                         row["row"]))
    if len({p.id for p in out}) != len(out):
        raise InputError(path, "unique plant ids", "repeated ids")
    return tuple(out)


def read_strips_scene(path: str | Path) -> StripsScene:
    """Read a scene folder (or its ``scene.json``); images are read and checked frame by frame by ``load``.

    Raises:
        InputError: One line naming the file: no scene.json, another format or version, bad frames, a bad
            calib.yaml or T_robot_arm, a missing band folder, a bad ms_map or ground truth.
    """
    folder, src, doc, seed = read_scene_header(path, FORMAT, VERSION)
    simulated = doc.get("simulated", False)
    if not isinstance(simulated, bool):
        raise InputError(src, "'simulated': true or false", repr(simulated)[:40])
    scale = doc.get("depth_scale_m", 0.001)
    if not (_finite(scale) and 0 < scale <= 1):
        raise InputError(src, "'depth_scale_m': a unit in (0, 1] metres", repr(scale)[:40])
    lux = doc.get("illuminance_lux")
    if lux is not None and not (_finite(lux) and lux > 0):
        raise InputError(src, "'illuminance_lux': a positive number or null", repr(lux)[:40])
    bands_doc = doc.get("bands") or {}
    if not isinstance(bands_doc, Mapping):
        raise InputError(src, "'bands': an object {\"nir\": folder, \"red\": folder}", type(bands_doc).__name__)
    bands = {b: _dir(folder, src, bands_doc.get(b), f"bands.{b}") for b in ("nir", "red")}
    depth_dir = _dir(folder, src, doc["depth"], "depth") if "depth" in doc else (
        "depth" if (folder / "depth").is_dir() else None)
    camera = load_camera(folder / "calib.yaml")
    T_robot_arm = _transform(src, doc.get("T_robot_arm"), "T_robot_arm")
    frames = _frames(src, doc.get("frames"))
    ms_dir = _dir(folder, src, doc.get("ms_map"), "ms_map")
    ms_map = read_ms_map(folder / ms_dir) if ms_dir is not None else None
    plants: tuple[GroundTruthStripPlant, ...] = ()
    T_field_map = None
    if simulated and (folder / "gt").is_dir():
        plants = _plants(folder / "gt" / "plants.json")
        if (folder / "gt" / "T_field_map.json").is_file():
            T_field_map = _pose(folder / "gt" / "T_field_map.json",
                                read_json(folder / "gt" / "T_field_map.json", "a JSON pose"), "the map's pose")
    meta = {k: v for k, v in doc.items() if k not in ("frames",)}
    return StripsScene(folder, seed, simulated, camera, T_robot_arm, frames, float(scale), bands, depth_dir,
                       ms_map, plants, T_field_map, None if lux is None else float(lux), meta)


# ----------------------------------------------------------------------------------------------- writing
def _png(path: Path, img: NDArray[Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise InputError(path, "an image OpenCV can encode as PNG", f"{img.dtype} {img.shape}")
    path.write_bytes(buf.tobytes())


def reflectance_png(refl: NDArray[Any]) -> NDArray[np.uint16]:
    """Reflectance (float) → uint16 x 10000 (NaN → 0)."""
    r = np.nan_to_num(np.asarray(refl, dtype=np.float64) * REFLECTANCE_SCALE, nan=0.0)
    return np.clip(np.rint(r), 0, 65535).astype(np.uint16)


def write_strips_frame(
    folder: str | Path, stem: str, images: FrameImages, *, depth_scale_m: float = 0.001,
    instances: NDArray[np.uint16] | None = None, classes: NDArray[np.uint8] | None = None,
) -> None:
    """Write one frame's images (and labels, for a simulated scene) into a scene folder."""
    f = Path(folder)
    _png(f / "rgb" / f"{stem}.png", np.ascontiguousarray(images.rgb[:, :, ::-1]))
    for band, img in (("nir", images.nir), ("red", images.red)):
        if img is not None:
            _png(f / band / f"{stem}.png", reflectance_png(img))
    if images.depth_m is not None:
        d = np.nan_to_num(images.depth_m.astype(np.float64) / depth_scale_m, nan=0.0)
        _png(f / "depth" / f"{stem}.png", np.where((d > 0.5) & (d < 65535.5), np.rint(d), 0).astype(np.uint16))
    if instances is not None and classes is not None:
        _png(f / "gt" / "instances" / f"{stem}.png", np.asarray(instances, dtype=np.uint16))
        _png(f / "gt" / "classes" / f"{stem}.png", np.asarray(classes, dtype=np.uint8))


def _matrix_json(T: Transform3D) -> list[list[float]]:
    return [[round(float(v), 9) for v in row] for row in T.matrix()]


def write_strips_scene(
    folder: str | Path, *, camera: Camera, T_robot_arm: Transform3D, frames: Sequence[StripsFrame],
    seed: int | None = None, bands: bool = True, depth: bool = True, depth_scale_m: float = 0.001,
    ms_map: GeoRaster | None = None, gt_plants: Sequence[GroundTruthStripPlant] | None = None,
    gt_T_field_map: Pose2D | None = None, illuminance_lux: float | None = None,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``scene.json``, ``calib.yaml``, ``ms_map/`` and ``gt/`` (frames' images: :func:`write_strips_frame`).

    With *gt_plants* the scene is simulated (``gt/plants.json``, ``gt/T_field_map.json``). *extra* adds keys
    (the simulator's strips, light and look) to ``scene.json``.
    """
    f = Path(folder)
    if f.exists() and not f.is_dir():
        raise InputError(f, "a folder to write the scene to", "a file")
    f.mkdir(parents=True, exist_ok=True)
    save_opencv_yaml(camera, f / "calib.yaml")
    if ms_map is not None:
        write_ms_map(f / "ms_map", ms_map)
    simulated = gt_plants is not None
    if simulated:
        rows = ",\n ".join(json.dumps(p.to_json()) for p in gt_plants or ())
        write_text_atomic(f / "gt" / "plants.json", f"[{rows}]\n" if rows else "[]\n", "the ground truth")
        if gt_T_field_map is not None:
            pose = dict(zip(("x_m", "y_m", "yaw_rad"), (round(v, 9) for v in gt_T_field_map.as_tuple()), strict=True))
            write_text_atomic(f / "gt" / "T_field_map.json", json.dumps(pose) + "\n", "the map's pose")
    doc: dict[str, Any] = {
        "format": FORMAT, "version": VERSION, "seed": seed, "simulated": simulated,
        "frames": [fr.to_json() for fr in frames], "T_robot_arm": _matrix_json(T_robot_arm),
        "depth_scale_m": depth_scale_m, "bands": {"nir": "nir", "red": "red"} if bands else {"nir": None, "red": None},
        "depth": "depth" if depth else None, "ms_map": "ms_map" if ms_map is not None else None,
        "illuminance_lux": None if illuminance_lux is None else round(float(illuminance_lux), 3),
        **(dict(extra) if extra else {}),
    }
    for d in ("rgb", *(("nir", "red") if bands else ()), *(("depth",) if depth else ())):
        (f / d).mkdir(exist_ok=True)
    write_text_atomic(f / "scene.json", json.dumps(doc, indent=1) + "\n", "the scene")
    return f


__all__ = [
    "CLASS_NAMES", "FORMAT", "REFLECTANCE_SCALE", "SMALL_DIAMETER_M", "SOIL_CODE", "SPECIES", "VERSION", "WEED_CODE",
    "FrameImages", "GroundTruthStripPlant", "StripsFrame", "StripsScene", "class_code", "plant_class",
    "read_strips_scene", "reflectance_png", "write_strips_frame", "write_strips_scene",
]
