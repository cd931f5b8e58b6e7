"""The leaf/ground/sky superpixel classifier, run through ONNX Runtime.

A Random Forest (scikit-learn, trained by ``rowsight train leaf``: :mod:`rowsight.train.leaf`) exported with
skl2onnx. The model carries its contract in its metadata (key ``rowsight``, JSON): ``kind`` (:data:`KIND`),
``classes`` (class names in the column order of its probabilities, a subset of :data:`CLASSES`), the feature
``channels`` and ``stats`` (:mod:`rowsight.nav.obstruction_features`) and ``features`` (the column names they
give, checked), the superpixel settings it was trained with and its provenance. Running it needs ONNX Runtime
only; ``onnxruntime`` is imported when a model is loaded, so importing rowsight never loads it.

Two models are shipped (:func:`shipped_model` picks one): ``rowsight/models/leaf_rf_fastslic.onnx``, trained on
Fast-SLIC superpixels (used where fast-slic is installed: it is the one that is both accurate and fast), and
``rowsight/models/leaf_rf.onnx``, trained on scikit-image SLIC superpixels at a lower resolution (works on
every install).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.core.runtime import cpu_session, packaged_file
from rowsight.nav.obstruction_features import feature_names

#: ``kind`` in a leaf-obstruction model's metadata.
KIND = "leaf_obstruction"
#: Classes a model may predict, by id: the paper's three (sky, ground, leaf: every plant part, stalks too) and
#: *obstacle*, anything that is neither plant, ground nor sky (a crate, a lodged stalk across the corridor):
#: what makes a corridor blocked.
CLASSES = ("sky", "ground", "leaf", "obstacle")
#: Class id (:data:`CLASSES`) of each corridor-simulator label id 0 … 5 (sky, soil, stalk, leaf, weed,
#: obstacle): sky → sky, soil → ground, every plant part → leaf (the paper's "leaf"; weeds too: the robot drives
#: over them), obstacle → obstacle. Training labels and the segmentation network's classes map through it.
SIM_LABEL_CLASS = np.array([0, 1, 2, 2, 2, 3], np.uint8)
#: The paper's class of each of :data:`CLASSES` (obstacles have none: -1).
PAPER_CLASS = (0, 1, 2, -1)
PAPER_NAMES = ("sky", "ground", "leaf")
#: The shipped models inside the ``rowsight`` package: scikit-image superpixels (any install) and Fast-SLIC.
SHIPPED_MODEL = ("models", "leaf_rf.onnx")
SHIPPED_FAST_SLIC_MODEL = ("models", "leaf_rf_fastslic.onnx")


def fast_slic_available() -> bool:
    """Whether the optional ``fast_slic`` package can be imported."""
    import importlib.util

    return importlib.util.find_spec("fast_slic") is not None


def shipped_model() -> Path | None:
    """The shipped model to use: the Fast-SLIC one where fast-slic is installed, else the scikit-image one
    (``None`` when neither is installed as a plain file)."""
    fast = packaged_file("rowsight", *SHIPPED_FAST_SLIC_MODEL) if fast_slic_available() else None
    return fast or packaged_file("rowsight", *SHIPPED_MODEL)


@dataclass(frozen=True)
class LeafModelInfo:
    """A leaf-obstruction model's metadata.

    Attributes:
        classes: Class names in probability-column order (a subset of :data:`CLASSES`).
        channels: Feature channels it was trained on.
        stats: Feature statistics it was trained on.
        features: Column names (``feature_names(channels, stats)``).
        trained_with: The :class:`~rowsight.nav.obstruction_features.Segmentation` of its training (fields).
        provenance: Where it came from (command, seeds, accuracy).
    """

    classes: tuple[str, ...]
    channels: tuple[str, ...]
    stats: tuple[str, ...]
    features: tuple[str, ...]
    trained_with: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """The metadata document (what :func:`parse_info` reads)."""
        return {"kind": KIND, "classes": list(self.classes), "channels": list(self.channels),
                "stats": list(self.stats), "features": list(self.features), "trained_with": self.trained_with,
                "provenance": self.provenance}


def parse_info(source: Path | str, raw: str | None) -> LeafModelInfo:
    """The :class:`LeafModelInfo` of the metadata JSON *raw*.

    Raises:
        InputError: Not a leaf-obstruction model's metadata, unknown classes, or features that do not match
            its channels and statistics.
    """
    expected = f"metadata 'rowsight' (JSON) with kind {KIND!r}, classes, channels, stats and features"
    try:
        doc = json.loads(raw) if raw else None
        if not isinstance(doc, dict) or doc.get("kind") != KIND:
            raise ValueError("not a leaf-obstruction model")
        info = LeafModelInfo(tuple(map(str, doc["classes"])), tuple(map(str, doc["channels"])),
                             tuple(map(str, doc["stats"])), tuple(map(str, doc["features"])),
                             dict(doc.get("trained_with") or {}), dict(doc.get("provenance") or {}))
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(source, expected, f"{(raw or 'none')[:60]!r} ({exc})") from None
    if not info.classes or not set(info.classes) <= set(CLASSES) or len(set(info.classes)) != len(info.classes):
        raise InputError(source, f"classes among {', '.join(CLASSES)}", repr(list(info.classes)))
    if feature_names(info.channels, info.stats) != info.features:
        raise InputError(source, "features matching its channels and stats (this rowsight's feature names)",
                         f"{len(info.features)} other columns: retrain it with rowsight train leaf")
    return info


class LeafClassifier:
    """Class probabilities of superpixel feature rows, through ONNX Runtime.

    Args:
        model: The ``.onnx`` model (``None``: the shipped one).
        threads: ONNX Runtime intra-op threads.

    Attributes:
        path: The model file.
        info: Its :class:`LeafModelInfo`.
        class_ids: ``(C,)`` id in :data:`CLASSES` of each probability column.

    Raises:
        InputError: No model installed, an unloadable file, or metadata that is not a leaf model's.
    """

    def __init__(self, model: str | Path | None = None, threads: int = 1) -> None:
        path = shipped_model() if model is None else Path(model)
        if path is None:
            raise InputError(Path("rowsight/models/leaf_rf.onnx"), "the shipped leaf-obstruction model",
                             "none installed: pass one (rowsight train leaf writes it)")
        if not path.is_file():
            raise InputError(path, "a leaf-obstruction model .onnx file", "no such file")
        self.path = path
        self._session = cpu_session(path, threads)
        self.info = parse_info(path, dict(self._session.get_modelmeta().custom_metadata_map).get("rowsight"))
        self.class_ids = np.array([CLASSES.index(c) for c in self.info.classes], np.int64)
        prob = [o for o in self._session.get_outputs() if len(o.shape or ()) == 2]
        if not prob:
            raise InputError(path, "an output of class probabilities (N, C)",
                             f"outputs {[o.name for o in self._session.get_outputs()]}")
        self._input = self._session.get_inputs()[0].name
        self._output = prob[-1].name

    def __repr__(self) -> str:
        return f"LeafClassifier({self.path.name}: {', '.join(self.info.classes)})"

    def probabilities(self, values: NDArray[np.float32]) -> NDArray[np.float32]:
        """``(N, C)`` probabilities (columns: :attr:`info.classes <LeafModelInfo.classes>`) of feature rows
        ``(N, F)``."""
        if not len(values):
            return np.zeros((0, len(self.class_ids)), np.float32)
        if values.shape[1] != len(self.info.features):
            raise InputError(self.path, f"{len(self.info.features)} feature columns", str(values.shape[1]))
        out = self._session.run([self._output], {self._input: np.ascontiguousarray(values, np.float32)})[0]
        return np.asarray(out, np.float32).reshape(len(values), len(self.class_ids))


__all__ = ["CLASSES", "KIND", "PAPER_CLASS", "PAPER_NAMES", "SHIPPED_FAST_SLIC_MODEL", "SHIPPED_MODEL",
           "SIM_LABEL_CLASS", "LeafClassifier", "LeafModelInfo", "fast_slic_available", "parse_info", "shipped_model"]
