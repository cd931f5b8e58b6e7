"""Rendering: the tilted camera's frame (painter's algorithm over leaf facets, per-pixel depth from each facet's
plane, soil by ray casting onto the ground) and the earlier survey's nadir NDVI map.

Every facet is drawn with ``cv2.fillConvexPoly`` into an index buffer far → near, so nearer leaves (of the same
plant or a neighbour) cover farther ones; a pixel's depth is its ray's intersection with the facet's plane
(clamped to the facet's depth range), which makes the depth image exact to the mesh. Shading is Lambertian
(sun and sky, with the canopy's self-occlusion darkening low leaves) plus a waxy highlight that moves with the
view; shadows on the soil are cast by every facet along the sun.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.georaster import GeoRaster
from rowsight.core.transforms import Pose2D, Transform3D
from rowsight.sim.strips.plants import NIR, RED, PlantMesh
from rowsight.sim.strips.soil import Light, Soil

_SHIFT = 4  # fillConvexPoly's sub-pixel bits


@dataclass(frozen=True, eq=False)
class Geometry:
    """Every facet of every plant, concatenated, with each plant's slice and bounding cylinder."""

    tris: NDArray[np.float64]
    normals: NDArray[np.float64]
    refl: NDArray[np.float32]
    shade: NDArray[np.float32]
    gloss: NDArray[np.float32]
    ndvi: NDArray[np.float32]
    instance: NDArray[np.uint16]
    code: NDArray[np.uint8]
    owner: NDArray[np.int32]
    offsets: NDArray[np.int64]
    centres: NDArray[np.float64]
    radii: NDArray[np.float64]
    heights: NDArray[np.float64]


def pack(meshes: list[PlantMesh], light: Light) -> Geometry:
    """Concatenate the meshes; precompute the view-independent shading of each facet."""
    tris = np.concatenate([m.tris for m in meshes])
    normals = np.concatenate([m.normals for m in meshes])
    rel = np.concatenate([m.relative_height for m in meshes])
    direct = np.clip(normals @ light.sun, 0.0, None)
    occlusion = 0.45 + 0.55 * np.sqrt(np.clip(rel, 0.0, 1.0))  # low leaves see less sky and sun
    shade = (light.diffuse * occlusion + light.direct * direct * (0.6 + 0.4 * occlusion)) / light.horizontal()
    refl = np.concatenate([m.refl for m in meshes]).astype(np.float32)
    ndvi = (refl[:, NIR] - refl[:, RED]) / (refl[:, NIR] + refl[:, RED])
    counts = np.array([len(m.tris) for m in meshes])
    return Geometry(
        tris, normals, refl, shade.astype(np.float32), np.concatenate([m.gloss for m in meshes]).astype(np.float32),
        ndvi.astype(np.float32), np.repeat([m.instance for m in meshes], counts).astype(np.uint16),
        np.repeat([m.code for m in meshes], counts).astype(np.uint8),
        np.repeat(np.arange(len(meshes)), counts).astype(np.int32), np.concatenate([[0], np.cumsum(counts)]),
        np.array([m.spec.xy_m for m in meshes]), np.array([m.radius_m for m in meshes]),
        np.array([m.height_m for m in meshes]))


def T_field_camera(camera: Camera, T_field_robot: Pose2D) -> Transform3D:
    """The camera's pose in the field at a robot pose."""
    T = Transform3D.from_xyz_rpy([T_field_robot.x_m, T_field_robot.y_m, 0.0], [0.0, 0.0, T_field_robot.yaw_rad])
    return T @ camera.T_robot_camera


def _visible_plants(geom: Geometry, camera: Camera, R_cf: NDArray[np.float64], t_cf: NDArray[np.float64],
                    margin_px: float = 80.0) -> NDArray[np.intp]:
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    pts = geom.centres[:, None, None, :] + geom.radii[:, None, None, None] * ring[None, None]
    pts = np.broadcast_to(pts, (len(geom.radii), 2, 8, 2))
    z = np.stack([np.zeros_like(geom.heights), geom.heights], axis=1)[:, :, None, None]
    p3 = np.concatenate([pts, np.broadcast_to(z, (*pts.shape[:3], 1))], axis=-1).reshape(-1, 3)
    pc = p3 @ R_cf.T + t_cf
    k = camera.intrinsics
    zc = np.maximum(pc[:, 2], 1e-6)
    u, v = k.fx_px * pc[:, 0] / zc + k.cx_px, k.fy_px * pc[:, 1] / zc + k.cy_px
    inside = (pc[:, 2] > 0.05) & (u > -margin_px) & (u < k.width_px + margin_px) & (v > -margin_px) & \
        (v < k.height_px + margin_px)
    return np.flatnonzero(inside.reshape(len(geom.radii), -1).any(axis=1))


@dataclass(frozen=True, eq=False)
class Rendered:
    """One frame before the sensor: reflectance ``(H, W, 5)``, depth ``(H, W)`` m, instance ids, class codes."""

    refl: NDArray[np.float32]
    depth_m: NDArray[np.float32]
    instances: NDArray[np.uint16]
    classes: NDArray[np.uint8]


def render_frame(geom: Geometry, soil: Soil, light: Light, camera: Camera, T_field_robot: Pose2D) -> Rendered:
    """Render the camera at *T_field_robot*: facets far → near into an index buffer, soil by ray casting."""
    k = camera.intrinsics
    h, w = k.height_px, k.width_px
    T_fc = T_field_camera(camera, T_field_robot)
    R_fc, o = T_fc.R, T_fc.t_m
    R_cf, t_cf = R_fc.T, -R_fc.T @ o
    rays = np.empty((h * w, 3))
    rays[:, :2] = k.pixel_rays
    rays[:, 2] = 1.0
    dirs = rays @ R_fc.T
    t_soil = np.where(dirs[:, 2] < -1e-9, -o[2] / np.minimum(dirs[:, 2], -1e-9), np.nan)
    ground = o[:2] + t_soil[:, None] * dirs[:, :2]
    refl, lit = soil.reflectance(np.nan_to_num(ground, nan=-1e3).reshape(h, w, 2))
    out = (refl * lit[..., None]).reshape(-1, 5)
    depth = t_soil.astype(np.float32)
    inst = np.zeros(h * w, np.uint16)
    code = np.zeros(h * w, np.uint8)
    plants = _visible_plants(geom, camera, R_cf, t_cf)
    if len(plants):
        idx = np.concatenate([np.arange(geom.offsets[p], geom.offsets[p + 1]) for p in plants])
        vc = geom.tris[idx] @ R_cf.T + t_cf
        ok = (vc[..., 2] > 0.05).all(axis=1)
        idx, vc = idx[ok], vc[ok]
        if k.has_distortion:
            uv, _ = cv2.projectPoints(vc.reshape(-1, 3), np.zeros(3), np.zeros(3), k.K, k.dist_array)
            uv = uv.reshape(-1, 3, 2)
        else:
            uv = np.stack([k.fx_px * vc[..., 0] / vc[..., 2] + k.cx_px, k.fy_px * vc[..., 1] / vc[..., 2] + k.cy_px],
                          axis=-1)
        seen = ((uv[..., 0] > -2).any(1) & (uv[..., 0] < w + 2).any(1) & (uv[..., 1] > -2).any(1)
                & (uv[..., 1] < h + 2).any(1))
        idx, vc, uv = idx[seen], vc[seen], uv[seen]
        order = np.argsort(-vc[..., 2].mean(axis=1), kind="stable")
        pts = np.rint(uv * (1 << _SHIFT)).astype(np.int32)
        buf = np.zeros((h, w), np.int32)
        for i in order.tolist():
            cv2.fillConvexPoly(buf, pts[i], i + 1, cv2.LINE_8, _SHIFT)
        pix = np.flatnonzero(buf.ravel())
        f = buf.ravel()[pix] - 1
        nc = geom.normals[idx] @ R_cf.T
        c = (nc * vc[:, 0]).sum(axis=1)
        den = (nc[f] * rays[pix]).sum(axis=1)
        zmin, zmax = vc[..., 2].min(axis=1), vc[..., 2].max(axis=1)
        z = np.where(np.abs(den) > 1e-6, c[f] / np.where(np.abs(den) > 1e-6, den, 1.0), vc[f, :, 2].mean(axis=1))
        depth[pix] = np.clip(z, zmin[f], zmax[f])
        g = idx[f]
        view = -vc.mean(axis=1)
        view /= np.linalg.norm(view, axis=1, keepdims=True)
        half = R_cf @ light.sun + view
        half /= np.linalg.norm(half, axis=1, keepdims=True)
        spec = geom.gloss[idx] * np.abs((nc * half).sum(axis=1)) ** 40 * light.direct
        out[pix] = geom.refl[g] * geom.shade[g][:, None] + spec[f][:, None].astype(np.float32)
        inst[pix] = geom.instance[g]
        code[pix] = geom.code[g]
    return Rendered(out.reshape(h, w, 5), depth.reshape(h, w), inst.reshape(h, w), code.reshape(h, w))


def render_ndvi_map(geom: Geometry, soil: Soil, field_size_m: tuple[float, float], T_field_map: Pose2D,
                    m_per_px: float, rng: np.random.Generator, ndvi_change: float,
                    shrink: float = 0.92) -> GeoRaster:
    """The survey's nadir NDVI map in the ``map`` frame: plants a little smaller and with the NDVI they had then.

    Rendered at half the cell (facets low → high), averaged down to *m_per_px*; no data outside the field.
    """
    fine = m_per_px / 2
    T_map_field = T_field_map.inverse()
    L, W = field_size_m
    corners = T_map_field.apply([[-0.2, -0.2], [L + 0.2, -0.2], [L + 0.2, W + 0.2], [-0.2, W + 0.2]])
    x0 = float(np.floor(corners[:, 0].min() / m_per_px) * m_per_px)
    y1 = float(np.ceil(corners[:, 1].max() / m_per_px) * m_per_px)
    cols = int(np.ceil((corners[:, 0].max() - x0) / m_per_px)) + 1
    rows = int(np.ceil((y1 - corners[:, 1].min()) / m_per_px)) + 1
    # fine cell (c, r) centre in the map frame; fine (0, 0) sits a quarter cell up-left of coarse (0, 0)'s centre
    fx0, fy1 = x0 - fine / 2, y1 + fine / 2
    cc, rr = np.meshgrid(np.arange(2 * cols), np.arange(2 * rows))
    xy_map = np.stack([fx0 + cc * fine, fy1 - rr * fine], axis=-1).reshape(-1, 2)
    xy_field = T_field_map.apply(xy_map).reshape(2 * rows, 2 * cols, 2)
    refl, _ = soil.reflectance(xy_field)
    ndvi = (refl[..., 4] - refl[..., 3]) / (refl[..., 4] + refl[..., 3])
    delta = rng.normal(0.0, ndvi_change, len(geom.radii))
    centres = geom.centres[geom.owner]
    v = centres[:, None, :] + shrink * (geom.tris[..., :2] - centres[:, None, :])
    vm = T_map_field.apply(v.reshape(-1, 2)).reshape(-1, 3, 2)
    px = np.stack([(vm[..., 0] - fx0) / fine, (fy1 - vm[..., 1]) / fine], axis=-1)
    pts = np.rint(px * (1 << _SHIFT)).astype(np.int32)
    buf = np.zeros(ndvi.shape, np.int32)
    for i in np.argsort(geom.tris[..., 2].mean(axis=1), kind="stable").tolist():
        cv2.fillConvexPoly(buf, pts[i], i + 1, cv2.LINE_8, _SHIFT)
    leaf = buf > 0
    ndvi[leaf] = np.clip(geom.ndvi[buf[leaf] - 1] + delta[geom.owner[buf[leaf] - 1]], -1, 1)
    coarse = cv2.resize(ndvi.astype(np.float32), (cols, rows), interpolation=cv2.INTER_AREA)
    coarse += rng.normal(0.0, 0.01, coarse.shape).astype(np.float32)
    inside = cv2.resize(((xy_field[..., 0] >= -0.1) & (xy_field[..., 0] <= L + 0.1) & (xy_field[..., 1] >= -0.1)
                         & (xy_field[..., 1] <= W + 0.1)).astype(np.float32), (cols, rows),
                        interpolation=cv2.INTER_AREA)
    coarse[inside < 1.0] = np.nan
    return GeoRaster(np.clip(coarse, -1, 1), m_per_px, (x0, y1), frame="map")
