"""Seeded noise defined on the *global* mosaic pixel grid.

Every function here is a pure function of global integer pixel coordinates and a seed, so a tile of the
field mosaic renders the same pixels whichever neighbours were rendered before it: tiles meet without
seams and a run is reproducible in any rendering order.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

_M1 = np.uint32(0x7FEB352D)
_M2 = np.uint32(0x846CA68B)
_KX = np.uint32(0x8DA6B343)
_KY = np.uint32(0xD8163841)
_KS = np.uint32(0xCB1AB31F)


def _u32(a: ArrayLike) -> NDArray[np.uint32]:
    return (np.asarray(a, dtype=np.int64) & 0xFFFFFFFF).astype(np.uint32)


def _mix(h: NDArray[np.uint32]) -> NDArray[np.uint32]:
    # "lowbias32" integer finaliser: good avalanche for a few operations.
    h = h ^ (h >> np.uint32(16))
    h = h * _M1
    h = h ^ (h >> np.uint32(15))
    h = h * _M2
    return h ^ (h >> np.uint32(16))


def hash2(ix: ArrayLike, iy: ArrayLike, seed: int) -> NDArray[np.uint32]:
    """Hash integer lattice coordinates (broadcast together) and a seed to uniform 32-bit integers."""
    s = _mix(_u32(np.array([seed])) * _KS + np.uint32(0x9E3779B9))
    h = _mix(_u32(ix) * _KX ^ s)
    return _mix(h ^ (_u32(iy) * _KY))


def uniform(h: NDArray[np.uint32]) -> NDArray[np.float32]:
    """Hashes → floats uniform in ``[0, 1)``."""
    return ((h >> np.uint32(8)).astype(np.float32)) * np.float32(1.0 / (1 << 24))


def hash_uniform(ix: ArrayLike, iy: ArrayLike, seed: int) -> NDArray[np.float32]:
    """Uniform ``[0, 1)`` floats for integer coordinates (broadcast) and a seed."""
    return uniform(hash2(ix, iy, seed))


def pixel_noise(r0: int, c0: int, h: int, w: int, seed: int) -> NDArray[np.float32]:
    """White noise ``(h, w)`` uniform in ``[-1, 1)`` at global pixels ``[r0, r0+h) × [c0, c0+w)``."""
    rows = np.arange(r0, r0 + h, dtype=np.int64)[:, None]
    cols = np.arange(c0, c0 + w, dtype=np.int64)[None, :]
    return hash_uniform(cols, rows, seed) * np.float32(2.0) - np.float32(1.0)


def _axis(start: int, n: int, cell: float, step: int = 1) -> tuple[NDArray[np.int64], NDArray[np.float32]]:
    # Sample k sits at global pixel start·step + k·step + (step-1)/2 (the centre of its step×step block).
    p = ((start + np.arange(n, dtype=np.float64)) * step + 0.5 * step) / cell
    i = np.floor(p).astype(np.int64)
    f = p - i
    f = f * f * f * (f * (f * 6.0 - 15.0) + 10.0)  # quintic fade: C2-continuous value noise
    return i, f.astype(np.float32)


def value_noise(
    r0: int, c0: int, h: int, w: int, cell_px: float, seed: int, step: int = 1
) -> NDArray[np.float32]:
    """One octave of value noise ``(h, w)`` in ``[-1, 1]`` with lattice spacing *cell_px* pixels.

    Args:
        r0: Global row of the first output row (in units of *step* pixels).
        c0: Global column of the first output column (in units of *step* pixels).
        h: Output height in samples.
        w: Output width in samples.
        cell_px: Lattice spacing (the feature size) in full-resolution pixels, > 0. Larger → smoother.
        seed: Lattice seed.
        step: Sample every *step* pixels (sample ``k`` is the centre of block ``k``), for smooth octaves
            that are upsampled afterwards.
    """
    ir, fr = _axis(r0, h, cell_px, step)
    ic, fc = _axis(c0, w, cell_px, step)
    rows = np.arange(ir[0], ir[-1] + 2, dtype=np.int64)
    cols = np.arange(ic[0], ic[-1] + 2, dtype=np.int64)
    lattice = hash_uniform(cols[None, :], rows[:, None], seed) * np.float32(2.0) - np.float32(1.0)
    jc = ic - cols[0]
    a = lattice[:, jc] * (1.0 - fc) + lattice[:, jc + 1] * fc  # (n_rows_lattice, w)
    jr = ir - rows[0]
    return a[jr] * (1.0 - fr)[:, None] + a[jr + 1] * fr[:, None]


def fbm(
    r0: int,
    c0: int,
    h: int,
    w: int,
    cells_px: tuple[float, ...],
    weights: tuple[float, ...],
    seed: int,
    *,
    ridged: bool = False,
    step: int = 1,
) -> NDArray[np.float32]:
    """Sum of value-noise octaves ``(h, w)`` (weights normalised to sum 1).

    Octaves whose cell is under 1.5 px (sub-pixel detail) are skipped and their weight dropped.

    Args:
        cells_px: Lattice spacing of each octave in pixels.
        weights: Amplitude of each octave.
        ridged: Use ``1 - 2|n|`` per octave (sharp creases, like soil cracks and clod edges).
        step: Evaluate on a grid *step* times coarser and upsample bilinearly (globally aligned, so
            still seamless). Use only for octaves much larger than *step* pixels.
    """
    if step > 1:
        i0, j0 = r0 // step - 1, c0 // step - 1
        ni, nj = (r0 + h - 1) // step + 2 - i0, (c0 + w - 1) // step + 2 - j0
        coarse = _fbm(i0, j0, ni, nj, cells_px, weights, seed, ridged=ridged, _step=step)
        up = cv2.resize(coarse, (nj * step, ni * step), interpolation=cv2.INTER_LINEAR)
        return up[r0 - i0 * step : r0 - i0 * step + h, c0 - j0 * step : c0 - j0 * step + w]
    return _fbm(r0, c0, h, w, cells_px, weights, seed, ridged=ridged, _step=1)


def _fbm(
    r0: int,
    c0: int,
    h: int,
    w: int,
    cells_px: tuple[float, ...],
    weights: tuple[float, ...],
    seed: int,
    *,
    ridged: bool,
    _step: int,
) -> NDArray[np.float32]:
    out = np.zeros((h, w), dtype=np.float32)
    total = 0.0
    for k, (cell, wgt) in enumerate(zip(cells_px, weights, strict=True)):
        if cell < 1.5 or wgt == 0:
            continue
        n = value_noise(r0, c0, h, w, cell, seed * 7919 + 101 * k + 13, _step)
        if ridged:
            n = 1.0 - 2.0 * np.abs(n)
        out += np.float32(wgt) * n
        total += abs(wgt)
    if total > 0:
        out /= np.float32(total)
    return out


def smooth_series(length: float, step: float, corr: float, rng: np.random.Generator) -> NDArray[np.float64]:
    """A zero-mean, unit-std smooth random series sampled every *step* over ``[0, length]``.

    Args:
        length: Extent of the series (any unit, e.g. metres travelled).
        step: Sample spacing, same unit.
        corr: Correlation length (Gaussian smoothing sigma), same unit. Larger → slower wandering.
        rng: Random source.
    """
    from scipy.ndimage import gaussian_filter1d

    n = int(np.ceil(length / step)) + 2
    sigma = max(corr / step, 1e-6)
    pad = int(4 * sigma) + 1
    white = rng.standard_normal(n + 2 * pad)
    s = gaussian_filter1d(white, sigma, mode="nearest")[pad : pad + n]
    # Normalise by the theoretical std of Gaussian-filtered unit white noise (the sample std of a short
    # series would over-normalise it).
    theo = 1.0 / np.sqrt(2.0 * np.sqrt(np.pi) * sigma) if sigma > 0.5 else 1.0
    return s / theo
