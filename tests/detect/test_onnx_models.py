"""Bad models and names files are one-line ``InputError``s naming the file, what was expected and what came."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from onnx import TensorProto

from rowsight.core.errors import InputError
from rowsight.detect.onnx import OnnxDetector
from rowsight.detect.onnx.model import load_model, parse_names, read_names_file
from tests.detect.onnx_builders import BOX_DEFAULT, constant_model, names_meta, rows, v8_model, v8_output

GOOD = {"output0": v8_output(rows([BOX_DEFAULT], [[0.9, 0.1]]))}  # (1, 6, 12): two classes


def _text(p: Path) -> Path:
    p.write_text("this is not a model\n")
    return p


BAD_MODELS: dict[str, tuple[Callable[[Path], Path], str]] = {
    "missing": (lambda p: p, "no such file"),
    "directory": (lambda p: (p.mkdir(), p)[1], "a directory"),
    "text file": (_text, "an ONNX model that ONNX Runtime can load, got"),
    "rank-3 input": (lambda p: constant_model(p, GOOD, input_shape=(1, 3, 64)), "input 'images' of shape (1, 3, 64)"),
    "1-channel input": (lambda p: constant_model(p, GOOD, input_shape=(1, 1, 64, 64)), "3 channels"),
    "batch of 4": (lambda p: constant_model(p, GOOD, input_shape=(4, 3, 64, 64)), "batch of 1"),
    "int input": (lambda p: constant_model(p, GOOD, input_type=TensorProto.INT32), "float or float16"),
    "output (1, 3, 2)": (lambda p: constant_model(p, {"output0": np.zeros((1, 3, 2))}),
                         "output 'output0' of shape (1, 3, 2)"),
    "names count": (lambda p: constant_model(p, GOOD, metadata=names_meta(["a", "b", "c"])),
                    "3 class scores per prediction (the 3 class names of its metadata)"),
    "bad names": (lambda p: constant_model(p, GOOD, metadata={"names": "{0: 'a', 2: 'b'}"}), "ids [0, 2]"),
    "dynamic size": (lambda p: constant_model(p, GOOD, input_shape=(1, 3, "h", "w")), "input_size"),
    "bad imgsz": (lambda p: constant_model(p, GOOD, input_shape=(1, 3, "h", "w"), metadata={"imgsz": "big"}),
                  "metadata 'imgsz'"),
    "end2end": (lambda p: constant_model(p, GOOD, metadata={"end2end": "True"}), "without built-in NMS"),
}


@pytest.mark.parametrize("case", sorted(BAD_MODELS))
def test_bad_models_are_one_line_input_errors(tmp_path: Path, case: str) -> None:
    make, fragment = BAD_MODELS[case]
    path = make(tmp_path / "model.onnx")
    with pytest.raises(InputError) as exc:
        OnnxDetector(path)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{path}: expected "), msg
    assert fragment in msg, msg


def test_dynamic_input_size_from_metadata_or_the_argument(tmp_path: Path) -> None:
    p = constant_model(tmp_path / "a.onnx", GOOD, input_shape=(1, 3, "h", "w"), metadata={"imgsz": "[64, 64]"})
    assert load_model(p).input_hw == (64, 64)
    q = constant_model(tmp_path / "b.onnx", GOOD, input_shape=("b", 3, "h", "w"))
    assert load_model(q, input_size=64).input_hw == (64, 64)
    assert OnnxDetector(q, input_size=96).model.input_hw == (96, 96)


def test_input_size_must_match_a_fixed_input(tmp_path: Path) -> None:
    p = constant_model(tmp_path / "m.onnx", GOOD)
    with pytest.raises(InputError, match=r"input_size 32x32 to match the model's fixed input, got 64x64"):
        OnnxDetector(p, input_size=32)


def test_names_file_count_mismatch(tmp_path: Path) -> None:
    p = constant_model(tmp_path / "m.onnx", GOOD)
    names = tmp_path / "names.txt"
    names.write_text("carrot\nweed\nlettuce\n")
    with pytest.raises(InputError, match=r"m\.onnx: expected 3 class scores per prediction \(the 3 class names of "
                                         r".*names\.txt\)"):
        OnnxDetector(p, names=names)


@pytest.mark.parametrize(
    ("file_name", "text", "fragment"),
    [
        ("names.yaml", "names: [a, b\n", "valid YAML"),
        ("names.json", "[1, ", "valid JSON"),
        ("names.yaml", "names: {a: b}\n", "names as a list of names or a mapping"),
        ("names.json", "[]", "names as a list"),
        ("names.txt", "\n\n", "names as a list"),
        ("names.yaml", "names: [a, [b]]\n", "the name ['b']"),
    ],
)
def test_bad_names_files(tmp_path: Path, file_name: str, text: str, fragment: str) -> None:
    p = tmp_path / file_name
    p.write_text(text)
    with pytest.raises(InputError) as exc:
        read_names_file(p)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(p)) and fragment in msg, msg


def test_missing_names_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_names_file(tmp_path / "nope.txt")


@pytest.mark.parametrize(
    ("text", "names"),
    [
        ("{0: 'person', 1: 'bicycle'}", ("person", "bicycle")),
        ("['person', 'bicycle']", ("person", "bicycle")),
        ('{"0": "person", "1": "bicycle"}', ("person", "bicycle")),
        ('["person", "bicycle"]', ("person", "bicycle")),
        ("{1: 'bicycle', 0: 'person'}", ("person", "bicycle")),  # ids, not order
    ],
)
def test_metadata_names(text: str, names: tuple[str, ...]) -> None:
    assert parse_names(text, "m.onnx") == names


@pytest.mark.parametrize("text", ["not a literal", "{'a': 'b'}", "42", "{0: 'a', 1: 'a', 3: 'c'}"])
def test_bad_metadata_names(text: str) -> None:
    with pytest.raises(InputError, match=r"^m\.onnx: expected metadata 'names'"):
        parse_names(text, "m.onnx")


def test_v8_model_helper_round_trips(tmp_path: Path) -> None:
    # the builders themselves: what goes in comes out of ONNX Runtime unchanged
    m = load_model(v8_model(tmp_path / "m.onnx", [BOX_DEFAULT], [[0.9, 0.1]], names=["a", "b"]))
    out = m.run(np.zeros((1, 3, 64, 64), np.float32))
    np.testing.assert_array_equal(out[0], GOOD["output0"])
