"""Vegetation indices of BGR (and NIR) images.

Every index is a function ``f(image_bgr, nir=None) -> (H, W) float32`` registered by name in
:data:`INDICES` (unknown names are rejected with the list of known ones), with its documented value
range and polarity in an :class:`IndexSpec` (:func:`index_spec`). Images are ``(H, W, 3)`` uint8 in
OpenCV's BGR order; ``R``, ``G``, ``B`` below are the 0–255 channel values and ``r, g, b`` the
chromatic coordinates ``r = R / (R + G + B)`` (… and 0 for a black pixel, where ``R + G + B = 0``).

========== ================================================ ================ ===========
name       formula                                          range            vegetation
========== ================================================ ================ ===========
``exg``    ``2g − r − b`` (Woebbecke et al. 1995)           ``[−1, 2]``      high
``exg_rgb`` ``2G − R − B`` (un-normalised ExG, 0–255 values) ``[−510, 510]``  high
``exgr``   ``ExG − ExR = 3g − 2.4r − b`` (Meyer & Neto 2008) ``[−2.4, 3]``    high
``cive``   ``0.441R − 0.811G + 0.385B + 18.78745``           ``[−188.0, 229.4]`` low
           (Kataoka et al. 2003, on 0–255 values)
``ndi``    ``(G − R) / (G + R)`` (Woebbecke et al. 1992)     ``[−1, 1]``      high
``ndvi``   ``(NIR − R) / (NIR + R)``; needs a NIR channel    ``[−1, 1]``      high
========== ================================================ ================ ===========

The chromatic forms (``exg``, ``exgr``) are the standard definitions and are invariant to the overall
brightness, which also amplifies sensor noise on dark soil; ``exg_rgb`` keeps the absolute contrast and is
the more robust choice on dark or noisy images (it is rowsight's default, see
:mod:`rowsight.detect.vegetation`). Ratios are 0 where their denominator is 0.

For thresholding, :func:`index_u8` maps any index onto a uint8 *greenness* image (255 = most
vegetation-like, whatever the index's polarity) with the affine map of :meth:`IndexSpec.to_u8`, using
OpenCV's fast ``cv2.transform`` path for the indices that are linear in ``B, G, R``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.core.registry import Registry

IndexFn = Callable[..., NDArray[np.float32]]

INDICES: Registry[NDArray[np.float32]] = Registry("vegetation index")
"""Index functions by name: ``INDICES.get("exg")(image_bgr, nir=None) -> (H, W) float32``."""


@dataclass(frozen=True)
class IndexSpec:
    """What is known about one vegetation index.

    Attributes:
        name: Registry name.
        compute: ``f(image_bgr, nir=None) -> (H, W) float32`` index in natural units.
        lo: Smallest value the index can take.
        hi: Largest value the index can take.
        vegetation_high: True when vegetation has high values (False for CIVE).
        needs_nir: True when the index needs a NIR channel.
        bgr_weights: ``(wB, wG, wR, offset)`` when the index is ``wB·B + wG·G + wR·R + offset`` on 0–255
            values (enables the ``cv2.transform`` fast path), else ``None``.
        default_floor: Default limit on the soil side of an automatic threshold, in index units: a
            pixel is vegetation only if it is on the vegetation side of this value (above it, or below
            it for CIVE), whatever an automatic threshold says; keeps soil-only images empty.
        default_fixed: Default value of a fixed threshold in index units.
    """

    name: str
    compute: IndexFn
    lo: float
    hi: float
    vegetation_high: bool = True
    needs_nir: bool = False
    bgr_weights: tuple[float, float, float, float] | None = None
    default_floor: float = 0.0
    default_fixed: float = 0.0

    @property
    def u8_gain(self) -> float:
        """Slope ``a`` of the greenness map ``u8 = a · index + b`` (negative for low-polarity indices)."""
        span = 255.0 / (self.hi - self.lo)
        return span if self.vegetation_high else -span

    @property
    def u8_offset(self) -> float:
        """Intercept ``b`` of the greenness map ``u8 = a · index + b``."""
        return -self.u8_gain * (self.lo if self.vegetation_high else self.hi)

    def to_u8(self, value: float | NDArray[np.floating]) -> float | NDArray[np.floating]:
        """Index units → greenness level in ``[0, 255]`` (not rounded, not clipped)."""
        return self.u8_gain * value + self.u8_offset

    def from_u8(self, level: float | NDArray[np.floating]) -> float | NDArray[np.floating]:
        """Greenness level → index units (inverse of :meth:`to_u8`)."""
        return (level - self.u8_offset) / self.u8_gain


_SPECS: dict[str, IndexSpec] = {}


def _register(spec: IndexSpec) -> None:
    INDICES.register(spec.name)(spec.compute)
    _SPECS[spec.name] = spec


def index_spec(name: str) -> IndexSpec:
    """The :class:`IndexSpec` of a registered index.

    Raises:
        UnknownNameError: *name* is not registered (the message lists the known ones).
    """
    INDICES.get(name)
    return _SPECS[name]


def index_names() -> list[str]:
    """Names of the registered indices, sorted."""
    return INDICES.names()


# ---------------------------------------------------------------------------------------------- helpers
def check_image(image_bgr: NDArray[np.uint8], source: str | None = None) -> None:
    """Raise :class:`InputError` unless *image_bgr* is an ``(H, W, 3)`` uint8 array."""
    img = image_bgr
    if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        got = f"{getattr(img, 'dtype', type(img).__name__)} {getattr(img, 'shape', '')}"
        raise InputError(source, "an (H, W, 3) uint8 BGR image", got)


def _planes(image_bgr: NDArray[np.uint8]) -> tuple[NDArray[np.float32], ...]:
    check_image(image_bgr)
    f = image_bgr.astype(np.float32)
    return f[..., 0], f[..., 1], f[..., 2]


def _ratio(num: NDArray[np.float32], den: NDArray[np.float32]) -> NDArray[np.float32]:
    out = np.zeros_like(num)
    np.divide(num, den, out=out, where=den > 0)
    return out


def _linear(image_bgr: NDArray[np.uint8], weights: tuple[float, float, float, float]) -> NDArray[np.float32]:
    check_image(image_bgr)
    m = np.array([weights], dtype=np.float64)
    return cv2.transform(image_bgr.astype(np.float32), m).reshape(image_bgr.shape[:2])


def _nir_plane(nir: NDArray[np.generic] | None, shape: tuple[int, int]) -> NDArray[np.float32]:
    if nir is None:
        raise InputError(None, "a NIR channel for the 'ndvi' index", "none")
    n = np.asarray(nir)
    if n.shape != shape:
        raise InputError(None, f"a NIR channel of shape {shape}", str(n.shape))
    return n.astype(np.float32)


# ---------------------------------------------------------------------------------------------- indices
def exg(image_bgr: NDArray[np.uint8], nir: NDArray[np.generic] | None = None) -> NDArray[np.float32]:
    """Excess green ``2g − r − b`` on chromatic coordinates, range ``[−1, 2]``.

    Args:
        image_bgr: ``(H, W, 3)`` uint8 BGR image.
        nir: Ignored.

    Returns:
        ``(H, W)`` float32; 0 for black pixels.
    """
    b, g, r = _planes(image_bgr)
    s = b + g + r
    return _ratio(2.0 * g - r - b, s)


EXG_RGB_WEIGHTS = (-1.0, 2.0, -1.0, 0.0)


def exg_rgb(image_bgr: NDArray[np.uint8], nir: NDArray[np.generic] | None = None) -> NDArray[np.float32]:
    """Un-normalised excess green ``2G − R − B`` on 0–255 values, range ``[−510, 510]``.

    Args:
        image_bgr: ``(H, W, 3)`` uint8 BGR image.
        nir: Ignored.

    Returns:
        ``(H, W)`` float32.
    """
    return _linear(image_bgr, EXG_RGB_WEIGHTS)


def exgr(image_bgr: NDArray[np.uint8], nir: NDArray[np.generic] | None = None) -> NDArray[np.float32]:
    """Excess green minus excess red ``(2g − r − b) − (1.4r − g) = 3g − 2.4r − b``, range ``[−2.4, 3]``.

    Args:
        image_bgr: ``(H, W, 3)`` uint8 BGR image.
        nir: Ignored.

    Returns:
        ``(H, W)`` float32 on chromatic coordinates; 0 for black pixels.
    """
    b, g, r = _planes(image_bgr)
    s = b + g + r
    return _ratio(3.0 * g - 2.4 * r - b, s)


CIVE_WEIGHTS = (0.385, -0.811, 0.441, 18.78745)


def cive(image_bgr: NDArray[np.uint8], nir: NDArray[np.generic] | None = None) -> NDArray[np.float32]:
    """Colour index of vegetation extraction ``0.441R − 0.811G + 0.385B + 18.78745``.

    On 0–255 values; range ``[−188.0, 229.4]``. Vegetation has *low* values.

    Args:
        image_bgr: ``(H, W, 3)`` uint8 BGR image.
        nir: Ignored.

    Returns:
        ``(H, W)`` float32.
    """
    return _linear(image_bgr, CIVE_WEIGHTS)


def ndi(image_bgr: NDArray[np.uint8], nir: NDArray[np.generic] | None = None) -> NDArray[np.float32]:
    """Normalised difference index ``(G − R) / (G + R)``, range ``[−1, 1]``.

    Args:
        image_bgr: ``(H, W, 3)`` uint8 BGR image.
        nir: Ignored.

    Returns:
        ``(H, W)`` float32; 0 where ``G + R = 0``.
    """
    _, g, r = _planes(image_bgr)
    return _ratio(g - r, g + r)


def ndvi(image_bgr: NDArray[np.uint8], nir: NDArray[np.generic] | None = None) -> NDArray[np.float32]:
    """Normalised difference vegetation index ``(NIR − R) / (NIR + R)``, range ``[−1, 1]``.

    *nir* and the red channel must be on the same radiometric scale (e.g. both uint8 0–255).

    Args:
        image_bgr: ``(H, W, 3)`` uint8 BGR image (only its red channel is used).
        nir: ``(H, W)`` near-infrared channel (any numeric dtype).

    Returns:
        ``(H, W)`` float32; 0 where ``NIR + R = 0``.

    Raises:
        InputError: *nir* is missing or of another shape.
    """
    _, _, r = _planes(image_bgr)
    n = _nir_plane(nir, image_bgr.shape[:2])
    return _ratio(n - r, n + r)


_register(IndexSpec("exg", exg, -1.0, 2.0, default_floor=0.05, default_fixed=0.1))
_register(
    IndexSpec(
        "exg_rgb", exg_rgb, -510.0, 510.0, bgr_weights=EXG_RGB_WEIGHTS, default_floor=20.0, default_fixed=40.0
    )
)
_register(IndexSpec("exgr", exgr, -2.4, 3.0, default_floor=0.0, default_fixed=0.1))
_register(
    IndexSpec(
        "cive",
        cive,
        CIVE_WEIGHTS[3] - 0.811 * 255.0,
        CIVE_WEIGHTS[3] + (0.441 + 0.385) * 255.0,
        vegetation_high=False,
        bgr_weights=CIVE_WEIGHTS,
        default_floor=5.0,
        default_fixed=0.0,
    )
)
_register(IndexSpec("ndi", ndi, -1.0, 1.0, default_floor=0.02, default_fixed=0.05))
_register(IndexSpec("ndvi", ndvi, -1.0, 1.0, needs_nir=True, default_floor=0.1, default_fixed=0.3))


def compute_index(
    name: str, image_bgr: NDArray[np.uint8], nir: NDArray[np.generic] | None = None
) -> NDArray[np.float32]:
    """Index *name* of an image, in its natural units (see the module table).

    Args:
        name: A registered index name.
        image_bgr: ``(H, W, 3)`` uint8 BGR image.
        nir: ``(H, W)`` NIR channel, required by ``"ndvi"``.

    Raises:
        UnknownNameError: Unknown *name* (the message lists the known ones).
        InputError: Bad image or missing NIR.
    """
    return INDICES.get(name)(image_bgr, nir)


def index_u8(
    name: str, image_bgr: NDArray[np.uint8], nir: NDArray[np.generic] | None = None
) -> NDArray[np.uint8]:
    """Greenness image: index *name* mapped affinely onto ``[0, 255]``, 255 = most vegetation-like.

    The map is :meth:`IndexSpec.to_u8` (the index's full range onto 0–255, flipped for CIVE), rounded
    and saturated. For indices linear in ``B, G, R`` (``exg_rgb``, ``cive``) this is one
    ``cv2.transform`` on the uint8 image (no float image is materialised).

    Args:
        name: A registered index name.
        image_bgr: ``(H, W, 3)`` uint8 BGR image.
        nir: ``(H, W)`` NIR channel, required by ``"ndvi"``.

    Returns:
        ``(H, W)`` uint8.
    """
    spec = index_spec(name)
    a, b0 = spec.u8_gain, spec.u8_offset
    if spec.bgr_weights is not None:
        check_image(image_bgr)
        wb, wg, wr, c = spec.bgr_weights
        m = np.array([[a * wb, a * wg, a * wr, a * c + b0]], dtype=np.float64)
        return cv2.transform(image_bgr, m).reshape(image_bgr.shape[:2])
    value = spec.compute(image_bgr, nir)
    # saturate(|a·v + b|): the map sends the index range onto [0, 255], so the |·| never bites.
    return cv2.convertScaleAbs(value, alpha=a, beta=b0)
