"""Forward projection of the world raster into a pinhole camera with a z-buffer.

Every world cell's top surface point (its centre at the composite height) is projected into the camera; the
nearest point per pixel wins (a stable sort by quantised depth, then last-write-wins assignment). Where the
camera's pixels are smaller than the cells (the wrist camera, close to the plants) each cell is split into
``s × s`` sub-cells with the cell's values, ``s`` chosen per cell from its distance, so splats leave no gaps;
single missing pixels left over are filled from a neighbour.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.errors import InputError
from rowsight.core.transforms import Transform3D
from rowsight.sim.weeding.world import World

#: Most sub-cells per cell side (beyond it, a camera closer than cell · fx / 6 shows gaps that are filled).
MAX_SUBCELLS = 6
_DEPTH_UNIT_M = 1e-4


@dataclass(frozen=True, eq=False)
class Rendered:
    """A view of the world: per pixel the winning cell (flat index, -1 none) and its z-depth.

    Attributes:
        cell: ``(H, W)`` int64 flat world index ``row · W_world + col`` of the visible surface, -1 where none.
        depth_m: ``(H, W)`` float32 z-depth along the optical axis, metres; NaN where nothing was hit.
    """

    cell: NDArray[np.int64]
    depth_m: NDArray[np.float32]

    @property
    def hit(self) -> NDArray[np.bool_]:
        return self.cell >= 0


def _window(world: World, camera: Camera) -> tuple[int, int, int, int]:
    """World rows/cols that can project into the image: the footprint at the lowest and highest surface."""
    k = camera.intrinsics
    w, h = k.width_px, k.height_px
    corners = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1], [w / 2, h / 2]], dtype=np.float64)
    g = world.grid
    pts = []
    for z in (float(world.z_m.min()) - 0.01, float(world.z_m.max()) + 0.01):
        cam_z = camera.T_robot_camera.t_m[2] - z
        if cam_z <= 0.01:
            return 0, g.shape[0], 0, g.shape[1]
        shifted = Camera(camera.intrinsics, _lowered(camera, z))
        xy = shifted.pixel_to_ground(corners)
        if not np.isfinite(xy).all():
            return 0, g.shape[0], 0, g.shape[1]
        pts.append(xy)
    xy = np.vstack(pts)
    c0 = math.floor((xy[:, 0].min() - g.x0_m) / g.cell_m) - 2
    c1 = math.ceil((xy[:, 0].max() - g.x0_m) / g.cell_m) + 3
    r0 = math.floor((xy[:, 1].min() - g.y0_m) / g.cell_m) - 2
    r1 = math.ceil((xy[:, 1].max() - g.y0_m) / g.cell_m) + 3
    H, W = g.shape
    return max(r0, 0), min(r1, H), max(c0, 0), min(c1, W)


def _lowered(camera: Camera, z: float) -> Transform3D:
    """The camera's pose with the ground plane moved up to *z* (for footprints at a height)."""
    T = camera.T_robot_camera
    return Transform3D(T.R, T.t_m - np.array([0.0, 0.0, z]))


def render(world: World, camera: Camera) -> Rendered:
    """Project the world into *camera* (any pose looking down): the composite's top surface, and the soil under
    the plants (seen beside them from an oblique ray; world index ``N + cell`` in :attr:`Rendered.cell`).

    Returns per pixel the visible cell and its z-depth.

    Raises:
        InputError: The camera has lens distortion (the simulated cameras have none).
    """
    k = camera.intrinsics
    if k.has_distortion:
        raise InputError(None, "a distortion-free camera for the simulated world", f"distortion {k.dist}")
    W_img, H_img = k.width_px, k.height_px
    r0, r1, c0, c1 = _window(world, camera)
    out_cell = np.full(H_img * W_img + 1, -1, np.int64)  # the last slot takes every write that misses the image
    out_z = np.full(H_img * W_img + 1, np.nan, np.float32)
    if r1 > r0 and c1 > c0:
        win = (slice(r0, r1), slice(c0, c1))
        n_world = world.grid.shape[0] * world.grid.shape[1]
        owner = world.owner[win]
        plant = owner > 0
        top = _splat(world, camera, (r0, r1, c0, c1), world.z_m[win], _slopes(world.z_m[win], owner), None, 0,
                     np.where(plant, 2, 1).astype(np.int8))
        under = _splat(world, camera, (r0, r1, c0, c1), world.soil_z_m[win], None, plant, n_world, None)
        pix, cell, zc = (np.concatenate([a, b]) for a, b in zip(top, under, strict=True))
        zq = np.clip(np.rint(zc * np.float32(1.0 / _DEPTH_UNIT_M)), 0, 65535).astype(np.uint16)
        order = np.argsort(np.uint16(65535) - zq, kind="stable")  # far first: the nearest write is the last
        pix = pix[order]
        out_cell[pix] = cell[order]
        out_z[pix] = zc[order]
    cell_img, z_img = out_cell[:-1].reshape(H_img, W_img), out_z[:-1].reshape(H_img, W_img)
    _fill_single_gaps(cell_img, z_img)
    return Rendered(cell_img, z_img)


def _slopes(z: NDArray[np.float32], owner: NDArray[np.uint16]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Height change per cell along columns and rows, from the neighbours of the same owner (0 at an edge of
    an owner: plants do not slope down into the soil beside them)."""
    out = []
    for axis in (1, 0):
        zp = np.pad(z, 1, mode="edge")
        op = np.pad(owner, 1, mode="constant", constant_values=65535)
        c = (slice(1, -1), slice(1, -1))
        lo = (slice(1, -1), slice(0, -2)) if axis == 1 else (slice(0, -2), slice(1, -1))
        hi = (slice(1, -1), slice(2, None)) if axis == 1 else (slice(2, None), slice(1, -1))
        same_lo, same_hi = op[lo] == owner, op[hi] == owner
        d_lo = np.where(same_lo, zp[c] - zp[lo], 0)
        d_hi = np.where(same_hi, zp[hi] - zp[c], 0)
        n = same_lo.astype(np.float32) + same_hi
        out.append(((d_lo + d_hi) / np.maximum(n, 1)).astype(np.float32))
    return out[0], out[1]


def _splat(
    world: World, camera: Camera, win: tuple[int, int, int, int], z: NDArray[np.float32],
    slopes: tuple[NDArray[np.float32], NDArray[np.float32]] | None, keep: NDArray[np.bool_] | None, id_offset: int,
    min_sub: NDArray[np.int8] | None,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float32]]:
    """Pixel index (``H·W`` for a miss), cell id and z-depth of every (sub-)cell point of a surface.

    Args:
        world: The world (its grid).
        camera: The camera.
        win: World rows ``[r0, r1)`` and columns ``[c0, c1)``.
        z: ``(r1 - r0, c1 - c0)`` surface height, gantry z metres.
        slopes: Height change per cell along columns and rows: sub-cell points lie on the cell's plane (a
            continuous surface with no see-through slivers between cells at different heights); ``None``: flat.
        keep: Cells to project (``None``: all).
        id_offset: Added to the flat cell index.
        min_sub: Fewest sub-cells per side per cell (``None``: 1).
    """
    r0, r1, c0, c1 = win
    g = world.grid
    k = camera.intrinsics
    T = camera.T_camera_robot
    R = T.R.astype(np.float32)
    t = T.t_m.astype(np.float32)
    f32 = np.float32
    cols = np.arange(c0, c1)[None, :]
    rows = np.arange(r0, r1)[:, None]
    x = (g.x0_m + cols * g.cell_m).astype(f32)
    y = (g.y0_m + rows * g.cell_m).astype(f32)
    cells = rows * g.shape[1] + cols + id_offset
    sx, sy = slopes if slopes is not None else (np.zeros_like(z), np.zeros_like(z))
    ms = min_sub if min_sub is not None else np.ones(z.shape, np.int8)
    if keep is not None:
        x, y, z, cells, sx, sy, ms = (np.broadcast_to(a, keep.shape)[keep] for a in (x, y, z, cells, sx, sy, ms))
    X = R[0, 0] * x + R[0, 1] * y + R[0, 2] * z + t[0]
    Y = R[1, 0] * x + R[1, 1] * y + R[1, 2] * z + t[1]
    Z = R[2, 0] * x + R[2, 1] * y + R[2, 2] * z + t[2]
    near = np.maximum(Z, f32(1e-3))
    # sub-cell spacing under 0.9 px, for the surface's length over the cell (a steep leaf is longer than its cell)
    stretch = np.sqrt(1 + (sx * f32(1 / g.cell_m)) ** 2 + (sy * f32(1 / g.cell_m)) ** 2)
    need = np.ceil(g.cell_m * max(k.fx_px, k.fy_px) * stretch / (0.9 * near))
    need = np.clip(need, 1, MAX_SUBCELLS).astype(np.int8)
    need = np.maximum(need, ms)
    n_pix = k.width_px * k.height_px
    pix_parts, cell_parts, z_parts = [], [], []
    for s in np.unique(need).tolist():
        m = need == s
        Xm, Ym, Zm, cc = X[m], Y[m], Z[m], cells[m]
        o = ((np.arange(s) + 0.5) / s - 0.5) if s > 1 else np.zeros(1)
        sxm, sym = (sx[m], sy[m]) if s > 1 and slopes is not None else (None, None)
        for oy in o.tolist():
            for ox in o.tolist():
                dx, dy = f32(ox * g.cell_m), f32(oy * g.cell_m)
                Xs = Xm + (R[0, 0] * dx + R[0, 1] * dy)
                Ys = Ym + (R[1, 0] * dx + R[1, 1] * dy)
                Zs = Zm + (R[2, 0] * dx + R[2, 1] * dy)
                if sxm is not None:  # the sub-cell point on the cell's plane
                    dz = sxm * f32(ox) + sym * f32(oy)
                    Xs, Ys, Zs = Xs + R[0, 2] * dz, Ys + R[1, 2] * dz, Zs + R[2, 2] * dz
                front = Zs > 1e-3
                inv = f32(1.0) / np.where(front, Zs, f32(1.0))
                ui = np.rint(f32(k.fx_px) * Xs * inv + f32(k.cx_px)).astype(np.int32)
                vi = np.rint(f32(k.fy_px) * Ys * inv + f32(k.cy_px)).astype(np.int32)
                ok = front & (ui >= 0) & (ui < k.width_px) & (vi >= 0) & (vi < k.height_px)
                pix_parts.append(np.where(ok, vi.astype(np.int64) * k.width_px + ui, n_pix))
                cell_parts.append(cc)
                z_parts.append(Zs)
    return np.concatenate(pix_parts), np.concatenate(cell_parts).astype(np.int64), np.concatenate(z_parts)


def _fill_single_gaps(cell: NDArray[np.int64], z: NDArray[np.float32]) -> None:
    """Fill pixels no cell hit from a hit neighbour (left, right, up, down), in place; two passes."""
    for _ in range(2):
        miss = cell < 0
        if not miss.any():
            return
        for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            src_c, src_z = _shifted(cell, dy, dx, -1), _shifted(z, dy, dx, np.nan)
            take = miss & (src_c >= 0)
            cell[take] = src_c[take]
            z[take] = src_z[take]
            miss &= ~take


def _shifted(a: NDArray[np.generic], dy: int, dx: int, fill: float) -> NDArray[np.generic]:
    """*a* moved by ``(dy, dx)`` pixels, *fill* where nothing moved in (no wrap-around)."""
    out = np.full_like(a, fill)
    H, W = a.shape
    dst = (slice(max(dy, 0), H + min(dy, 0)), slice(max(dx, 0), W + min(dx, 0)))
    out[dst] = a[max(-dy, 0):H - max(dy, 0), max(-dx, 0):W - max(dx, 0)]
    return out


def gather(values: NDArray[np.generic], rendered: Rendered, under: NDArray[np.generic] | None = None,
           empty: float = 0) -> NDArray[np.generic]:
    """Per-pixel world values → ``(H, W[, C])`` image; *empty* where nothing was hit.

    Args:
        values: ``(H_world, W_world[, C])`` values of the composite (the top surface).
        rendered: The view.
        under: The same of the soil under the plants (``None``: *empty* there).
        empty: Value where nothing was hit.
    """
    flat = values.reshape(-1, *values.shape[2:])
    n = len(flat)
    cell = rendered.cell
    out = np.full((*cell.shape, *values.shape[2:]), empty, dtype=values.dtype)
    top = (cell >= 0) & (cell < n)
    out[top] = flat[cell[top]]
    low = cell >= n
    if under is not None and low.any():
        out[low] = under.reshape(-1, *under.shape[2:])[cell[low] - n]
    return out
