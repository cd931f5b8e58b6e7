"""The ``ms_map/`` folder: an NDVI map of an earlier nadir multispectral pass, read as a :class:`GeoRaster`.

::

    ms_map/ndvi.png   uint16, value = round((ndvi + 1) · 10000), 0 = no data
    ms_map/map.json   {"m_per_px": f, "origin_xy_m": [x, y]}: map-frame (x, y) of the centre of pixel
                      (col 0, row 0); +col = +x_map, +row = -y_map

The map frame is the survey's (GNSS-grade): it is close to, but not exactly, the field frame.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import cv2
import numpy as np

from rowsight.core.config import YamlLimitError, read_text_limited
from rowsight.core.errors import InputError
from rowsight.core.files import write_text_atomic
from rowsight.core.georaster import GeoRaster

NDVI_FILE, META_FILE = "ndvi.png", "map.json"
#: Largest map.json read, bytes; largest map side, pixels.
MAX_META_BYTES, MAX_MAP_SIDE_PX = 64 * 1024, 20_000
#: ``ndvi.png`` value = round((ndvi + NDVI_OFFSET) · NDVI_SCALE); 0 = no data.
NDVI_OFFSET, NDVI_SCALE = 1.0, 10000.0


def _meta(path: Path) -> tuple[float, tuple[float, float]]:
    what = 'a JSON object {"m_per_px": f, "origin_xy_m": [x, y]}'
    try:
        doc = json.loads(read_text_limited(path, MAX_META_BYTES))
    except FileNotFoundError:
        raise InputError(path, what, "no such file") from None
    except YamlLimitError:
        raise InputError(path, f"{what} of at most {MAX_META_BYTES} bytes", "a larger file") from None
    except OSError as exc:
        raise InputError(path, what, exc.strerror or type(exc).__name__) from None
    except json.JSONDecodeError as exc:
        raise InputError(path, f"{what} (valid JSON)", f"a syntax error at line {exc.lineno}") from None
    if not isinstance(doc, Mapping):
        raise InputError(path, what, type(doc).__name__)
    m, o = doc.get("m_per_px"), doc.get("origin_xy_m")
    if not (isinstance(m, int | float) and not isinstance(m, bool) and math.isfinite(m) and 0 < m <= 100):
        raise InputError(path, "'m_per_px': a cell size in (0, 100] metres", repr(m)[:60])
    ok = isinstance(o, list) and len(o) == 2 and all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in o)
    if not ok:
        raise InputError(path, "'origin_xy_m': [x, y] finite metres", repr(o)[:60])
    return float(m), (float(o[0]), float(o[1]))


def read_ms_map(folder: str | Path) -> GeoRaster:
    """Read an ``ms_map/`` folder into a :class:`GeoRaster` of NDVI in the ``map`` frame (NaN = no data).

    Raises:
        InputError: A missing or malformed ``map.json`` or ``ndvi.png`` (not uint16 single-channel, too large),
            one line naming the file.
    """
    f = Path(folder)
    m_per_px, origin = _meta(f / META_FILE)
    png = f / NDVI_FILE
    what = "a uint16 single-channel NDVI image"
    if not png.is_file():
        raise InputError(png, what, "no such file")
    raw = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise InputError(png, what, "a file OpenCV cannot decode")
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise InputError(png, what, f"{raw.dtype} with {1 if raw.ndim == 2 else raw.shape[2]} channel(s)")
    if max(raw.shape) > MAX_MAP_SIDE_PX:
        raise InputError(png, f"a map of at most {MAX_MAP_SIDE_PX} px a side", f"{raw.shape[1]}x{raw.shape[0]} px")
    ndvi = raw.astype(np.float32) / np.float32(NDVI_SCALE) - np.float32(NDVI_OFFSET)
    ndvi[raw == 0] = np.nan
    if np.nanmax(np.abs(ndvi), initial=0.0) > 1.0 + 1e-4:
        raise InputError(png, "NDVI values in [-1, 1] (stored 1..20000)", f"up to {int(raw.max())}")
    return GeoRaster(ndvi, m_per_px, origin, frame="map")


def write_ms_map(folder: str | Path, raster: GeoRaster) -> Path:
    """Write *raster* (NDVI, NaN = no data) as an ``ms_map/`` folder; the same raster gives the same bytes."""
    f = Path(folder)
    f.mkdir(parents=True, exist_ok=True)
    v = np.clip(raster.values.astype(np.float64), -1.0, 1.0)
    q = np.rint((v + NDVI_OFFSET) * NDVI_SCALE)
    q = np.where(np.isfinite(raster.values), np.maximum(q, 1), 0).astype(np.uint16)
    ok, buf = cv2.imencode(".png", q, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise InputError(f / NDVI_FILE, "an NDVI map OpenCV can encode", f"shape {q.shape}")
    (f / NDVI_FILE).write_bytes(buf.tobytes())
    meta = {"m_per_px": raster.m_per_px, "origin_xy_m": [round(raster.origin_xy_m[0], 6),
                                                          round(raster.origin_xy_m[1], 6)]}
    write_text_atomic(f / META_FILE, json.dumps(meta) + "\n", "the map metadata")
    return f


__all__ = ["MAX_MAP_SIDE_PX", "NDVI_OFFSET", "NDVI_SCALE", "read_ms_map", "write_ms_map"]
