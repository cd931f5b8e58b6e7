"""PlantCharacterizer on rendered rosettes seen by the tilted rig camera (known geometry, depth, bands)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from rowsight.core.camera import R_ROBOT_CAMERA_NADIR, Camera, CameraIntrinsics
from rowsight.core.errors import InputError
from rowsight.core.transforms import Transform3D
from rowsight.detect.characterize import CLASS_NAMES, SMALL_DIAMETER_M, CharacterizerConfig, PlantCharacterizer

SOIL_RGB = (128, 92, 62)
GREEN_RGB = (78, 142, 66)
RED_RGB = (118, 58, 112)


def tilted_camera(w: int = 1280, h: int = 960, f: float = 1100.0, tilt_deg: float = 30.0) -> Camera:
    """The rig: 1.40 m high at robot x = −0.45 m, optical axis *tilt_deg* from the vertical, pitched forward."""
    t = math.radians(tilt_deg)
    Ry = np.array([[math.cos(t), 0, -math.sin(t)], [0, 1, 0], [math.sin(t), 0, math.cos(t)]])
    return Camera(CameraIntrinsics(w, h, f, f, (w - 1) / 2, (h - 1) / 2),
                  Transform3D(Ry @ R_ROBOT_CAMERA_NADIR, np.array([-0.45, 0.0, 1.40])))


@dataclass(frozen=True)
class Rosette:
    """A plant: leaves from the centre out to their tips (the longest reaches ``radius_m``), a head on top."""

    x_m: float
    y_m: float
    radius_m: float
    red: bool = False
    height_m: float | None = None
    leaves: int = 9
    phase: float = 0.0
    tip_height_m: float | None = None

    def polygons(self) -> list[np.ndarray]:
        """3-D planar polygons ``(K, 3)`` in the robot frame: leaves, then the head."""
        R = self.radius_m
        hgt = 0.5 * R if self.height_m is None else self.height_m
        rng = np.random.default_rng(int(1e4 * (self.x_m + 3 * self.y_m + R)) % 2**31)
        polys = []
        for k in range(self.leaves):
            a = self.phase + 2 * math.pi * k / self.leaves
            reach = R if k == 0 else R * rng.uniform(0.85, 1.0)
            u = np.array([math.cos(a), math.sin(a)])
            v = np.array([-u[1], u[0]])
            s = np.linspace(0, 1, 16)
            half = 0.42 * reach * np.sin(np.pi * s) ** 0.8 * 0.6
            r = 0.15 * R + s * (reach - 0.15 * R)
            tip = 0.12 * hgt if self.tip_height_m is None else self.tip_height_m
            z = (0.67 * hgt - tip) * (1 - s) + tip  # leaves slope down to their tips (0.12·height by default)
            left = np.column_stack([r[:, None] * u + half[:, None] * v, z])
            right = np.column_stack([r[:, None] * u - half[:, None] * v, z])
            poly = np.vstack([left, right[::-1]])
            polys.append(poly + np.array([self.x_m, self.y_m, 0.0]))
        th = np.linspace(0, 2 * math.pi, 40, endpoint=False)
        head = np.column_stack([0.3 * R * np.cos(th), 0.3 * R * np.sin(th), np.full(40, hgt)])
        polys.append(head + np.array([self.x_m, self.y_m, 0.0]))
        return polys


def render(camera: Camera, plants: list[Rosette], seed: int = 0, leaf_noise: float = 6.0
           ) -> dict[str, np.ndarray]:
    """Painter's-algorithm rendering: ``rgb``, ``depth_m`` (exact per-pixel plane depth), ``nir``, ``red``, ids."""
    w, h = camera.intrinsics.size
    rng = np.random.default_rng(seed)
    ids = np.zeros((h, w), np.uint16)
    T = camera.T_camera_robot
    items = []
    for pi, p in enumerate(plants):
        for poly in p.polygons():
            pc = T.apply(poly)
            items.append((float(np.linalg.norm(pc.mean(axis=0))), pi, pc))
    items.sort(key=lambda it: -it[0])
    planes = [np.r_[T.R[:, 2], T.R[:, 2] @ T.t_m]]  # soil z = 0 in the camera frame: n·p = d
    owner = [0]
    for k, (_, pi, pc) in enumerate(items, start=1):
        n = np.cross(pc[1] - pc[0], pc[len(pc) // 2] - pc[0])
        n = n / np.linalg.norm(n)
        planes.append(np.r_[n, n @ pc[0]])
        owner.append(pi + 1)
        uv = camera.intrinsics.K @ (pc / pc[:, 2:3]).T
        cv2.fillPoly(ids, [np.round(uv[:2].T).astype(np.int32)], k)
    P = np.array(planes)
    xn = camera.intrinsics.pixel_rays
    rays = np.column_stack([xn, np.ones(len(xn))])
    pl = P[ids.reshape(-1)]
    depth = (pl[:, 3] / np.einsum("ij,ij->i", pl[:, :3], rays)).reshape(h, w).astype(np.float32)
    plant = np.array(owner)[ids]
    red_plant = np.array([False] + [p.red for p in plants])[plant]
    rgb = np.empty((h, w, 3), np.float32)
    rgb[:] = SOIL_RGB
    rgb[plant > 0] = GREEN_RGB
    rgb[red_plant] = RED_RGB
    rgb += rng.normal(0, leaf_noise, (h, w, 1))
    shade = cv2.resize(rng.uniform(0.85, 1.15, (12, 16)).astype(np.float32), (w, h))
    rgb = np.clip(rgb * shade[..., None], 0, 255).astype(np.uint8)
    nir = np.where(plant > 0, 0.45, 0.28).astype(np.float32) + rng.normal(0, 0.01, (h, w)).astype(np.float32)
    red = np.where(plant > 0, 0.05, 0.20).astype(np.float32)
    return {"rgb": rgb, "depth_m": depth, "nir": nir, "red": red, "plant": plant}


ROW = [Rosette(0.30, -0.25, 0.17), Rosette(0.30, 0.22, 0.16, red=True), Rosette(0.75, -0.20, 0.09),
       Rosette(0.72, 0.25, 0.10, red=True, phase=0.3)]


@pytest.fixture(scope="module")
def camera() -> Camera:
    return tilted_camera()


@pytest.fixture(scope="module")
def row_scene(camera: Camera) -> dict[str, np.ndarray]:
    return render(camera, ROW, seed=1)


def _match(plants, truth: list[Rosette]) -> list[int]:
    xy = plants.xyz_m[:, :2]
    return [int(np.argmin(np.linalg.norm(xy - [t.x_m, t.y_m], axis=1))) for t in truth]


def _truth_class(t: Rosette) -> str:
    small = 2 * t.radius_m < SMALL_DIAMETER_M
    return ("small_" if small else "") + ("red_cabbage" if t.red else "cabbage")


@pytest.mark.parametrize(("bands", "depth", "tol_r", "tol_c"), [
    (True, True, 0.006, 0.006),     # NDVI mask, metric depth
    (False, True, 0.006, 0.006),    # chroma mask, metric depth
    (True, False, 0.02, 0.02),      # no depth: the leaf-tip height assumption
    (False, False, 0.02, 0.02),
])
def test_classes_centres_radii(camera: Camera, row_scene: dict, bands: bool, depth: bool, tol_r: float,
                               tol_c: float) -> None:
    img = row_scene
    res = PlantCharacterizer().characterize_full(
        img["rgb"], camera, nir=img["nir"] if bands else None, red=img["red"] if bands else None,
        depth_m=img["depth_m"] if depth else None)
    plants = res.plants
    assert res.source == ("ndvi" if bands else "chroma")
    assert plants.frame == "robot" and plants.class_names == CLASS_NAMES
    assert len(plants) == len(ROW)
    for t, j in zip(ROW, _match(plants, ROW), strict=True):
        assert CLASS_NAMES[plants.class_ids[j]] == _truth_class(t)
        assert plants.data["radius_m"][j] == pytest.approx(t.radius_m, abs=tol_r)
        assert np.hypot(*(plants.xyz_m[j, :2] - [t.x_m, t.y_m])) < tol_c
        assert 0 < plants.data["radius_sd_m"][j] < 0.05 and 0 < plants.data["centre_sd_m"][j] < 0.05
        assert bool(plants.data["depth_used"][j]) == depth
    ndvi = plants.data["ndvi_mean"]
    assert (np.all(np.abs(ndvi - 0.8) < 0.05) if bands else np.all(np.isnan(ndvi)))


def test_no_depth_uncertainty_carries_the_assumption(camera: Camera, row_scene: dict) -> None:
    img = row_scene
    with_d = PlantCharacterizer().characterize(img["rgb"], camera, depth_m=img["depth_m"])
    without = PlantCharacterizer().characterize(img["rgb"], camera)
    j = _match(without, [Rosette(x, y, 0.1) for x, y in with_d.xyz_m[:, :2]])  # the two may number plants apart
    assert np.all(without.data["radius_sd_m"][j] > with_d.data["radius_sd_m"])
    assert np.all(np.isnan(without.height_m)) and np.all(np.isfinite(with_d.height_m))


@pytest.mark.parametrize(("scale", "floor_m"), [(1.0, 0.0), (2.0, 0.0), (1.0, 0.01)])
def test_radius_sd_calibration(camera: Camera, row_scene: dict, scale: float, floor_m: float) -> None:
    img = row_scene
    raw = PlantCharacterizer(CharacterizerConfig(radius_sd_scale=1.0, radius_sd_floor_m=0.0)).characterize(
        img["rgb"], camera, depth_m=img["depth_m"])
    cal = PlantCharacterizer(CharacterizerConfig(radius_sd_scale=scale, radius_sd_floor_m=floor_m)).characterize(
        img["rgb"], camera, depth_m=img["depth_m"])
    np.testing.assert_allclose(cal.data["radius_sd_m"], scale * np.hypot(raw.data["radius_sd_m"], floor_m))
    np.testing.assert_allclose(cal.data["radius_m"], raw.data["radius_m"])


def test_naive_ground_projection_would_inflate(camera: Camera) -> None:
    """Leaf tips 0.3·R above the soil: projecting the outline on the soil (ratio 0) inflates R; the stated ratio
    (0.3) removes the bias, and its uncertainty stays in radius_sd_m."""
    truth = [Rosette(0.45, 0.0, 0.18, tip_height_m=0.3 * 0.18, height_m=0.12)]
    img = render(camera, truth, seed=5)
    naive = PlantCharacterizer(CharacterizerConfig(edge_height_ratio=0.0)).characterize(img["rgb"], camera)
    stated = PlantCharacterizer(CharacterizerConfig(edge_height_ratio=0.3)).characterize(img["rgb"], camera)
    err_naive = naive.data["radius_m"][0] - 0.18
    err_stated = stated.data["radius_m"][0] - 0.18
    assert err_naive > 0.006 and abs(err_stated) < 0.4 * err_naive
    far = np.hypot(*(naive.xyz_m[0, :2] - camera.T_robot_camera.t_m[:2]))
    assert far > np.hypot(*(stated.xyz_m[0, :2] - camera.T_robot_camera.t_m[:2]))
    assert stated.data["radius_sd_m"][0] > 0.003


def test_touching_plants_are_split(camera: Camera) -> None:
    truth = [Rosette(0.40, 0.0, 0.16), Rosette(0.72, 0.0, 0.16, phase=0.2)]
    img = render(camera, truth, seed=2)
    plants = PlantCharacterizer().characterize(img["rgb"], camera, depth_m=img["depth_m"])
    assert len(plants) == 2
    for t, j in zip(truth, _match(plants, truth), strict=True):
        assert plants.data["radius_m"][j] == pytest.approx(t.radius_m, abs=0.015)


def test_weeds_and_border_plants_are_not_crops(camera: Camera) -> None:
    truth = [Rosette(0.40, 0.0, 0.15), Rosette(0.55, -0.30, 0.025, leaves=5), Rosette(0.40, 0.86, 0.15)]
    img = render(camera, truth, seed=3)
    res = PlantCharacterizer().characterize_full(img["rgb"], camera, depth_m=img["depth_m"])
    assert len(res.plants) == 1
    assert np.hypot(*(res.plants.xyz_m[0, :2] - [0.40, 0.0])) < 0.01
    reasons = " ".join(res.rejected.values())
    assert "border" in reasons and "weed" in reasons


def test_soil_only_view_is_empty(camera: Camera) -> None:
    img = render(camera, [], seed=4)
    for kw in ({}, {"nir": img["nir"], "red": img["red"]}):
        assert len(PlantCharacterizer().characterize(img["rgb"], camera, **kw)) == 0


@pytest.mark.parametrize(("kwargs", "what"), [
    ({"rgb": np.zeros((960, 1280), np.uint8)}, "RGB image"),
    ({"rgb": np.zeros((480, 640, 3), np.uint8)}, "camera's size"),
    ({"depth_m": np.zeros((10, 10), np.float32)}, "depth image"),
])
def test_bad_inputs_are_refused(camera: Camera, kwargs: dict, what: str) -> None:
    args = {"rgb": np.zeros((960, 1280, 3), np.uint8), **kwargs}
    rgb = args.pop("rgb")
    with pytest.raises(InputError, match=what):
        PlantCharacterizer().characterize(rgb, camera, **args)


def test_time_per_frame(camera: Camera, row_scene: dict) -> None:
    """Budget 50 ms per 1280x960 frame on one core (≈ 45 ms measured on a quiet core); the test only guards
    against order-of-magnitude regressions, the shared test machine's load varies 10x."""
    ch = PlantCharacterizer()
    img = row_scene
    cv2.setNumThreads(1)
    try:
        ch.characterize(img["rgb"], camera, depth_m=img["depth_m"], nir=img["nir"], red=img["red"])
        t0 = time.perf_counter()
        for _ in range(3):
            ch.characterize(img["rgb"], camera, depth_m=img["depth_m"], nir=img["nir"], red=img["red"])
        assert (time.perf_counter() - t0) / 3 < 1.0
    finally:
        cv2.setNumThreads(0)


def test_plant_behind_a_tall_one_is_measured_whole(camera: Camera) -> None:
    """A tall plant in front overlaps a smaller one behind it in the tilted view; split in the top view (depth),
    both are found with their own radii (the front plant's leaves are not given to the one behind)."""
    truth = [Rosette(0.40, 0.0, 0.20, height_m=0.22), Rosette(0.78, 0.02, 0.13, phase=0.4)]
    img = render(camera, truth, seed=6)
    plants = PlantCharacterizer().characterize(img["rgb"], camera, depth_m=img["depth_m"])
    assert len(plants) == 2
    for t, j in zip(truth, _match(plants, truth), strict=True):
        assert plants.data["radius_m"][j] == pytest.approx(t.radius_m, abs=0.01)


def test_plant_behind_a_tall_one_reports_its_occluded_share(camera: Camera) -> None:
    """The plant behind (farther from the camera) has part of its outline on the front plant's nearer leaves: it
    reports an occluded share and a wider radius 1-sigma; the front plant's outline is clear."""
    truth = [Rosette(0.40, 0.0, 0.20, height_m=0.22), Rosette(0.66, 0.02, 0.13, phase=0.4)]
    img = render(camera, truth, seed=6)
    plants = PlantCharacterizer().characterize(img["rgb"], camera, depth_m=img["depth_m"])
    front, back = _match(plants, truth)
    occ = plants.data["occluded_fraction"]
    assert occ[back] > 0.01 and occ[front] == 0.0
    clear = PlantCharacterizer(CharacterizerConfig(occ_sd=0.0)).characterize(img["rgb"], camera,
                                                                              depth_m=img["depth_m"])
    assert plants.data["radius_sd_m"][back] > clear.data["radius_sd_m"][_match(clear, truth)[1]]


@pytest.mark.parametrize("depth", [True, False])
def test_data_columns(camera: Camera, row_scene: dict, depth: bool) -> None:
    plants = PlantCharacterizer().characterize(row_scene["rgb"], camera,
                                               depth_m=row_scene["depth_m"] if depth else None)
    for col in ("radius_m", "radius_sd_m", "centre_sd_m", "ndvi_mean", "ndvi_p10", "species_confidence",
                "occluded_fraction", "label", "depth_used"):
        assert len(plants.data[col]) == len(plants)
    assert np.all((plants.data["occluded_fraction"] >= 0) & (plants.data["occluded_fraction"] <= 1))


@pytest.mark.parametrize("seed", range(3))
def test_colour_means_of_the_labelled_pixels_equal_those_of_the_whole_lab_planes(seed: int) -> None:
    """The per-plant a*/b* means converted only at the labelled pixels are those of the full Lab planes."""
    from rowsight.detect.characterize_labels import lab_means, label_means
    from rowsight.vision.chroma import lab_ab

    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    labels = (rng.integers(0, 4, (48, 64)) * (rng.random((48, 64)) < 0.5)).astype(np.uint16)
    labels[labels == 3] = 0  # label 3 of 3 is absent: NaN
    a, b = lab_ab(rgb)
    for got, want in zip(lab_means(labels, 3, rgb), label_means(labels, 3, a, b), strict=True):
        np.testing.assert_array_equal(got, want)
        assert math.isnan(got[2])
    empty = lab_means(np.zeros((48, 64), np.uint16), 2, rgb)
    assert all(np.isnan(v).all() and v.shape == (2,) for v in empty)
