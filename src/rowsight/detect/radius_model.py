"""A learned correction of the canopy radius: the ratio ``R_true / R`` from the outline's shape and view.

The characterizer's radius (:mod:`rowsight.detect.characterize_frame`) is a fixed blend of three outline
statistics (the farthest clear tip, half the largest tip-to-tip distance, the 90th percentile of the sectors'
tips). Its error is not noise alone: it grows with the pixel footprint (plants far up a tilted view are measured
with 2–3 mm pixels) and it depends on how the statistics disagree (a plant whose longest leaf stands alone has
its farthest tip well beyond its 90th percentile). A small gradient-boosted regression, trained on simulated
strips where the true radius is exact (``rowsight train radius``), maps dimensionless features of each plant to
the ratio ``R_true / R``; the characterizer multiplies the radius and its 1-sigma by it.

Every feature but R itself is a ratio or an angle, so the model sees no camera height, pitch or lens directly
(a pixel footprint counts as its share of the radius). R is there because the shape of a rosette changes with
its size (a small cabbage has fewer, rounder leaves; on the tuning seeds it cut the error by another 5 %): the
correction is therefore one for cabbage-like rosettes, and a crop of another shape wants a model trained on
its own simulated or measured plants (``rowsight train radius``) or ``radius_model: none``.

==============  ==================================================================================
``r_vis``       farthest clear sector tip / R
``feret``       half the largest tip-to-tip distance / R
``q90``         90th percentile of the sector tips / R
``r_all``       farthest sector tip, occluded ones included / R
``r_fit``       radius of the circle fitted to the sector tips / R
``occluded``    share of the sectors whose tip is hidden by a nearer plant or the border (0–1)
``footprint``   mean metric footprint of an outline pixel / R
``cos_view``    mean cosine between the outline pixels' rays and the vertical (1: straight down)
``height``      canopy top above the soil / R (from depth)
``centre_sd``   1-sigma of the fitted centre / R
``sectors``     share of the angular sectors that hold an outline tip (0–1)
``radius_m``    R itself, metres
==============  ==================================================================================

The ratio is clipped to ``[1 − max_change, 1 + max_change]`` (the model's metadata; 0.1 for the shipped one),
so a plant unlike anything the model was trained on moves by at most that much. Only plants measured with depth
are corrected (the model is trained on them): without depth the height feature is unknown and the ratio is 1.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.core.runtime import cpu_session, packaged_file

#: The features, in the model's input order (module docstring).
RADIUS_FEATURES = ("r_vis", "feret", "q90", "r_all", "r_fit", "occluded", "footprint", "cos_view", "height",
                   "centre_sd", "sectors", "radius_m")
#: The shipped model inside the ``rowsight`` package.
SHIPPED_RADIUS_MODEL = ("models", "radius.onnx")


def shipped_radius_model() -> Path | None:
    """``rowsight/models/radius.onnx`` in the installed package (``None`` when it is not installed)."""
    return packaged_file("rowsight", *SHIPPED_RADIUS_MODEL)


def radius_features(radius_m: NDArray[np.float64], parts: dict[str, NDArray[np.float64]]) -> NDArray[np.float32]:
    """``(P, F)`` float32 features (:data:`RADIUS_FEATURES`) of ``P`` plants.

    Args:
        radius_m: ``(P,)`` the characterizer's radius, metres.
        parts: ``(P,)`` arrays: ``r_vis``, ``feret``, ``q90``, ``r_all``, ``r_fit``, ``footprint``, ``height``,
            ``centre_sd`` (metres), ``occluded``, ``sectors`` (shares) and ``cos_view``. NaN where unknown.
    """
    r = np.maximum(np.asarray(radius_m, dtype=np.float64), 1e-9)
    rel = {"r_vis", "feret", "q90", "r_all", "r_fit", "footprint", "height", "centre_sd"}
    cols = [r if k == "radius_m" else np.asarray(parts[k], dtype=np.float64) / r if k in rel
            else np.asarray(parts[k], dtype=np.float64) for k in RADIUS_FEATURES]
    return np.column_stack(cols).astype(np.float32) if len(r) else np.zeros((0, len(RADIUS_FEATURES)), np.float32)


@dataclass(frozen=True)
class RadiusModelInfo:
    """The metadata beside a radius model (``radius.json``): its features, clip and provenance."""

    features: tuple[str, ...]
    max_change: float
    meta: dict[str, Any]


def read_radius_info(model: Path) -> RadiusModelInfo:
    """The metadata JSON beside *model* (``.json`` for ``.onnx``).

    Raises:
        InputError: A missing or malformed file, or features this rowsight does not compute.
    """
    path = model.with_suffix(".json")
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(path, "the radius model's metadata JSON", type(exc).__name__) from None
    feats = tuple(meta.get("features", ()))
    if feats != RADIUS_FEATURES:
        raise InputError(path, f"features {list(RADIUS_FEATURES)}", str(list(feats)))
    change = meta.get("max_change")
    if not isinstance(change, int | float) or not 0 <= change < 1:
        raise InputError(path, "max_change in [0, 1)", repr(change))
    return RadiusModelInfo(feats, float(change), meta)


class RadiusModel:
    """The learned radius ratio (ONNX Runtime, one thread).

    Args:
        path: The ``.onnx`` model (its ``.json`` metadata beside it); ``None``: the shipped one.

    Raises:
        InputError: No model there (or none shipped), or one ONNX Runtime cannot load, or bad metadata.
    """

    def __init__(self, path: str | Path | None = None) -> None:
        p = Path(path) if path is not None else shipped_radius_model()
        if p is None or not p.is_file():
            raise InputError(p if p is not None else "radius model", "a radius model (.onnx)",
                             "no file (train one: rowsight train radius --out radius.onnx)")
        self.path = p
        self.info = read_radius_info(p)
        self._session = cpu_session(p, 1)
        self._input = self._session.get_inputs()[0].name

    def __repr__(self) -> str:
        return f"RadiusModel({str(self.path)!r}, max_change={self.info.max_change})"

    def ratio(self, features: NDArray[np.float32]) -> NDArray[np.float64]:
        """``(P,)`` clipped ratio ``R_true / R`` for ``(P, F)`` features; 1 for rows with a non-finite feature."""
        x = np.asarray(features, dtype=np.float32)
        out = np.ones(len(x))
        ok = np.isfinite(x).all(axis=1) if len(x) else np.zeros(0, bool)
        if ok.any():
            pred = self._session.run(None, {self._input: np.ascontiguousarray(x[ok])})[0]
            out[ok] = np.asarray(pred, dtype=np.float64).reshape(-1)
        c = self.info.max_change
        return np.clip(np.where(np.isfinite(out), out, 1.0), 1.0 - c, 1.0 + c)


__all__ = ["RADIUS_FEATURES", "RadiusModel", "RadiusModelInfo", "radius_features", "read_radius_info",
           "shipped_radius_model"]
