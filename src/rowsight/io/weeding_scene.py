"""Weeding scene folders (format ``rowsight-weeding-scene``, version 1): reader, writer, ground truth, grasp rule.

A scene is what the weeding gantry sees at one stop: the top camera's colour and aligned depth, the wrist
camera's intrinsics and mounting, and — for simulated scenes — the ground truth and the world the simulated
wrist camera re-renders::

    SCENE/scene.json        format, version, seed, crop, patch_m, illuminance_lux, top_camera, wrist_camera,
                            simulated, world
    SCENE/top/rgb.png       colour (written by OpenCV: BGR on disk; RGBDImage holds RGB)
    SCENE/top/depth.png     uint16 depth in units of depth_scale_m (0.001: millimetres), 0 = no depth
    SCENE/gt/plants.json    one object per plant (see GroundTruthPlant)
    SCENE/gt/instances.png  uint16 top-camera instance ids (0 = soil), same size as rgb.png: the pixels that show a
                            plant's green tissue (what colour segmentation should find); its non-green parts (the
                            pale sheaths of grass blades, purslane's reddish stems) are 0, so such a plant shows as
                            several pieces, counted in plants.json "fragments"
    SCENE/gt/classes.png    uint8 0 = soil, 1 = weed, 2 = crop (the classes of instances.png)
    SCENE/world.npz         the simulated world (rowsight.sim.weeding.world)

A real scene is the same folder without ``gt/`` and ``world`` (``"simulated": false``). Frames: ``gantry``
(origin at the workspace corner on the nominal soil plane, x and y along the gantry axes, z up, metres; the
"robot" frame of :class:`~rowsight.core.camera.Camera`) and ``tool`` (axes parallel to the gantry's, origin at
the gripper tip): the wrist camera's pose for a tool tip at ``xyz`` is ``T_gantry_tool(xyz) @ T_tool_camera``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.camera import Camera, CameraIntrinsics
from rowsight.core.errors import InputError
from rowsight.core.files import write_text_atomic
from rowsight.core.rgbd import RGBDImage
from rowsight.core.transforms import Transform3D
from rowsight.io.images import read_raster
from rowsight.io.jsonfiles import read_json, read_scene_header

FORMAT = "rowsight-weeding-scene"
VERSION = 1
#: Classes in ``gt/classes.png``.
SOIL_CLASS, WEED_CLASS, CROP_CLASS = 0, 1, 2
#: The grasp rule's lowest grasp above the soil: the jaws close on stems and leaf bases from here up, metres.
GRASP_MIN_ABOVE_SOIL_M = 0.010
#: Fraction of a plant's radius added to the jaw reach (a plant is caught by its leaves, not only its stem).
GRASP_RADIUS_FRACTION = 0.25
#: ``GraspOutcome.reason`` values.
PULLED, NOTHING_IN_REACH = "pulled", "no plant in reach"
BELOW_LEAVES, ABOVE_PLANT = "below the leaves", "above the plant"


@dataclass(frozen=True)
class GroundTruthPlant:
    """One plant of a simulated scene (a row of ``gt/plants.json``).

    Attributes:
        id: Instance id (> 0; the value in ``gt/instances.png`` and in the world raster; stable for the scene).
        plant_class: ``"crop"`` or ``"weed"`` (the ``"class"`` key on disk).
        kind: ``"lettuce"`` (or another crop), ``"broadleaf"``, ``"grass"``, ``"purslane"``, ``"seedling"``.
        stem_xy_m: Where the stem leaves the soil, gantry ``(x, y)`` metres.
        radius_m: Largest leaf distance from the stem, metres.
        height_m: Highest point above the soil at the stem, metres.
        soil_z_m: Soil height at the stem in the gantry frame (nominal soil is 0), metres.
        fragments: Separate pieces (8-connected) the plant shows in ``gt/instances.png``; 0 when hidden.
        pixels: Its pixels in ``gt/instances.png``.
    """

    id: int
    plant_class: Literal["crop", "weed"]
    kind: str
    stem_xy_m: tuple[float, float]
    radius_m: float
    height_m: float
    soil_z_m: float
    fragments: int = 0
    pixels: int = 0

    @property
    def is_crop(self) -> bool:
        return self.plant_class == "crop"

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "class": self.plant_class, "kind": self.kind,
                "stem_xy_m": [round(float(v), 6) for v in self.stem_xy_m], "radius_m": round(self.radius_m, 6),
                "height_m": round(self.height_m, 6), "soil_z_m": round(self.soil_z_m, 6),
                "fragments": int(self.fragments), "pixels": int(self.pixels)}


@dataclass(frozen=True)
class GraspOutcome:
    """What closing the gripper at one point does: the plant caught (or ``None``), whether it came out, and why."""

    plant_id: int | None
    pulled: bool
    reason: str


def plant_at_grasp(
    plants: Sequence[GroundTruthPlant], xyz_m: ArrayLike, jaw_reach_m: float = 0.02,
    radius_fraction: float = GRASP_RADIUS_FRACTION,
) -> GraspOutcome:
    """The grasp rule shared by the simulator and evaluation.

    The gripper closing at gantry ``(x, y, z)`` catches the plant whose stem is nearest to ``(x, y)`` among
    those with ``|stem - (x, y)| <= jaw_reach_m + radius_fraction · radius_m``. It pulls it out when
    ``soil_z_m + 10 mm <= z <= soil_z_m + height_m``; lower, the jaws are in the soil below the leaves' base
    (reason :data:`BELOW_LEAVES`), higher, they close over the plant (:data:`ABOVE_PLANT`); a plant lower than
    10 mm can never be pulled. Nothing in reach gives ``plant_id=None`` (:data:`NOTHING_IN_REACH`).

    Args:
        plants: The plants still in the soil.
        xyz_m: Grasp point, gantry metres.
        jaw_reach_m: How far from the stem the jaws still catch it; larger catches plants from further away.
        radius_fraction: Share of the plant's radius added to the reach; larger lets big plants be caught by
            their leaves.
    """
    p = np.asarray(xyz_m, dtype=np.float64).reshape(-1)
    if p.shape != (3,) or not np.isfinite(p).all():
        raise InputError(None, "a finite grasp point (x, y, z) in metres", f"{p.tolist()}")
    best: GroundTruthPlant | None = None
    best_d = math.inf
    for plant in plants:
        d = math.hypot(plant.stem_xy_m[0] - p[0], plant.stem_xy_m[1] - p[1])
        if d <= jaw_reach_m + radius_fraction * plant.radius_m and d < best_d:
            best, best_d = plant, d
    if best is None:
        return GraspOutcome(None, False, NOTHING_IN_REACH)
    if p[2] < best.soil_z_m + GRASP_MIN_ABOVE_SOIL_M:
        return GraspOutcome(best.id, False, BELOW_LEAVES)
    if p[2] > best.soil_z_m + best.height_m:
        return GraspOutcome(best.id, False, ABOVE_PLANT)
    return GraspOutcome(best.id, True, PULLED)


def T_gantry_tool(tool_xyz_m: ArrayLike) -> Transform3D:
    """The tool frame at a tip position (axes parallel to the gantry's): a pure translation."""
    return Transform3D(np.eye(3), np.asarray(tool_xyz_m, dtype=np.float64).reshape(3))


@dataclass(frozen=True, eq=False)
class WeedingScene:
    """A scene folder read by :func:`read_scene`.

    Attributes:
        path: The scene folder.
        seed: The simulator's seed (``None`` for a real scene).
        crop: The crop's kind (``"lettuce"``).
        illuminance_lux: Illuminance at capture (``None`` when unknown, as in most real scenes).
        top: Top camera colour + depth; ``top.camera`` maps to the gantry frame.
        wrist_intrinsics: The wrist camera's intrinsics.
        T_tool_camera: The wrist camera's pose in the tool frame.
        simulated: Whether a simulator wrote it.
        world_path: ``world.npz`` for the simulated wrist camera, else ``None``.
        ground_truth: The plants (simulated scenes), else ``None``.
        instances: ``(H, W)`` uint16 top-camera instance ids (0 = soil), or ``None``.
        classes: ``(H, W)`` uint8 0 soil / 1 weed / 2 crop, or ``None``.
        patch_m: Workspace size ``(x, y)``, metres.
    """

    path: Path
    seed: int | None
    crop: str
    illuminance_lux: float | None
    top: RGBDImage
    wrist_intrinsics: CameraIntrinsics
    T_tool_camera: Transform3D
    simulated: bool
    world_path: Path | None
    ground_truth: tuple[GroundTruthPlant, ...] | None
    instances: NDArray[np.uint16] | None
    classes: NDArray[np.uint8] | None
    patch_m: tuple[float, float] = (0.8, 0.8)

    def wrist_camera(self, tool_xyz_m: ArrayLike) -> Camera:
        """The wrist camera with the tool tip at *tool_xyz_m* (gantry metres)."""
        return Camera(self.wrist_intrinsics, T_gantry_tool(tool_xyz_m) @ self.T_tool_camera)


# ----------------------------------------------------------------------------------------------- reading
def _number(src: Path, doc: Mapping[str, Any], key: str, *, positive: bool = False, optional: bool = False) -> Any:
    v = doc.get(key)
    if v is None and optional:
        return None
    ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and (not positive or v > 0)
    if not ok:
        raise InputError(src, f"'{key}': a finite{' positive' if positive else ''} number", repr(v)[:60])
    return float(v)


def _mapping(src: Path, doc: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    v = doc.get(key)
    if not isinstance(v, Mapping):
        raise InputError(src, f"'{key}': an object", type(v).__name__)
    return v


def _transform(src: Path, doc: Mapping[str, Any], key: str) -> Transform3D:
    m = doc.get(key)
    try:
        a = np.array(m, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(src, f"'{key}': a 4x4 matrix of numbers", repr(m)[:60]) from None
    if a.shape != (4, 4) or not np.isfinite(a).all() or not np.allclose(a[3], [0, 0, 0, 1]):
        got = "NaN or inf" if a.shape == (4, 4) and not np.isfinite(a).all() else f"shape {a.shape}"
        got = f"last row {a[3].tolist()}" if a.shape == (4, 4) and np.isfinite(a).all() else got
        raise InputError(src, f"'{key}': a finite 4x4 homogeneous matrix (last row 0 0 0 1)", got)
    try:
        return Transform3D.from_matrix(a)
    except InputError as exc:
        raise InputError(src, f"'{key}': {exc.expected}", exc.got) from None


def _intrinsics(src: Path, cam: Mapping[str, Any], key: str) -> CameraIntrinsics:
    d = _mapping(src, cam, "intrinsics")
    try:
        return CameraIntrinsics(_number(src, d, "width_px", positive=True), _number(src, d, "height_px", positive=True),
                                _number(src, d, "fx_px"), _number(src, d, "fy_px"), _number(src, d, "cx_px"),
                                _number(src, d, "cy_px"), tuple(d.get("dist") or ()))
    except (InputError, TypeError, ValueError) as exc:
        detail = f"{exc.expected}, got {exc.got}" if isinstance(exc, InputError) else str(exc)
        raise InputError(src, f"'{key}.intrinsics' valid camera intrinsics", detail) from None


def _inside(folder: Path, src: Path, rel: Any, key: str) -> Path:
    if not isinstance(rel, str) or not rel or Path(rel).is_absolute() or ".." in Path(rel).parts:
        raise InputError(src, f"'{key}': a relative path inside the scene folder", repr(rel)[:60])
    return folder / rel


def _image(path: Path, what: str, dtype: type, channels: int, size: tuple[int, int] | None) -> NDArray[Any]:
    return read_raster(path, what, dtype, channels, size, "the top camera's (scene.json intrinsics)")


def _plants(path: Path) -> tuple[GroundTruthPlant, ...]:
    doc = read_json(path, "a JSON list of plants")
    if not isinstance(doc, list):
        raise InputError(path, "a JSON list of plants", type(doc).__name__)
    out: list[GroundTruthPlant] = []
    for i, row in enumerate(doc):
        if not isinstance(row, Mapping):
            raise InputError(path, f"plant {i}: an object", type(row).__name__)
        try:
            pid, cls, kind, xy = row["id"], row["class"], row["kind"], row["stem_xy_m"]
            ok = (isinstance(pid, int) and 0 < pid < 65536 and cls in ("crop", "weed") and isinstance(kind, str)
                  and isinstance(xy, list) and len(xy) == 2)
            if not ok:
                raise ValueError
            xy_t = (float(xy[0]), float(xy[1]))
            nums = [float(row[k]) for k in ("radius_m", "height_m", "soil_z_m")]
            frags, pixels = int(row.get("fragments", 0)), int(row.get("pixels", 0))
            if not all(math.isfinite(v) for v in (*xy_t, *nums)) or nums[0] < 0 or nums[1] < 0 or frags < 0:
                raise ValueError
        except (KeyError, TypeError, ValueError):
            raise InputError(path, f"plant {i}: id (1-65535), class crop|weed, kind, stem_xy_m [x, y], radius_m, "
                                   "height_m, soil_z_m (finite)", repr(row)[:80]) from None
        out.append(GroundTruthPlant(pid, cls, kind, xy_t, nums[0], nums[1], nums[2], frags, pixels))
    if len({p.id for p in out}) != len(out):
        raise InputError(path, "unique plant ids", "repeated ids")
    return tuple(out)


def _top(folder: Path, src: Path, doc: Mapping[str, Any]) -> RGBDImage:
    cam = _mapping(src, doc, "top_camera")
    intr = _intrinsics(src, cam, "top_camera")
    T = _transform(src, cam, "T_gantry_camera")
    try:
        camera = Camera(intr, T)
    except InputError as exc:
        raise InputError(src, f"'top_camera' {exc.expected}", exc.got) from None
    scale = _number(src, cam, "depth_scale_m", positive=True)
    rgb_path = _inside(folder, src, cam.get("rgb"), "top_camera.rgb")
    depth_path = _inside(folder, src, cam.get("depth"), "top_camera.depth")
    bgr = _image(rgb_path, "an 8-bit colour image", np.uint8, 3, intr.size)
    raw = _image(depth_path, "a 16-bit single-channel depth image", np.uint16, 1, intr.size)
    depth = raw.astype(np.float32) * np.float32(scale)
    depth[raw == 0] = np.nan
    return RGBDImage(np.ascontiguousarray(bgr[:, :, ::-1]), depth, camera, source=str(rgb_path))


def read_scene(path: str | Path) -> WeedingScene:
    """Read a scene folder (or its ``scene.json``).

    Raises:
        InputError: Any missing or malformed piece, one line naming the file: no scene.json, another format
            or version, a bad camera or 4x4 matrix, images of the wrong type or size, bad ground truth.
    """
    folder, src, doc, seed = read_scene_header(path, FORMAT, VERSION)
    crop = doc.get("crop")
    if not isinstance(crop, str) or not crop:
        raise InputError(src, "'crop': the crop's name", repr(crop)[:40])
    patch = doc.get("patch_m", [0.8, 0.8])
    if not (isinstance(patch, list) and len(patch) == 2 and all(isinstance(v, int | float) and 0 < v < 100
                                                                 for v in patch)):
        raise InputError(src, "'patch_m': [x, y] in metres", repr(patch)[:40])
    lux = _number(src, doc, "illuminance_lux", positive=True, optional=True)
    top = _top(folder, src, doc)
    wrist = _mapping(src, doc, "wrist_camera")
    wrist_intr = _intrinsics(src, wrist, "wrist_camera")
    T_tool_camera = _transform(src, wrist, "T_tool_camera")
    simulated = doc.get("simulated", False)
    if not isinstance(simulated, bool):
        raise InputError(src, "'simulated': true or false", repr(simulated)[:40])
    world_path = None
    if doc.get("world") is not None:
        world_path = _inside(folder, src, doc["world"], "world")
        if not world_path.is_file():
            raise InputError(world_path, "the simulated world (world.npz)", "no such file")
    gt = instances = classes = None
    if (folder / "gt" / "plants.json").is_file():
        gt = _plants(folder / "gt" / "plants.json")
        size = top.size
        instances = _image(folder / "gt" / "instances.png", "a uint16 instance image", np.uint16, 1, size)
        classes = _image(folder / "gt" / "classes.png", "a uint8 class image", np.uint8, 1, size)
        unknown = set(np.unique(instances).tolist()) - {0} - {q.id for q in gt}
        if unknown:
            raise InputError(folder / "gt" / "instances.png", "ids listed in gt/plants.json",
                             f"unknown id {min(unknown)}")
        for a in (instances, classes):
            a.setflags(write=False)
    return WeedingScene(folder, seed, crop, lux, top, wrist_intr, T_tool_camera, simulated, world_path, gt,
                        instances, classes, (float(patch[0]), float(patch[1])))


# ----------------------------------------------------------------------------------------------- writing
def intrinsics_json(k: CameraIntrinsics) -> dict[str, Any]:
    return {"width_px": k.width_px, "height_px": k.height_px, "fx_px": k.fx_px, "fy_px": k.fy_px,
            "cx_px": k.cx_px, "cy_px": k.cy_px, "dist": list(k.dist)}


def _matrix_json(T: Transform3D) -> list[list[float]]:
    return [[round(float(v), 9) for v in row] for row in T.matrix()]


def _png(path: Path, img: NDArray[Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise InputError(path, "an image OpenCV can encode as PNG", f"{img.dtype} {img.shape}")
    path.write_bytes(buf.tobytes())


def write_scene(
    path: str | Path,
    *,
    top: RGBDImage,
    wrist_intrinsics: CameraIntrinsics,
    T_tool_camera: Transform3D,
    crop: str = "lettuce",
    seed: int | None = None,
    illuminance_lux: float | None = None,
    ground_truth: Sequence[GroundTruthPlant] | None = None,
    instances: NDArray[np.uint16] | None = None,
    classes: NDArray[np.uint8] | None = None,
    world_file: str | None = None,
    patch_m: tuple[float, float] = (0.8, 0.8),
    depth_scale_m: float = 0.001,
) -> Path:
    """Write a scene folder; the same inputs give byte-identical files.

    Args:
        path: The scene folder (created).
        top: Top camera image; its depth is rounded to *depth_scale_m* (NaN and out-of-range → 0).
        wrist_intrinsics: The wrist camera's intrinsics.
        T_tool_camera: The wrist camera's pose in the tool frame.
        crop: The crop's kind.
        seed: Simulator seed (``None`` for a real scene).
        illuminance_lux: Illuminance, if known.
        ground_truth: Plants; with *instances* and *classes* writes ``gt/``.
        instances: ``(H, W)`` uint16 instance ids (the top image's size).
        classes: ``(H, W)`` uint8 classes.
        world_file: Name of the world file already written in the folder (simulated scenes), else ``None``.
        patch_m: Workspace size, metres.
        depth_scale_m: Depth unit of ``top/depth.png`` (smaller: finer steps, shorter range up to 65535 units).

    Returns:
        The folder.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise InputError(folder, "a folder to write the scene to", "a file")
    folder.mkdir(parents=True, exist_ok=True)
    _png(folder / "top" / "rgb.png", top.bgr)
    d = np.nan_to_num(top.depth_m.astype(np.float64) / depth_scale_m, nan=0.0)
    d = np.where((d > 0.5) & (d < 65535.5), np.rint(d), 0).astype(np.uint16)
    _png(folder / "top" / "depth.png", d)
    simulated = world_file is not None or ground_truth is not None
    if ground_truth is not None:
        size = top.rgb.shape[:2]
        if instances is None or classes is None or instances.shape != size or classes.shape != size:
            raise InputError(folder, "instance and class images of the top image's size with the ground truth")
        _png(folder / "gt" / "instances.png", np.asarray(instances, dtype=np.uint16))
        _png(folder / "gt" / "classes.png", np.asarray(classes, dtype=np.uint8))
        rows = ",\n ".join(json.dumps(p.to_json()) for p in ground_truth)
        write_text_atomic(folder / "gt" / "plants.json", f"[{rows}]\n" if rows else "[]\n", "the ground truth")
    doc = {
        "format": FORMAT, "version": VERSION, "seed": seed, "crop": crop,
        "patch_m": [float(patch_m[0]), float(patch_m[1])],
        "illuminance_lux": None if illuminance_lux is None else round(float(illuminance_lux), 3),
        "top_camera": {"intrinsics": intrinsics_json(top.camera.intrinsics),
                       "T_gantry_camera": _matrix_json(top.camera.T_robot_camera),
                       "rgb": "top/rgb.png", "depth": "top/depth.png", "depth_scale_m": depth_scale_m},
        "wrist_camera": {"intrinsics": intrinsics_json(wrist_intrinsics), "T_tool_camera": _matrix_json(T_tool_camera)},
        "simulated": simulated, "world": world_file,
    }
    write_text_atomic(folder / "scene.json", json.dumps(doc, indent=1) + "\n", "the scene")
    return folder


__all__ = [
    "ABOVE_PLANT",
    "BELOW_LEAVES",
    "CROP_CLASS",
    "FORMAT",
    "GRASP_MIN_ABOVE_SOIL_M",
    "GRASP_RADIUS_FRACTION",
    "NOTHING_IN_REACH",
    "PULLED",
    "SOIL_CLASS",
    "VERSION",
    "WEED_CLASS",
    "GraspOutcome",
    "GroundTruthPlant",
    "T_gantry_tool",
    "WeedingScene",
    "intrinsics_json",
    "plant_at_grasp",
    "read_scene",
    "write_scene",
]
