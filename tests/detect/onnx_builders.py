"""Tiny ONNX models for the ``onnx`` detector's tests: an ``images`` input and constant outputs.

Every output is a ``Constant`` node holding a chosen array; the input is declared (and unused), which ONNX Runtime
accepts. The helpers build the raw YOLO rows from boxes in *input* pixels so that tests state what the network
"sees" and compute by hand what the detector must report in image pixels.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

INPUT_HW = (64, 64)
#: Anchors of the test outputs: well above the channel count, as in real models (8400, 25200).
N_ANCHORS = 12
#: A box ``(cx, cy, w, h)`` in input pixels for tests that need any one.
BOX_DEFAULT = (32.0, 32.0, 32.0, 16.0)


def constant_model(path: Path, outputs: Mapping[str, np.ndarray], *, input_shape: Sequence[int | str] = (1, 3, 64, 64),
                   input_name: str = "images", metadata: Mapping[str, str] | None = None,
                   input_type: int = TensorProto.FLOAT) -> Path:
    """Write a model whose outputs are the given constant arrays (float32); returns *path*."""
    nodes, infos = [], []
    for name, arr in outputs.items():
        a = np.asarray(arr, dtype=np.float32)
        nodes.append(helper.make_node("Constant", [], [name], value=numpy_helper.from_array(a, f"{name}_value")))
        infos.append(helper.make_tensor_value_info(name, TensorProto.FLOAT, list(a.shape)))
    graph = helper.make_graph(nodes, "test", [helper.make_tensor_value_info(input_name, input_type, list(input_shape))],
                              infos)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    for key, value in (metadata or {}).items():
        model.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def names_meta(names: Sequence[str]) -> dict[str, str]:
    """Metadata ``names`` as ultralytics writes it: a Python dict literal."""
    return {"names": repr(dict(enumerate(names)))}


def rows(boxes_cxcywh: Sequence[Sequence[float]], class_scores: Sequence[Sequence[float]], *,
         objectness: Sequence[float] | None = None, coefs: Sequence[Sequence[float]] | None = None,
         n: int = N_ANCHORS) -> np.ndarray:
    """``(n, C)`` prediction rows: the given ones first, zero rows after (score 0: never detected).

    Columns: ``cx, cy, w, h`` (input px), [objectness,] class scores, [mask coefficients].
    """
    parts = [np.asarray(boxes_cxcywh, np.float32).reshape(-1, 4)]
    if objectness is not None:
        parts.append(np.asarray(objectness, np.float32).reshape(-1, 1))
    parts.append(np.asarray(class_scores, np.float32).reshape(len(parts[0]), -1))
    if coefs is not None:
        parts.append(np.asarray(coefs, np.float32).reshape(len(parts[0]), -1))
    given = np.concatenate(parts, axis=1)
    out = np.zeros((n, given.shape[1]), np.float32)
    out[: len(given)] = given
    out[len(given):, 2:4] = 1.0  # valid but scoreless boxes
    return out


def v8_output(pred_rows: np.ndarray) -> np.ndarray:
    """YOLOv8/11 layout ``(1, C, N)`` from ``(N, C)`` rows."""
    return pred_rows.T[None].copy()


def v5_output(pred_rows: np.ndarray) -> np.ndarray:
    """YOLOv5 layout ``(1, N, C)`` from ``(N, C)`` rows."""
    return pred_rows[None].copy()


def v8_model(path: Path, boxes: Sequence[Sequence[float]], scores: Sequence[Sequence[float]],
             names: Sequence[str] | None = None, **kw: object) -> Path:
    """A YOLOv8 detection model with the given predictions (and metadata names when given)."""
    meta = names_meta(names) if names is not None else None
    return constant_model(path, {"output0": v8_output(rows(boxes, scores))}, metadata=meta, **kw)  # type: ignore[arg-type]


def v5_model(path: Path, boxes: Sequence[Sequence[float]], objectness: Sequence[float],
             scores: Sequence[Sequence[float]], names: Sequence[str] | None = None) -> Path:
    """A YOLOv5 detection model with the given predictions."""
    meta = names_meta(names) if names is not None else None
    return constant_model(path, {"output0": v5_output(rows(boxes, scores, objectness=objectness))}, metadata=meta)
