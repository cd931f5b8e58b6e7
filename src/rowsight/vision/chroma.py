"""Vegetation of any leaf colour in an RGB image: chroma distance from the soil's colour cluster.

Excess-green indices see green leaves and miss red (purple, anthocyanin-rich) ones such as red cabbage,
whose ``G`` is the lowest channel. Bare soil, whatever its brightness, sits in one tight, low-chroma cluster
of CIELAB's ``(a*, b*)`` plane (slightly red, clearly yellow: ``a* ≈ 0…10``, ``b* ≈ 5…25``); green leaves lie
towards ``−a*``, red cabbage towards ``+a*, −b*``. :func:`soil_chroma` finds the soil cluster as the densest
``(a*, b*)`` cell among the colours that are neither green nor blue-purple (``a* > a_max_green`` and
``b* > b_min_purple``), so a view mostly covered by canopy still finds its soil; :func:`chroma_vegetation`
keeps the pixels farther than ``max(k · spread, min_distance)`` from it. Lightness is ignored: shadowed soil
keeps its chroma (it shrinks towards grey, a few units), shadowed leaves keep their hue.

``a*`` and ``b*`` below are OpenCV's 8-bit Lab minus 128 (≈ CIELAB units).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError


@dataclass(frozen=True)
class SoilChroma:
    """The soil's colour cluster.

    Attributes:
        ok: False when no soil-coloured pixels were found (then ``a, b`` are the defaults of bare soil).
        a: Centre ``a*``.
        b: Centre ``b*``.
        spread: Robust radius of the cluster (1.4826 · median distance of the cluster's pixels), Lab units.
    """

    ok: bool
    a: float
    b: float
    spread: float


def lab_ab(image_rgb: NDArray[np.uint8]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """``(a*, b*)`` planes ``(H, W)`` float32 of an RGB uint8 image (OpenCV's 8-bit Lab minus 128)."""
    if not (isinstance(image_rgb, np.ndarray) and image_rgb.dtype == np.uint8 and image_rgb.ndim == 3
            and image_rgb.shape[2] == 3):
        raise InputError("lab_ab", "an (H, W, 3) uint8 RGB image",
                         f"{getattr(image_rgb, 'dtype', type(image_rgb).__name__)} {getattr(image_rgb, 'shape', '')}")
    lab = cv2.cvtColor(np.ascontiguousarray(image_rgb), cv2.COLOR_RGB2LAB)
    a = lab[..., 1].astype(np.float32) - 128.0
    b = lab[..., 2].astype(np.float32) - 128.0
    return a, b


def soil_chroma(a: NDArray[np.floating], b: NDArray[np.floating], *, step: int = 4, a_max_green: float = -6.0,
                b_min_purple: float = 0.0, cell: float = 2.0, cluster_radius: float = 10.0) -> SoilChroma:
    """The soil's ``(a*, b*)`` cluster: the densest *cell*-sized histogram cell among soil-like colours.

    Args:
        a, b: ``(H, W)`` chroma planes (:func:`lab_ab`).
        step: Subsampling of the pixels.
        a_max_green: Colours with ``a*`` at or below this are leaves, not soil candidates.
        b_min_purple: Colours with ``b*`` at or below this are red/purple leaves, not soil candidates.
        cell: Histogram cell, Lab units.
        cluster_radius: Pixels within this distance of the densest cell define the centre (their median) and
            the spread.
    """
    aa = np.asarray(a, dtype=np.float32)[::step, ::step].reshape(-1)
    bb = np.asarray(b, dtype=np.float32)[::step, ::step].reshape(-1)
    cand = (aa > a_max_green) & (bb > b_min_purple)
    if int(cand.sum()) < 16:
        return SoilChroma(False, 5.0, 15.0, 3.0)
    ac, bc = aa[cand], bb[cand]
    lo_a, lo_b = a_max_green, b_min_purple
    ia = ((ac - lo_a) / cell).astype(np.int64)
    ib = ((bc - lo_b) / cell).astype(np.int64)
    nb = int(ib.max()) + 1
    hist = np.bincount(ia * nb + ib)
    k = int(np.argmax(hist))
    a0 = lo_a + (k // nb + 0.5) * cell
    b0 = lo_b + (k % nb + 0.5) * cell
    near = (ac - a0) ** 2 + (bc - b0) ** 2 <= cluster_radius ** 2
    a0, b0 = float(np.median(ac[near])), float(np.median(bc[near]))
    dist = np.sqrt((ac[near] - a0) ** 2 + (bc[near] - b0) ** 2)
    spread = 1.4826 * float(np.median(dist)) if dist.size else 3.0
    return SoilChroma(True, a0, b0, max(spread, 0.5))


def chroma_distance(a: NDArray[np.floating], b: NDArray[np.floating], soil: SoilChroma) -> NDArray[np.float32]:
    """``(H, W)`` float32 distance of every pixel's ``(a*, b*)`` from the soil cluster's centre, Lab units."""
    da = np.asarray(a, dtype=np.float32) - np.float32(soil.a)
    db = np.asarray(b, dtype=np.float32) - np.float32(soil.b)
    return cv2.magnitude(da, db)


def chroma_vegetation(a: NDArray[np.floating], b: NDArray[np.floating], soil: SoilChroma, *, k: float = 4.0,
                      min_distance: float = 9.0) -> NDArray[np.bool_]:
    """``(H, W)`` bool: pixels farther than ``max(k · soil.spread, min_distance)`` from the soil's chroma.

    Raising *k* or *min_distance* drops pale or soil-stained leaf edges (smaller masks); lowering them admits
    coloured clods and residue.
    """
    if not (math.isfinite(k) and k > 0 and math.isfinite(min_distance) and min_distance >= 0):
        raise InputError("chroma_vegetation", "k > 0 and min_distance >= 0", f"k={k}, min_distance={min_distance}")
    level = max(k * soil.spread, min_distance)
    return chroma_distance(a, b, soil) > level
