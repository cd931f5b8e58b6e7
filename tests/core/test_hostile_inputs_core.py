"""Hostile inputs to the core layer: YAML bombs and limits, numbers PyYAML reads as strings, declared bounds,
and cameras that cannot see the ground. Each must give one line (a ConfigError or CalibrationError naming the
file or key, what was expected and what came), never a hang or a traceback from deep inside."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from rowsight.core.camera import Camera, CameraIntrinsics
from rowsight.core.config import (
    MAX_YAML_BYTES,
    bounded,
    check_fields,
    from_mapping,
    load_yaml,
    parse_yaml,
    short_repr,
)
from rowsight.core.errors import CalibrationError, ConfigError, InputError
from rowsight.core.transforms import Transform3D


def _bomb(levels: int = 9, key: str = "image_width") -> str:
    """A "billion laughs" document: 9 aliases of 9 aliases of … (9**levels leaves)."""
    lines = ["l0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i in range(1, levels):
        refs = ", ".join([f"*l{i - 1}"] * 9)
        lines.append(f"l{i}: &l{i} [{refs}]")
    lines.append(f"{key}: *l{levels - 1}")
    return "\n".join(lines) + "\n"


def _one_line(exc: BaseException) -> str:
    msg = str(exc)
    assert "\n" not in msg and len(msg) < 400, msg
    return msg


# ------------------------------------------------------------------------------------------------- YAML limits
def test_yaml_bomb_is_refused_quickly_naming_the_file(tmp_path: Path) -> None:
    p = tmp_path / "calib.yaml"
    p.write_text(_bomb())
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as exc:
        load_yaml(p)
    assert time.perf_counter() - t0 < 5.0
    msg = _one_line(exc.value)
    assert msg.startswith(f"{p}: expected a YAML document") and "alias" in msg


def test_small_aliases_still_work(tmp_path: Path) -> None:
    p = tmp_path / "ok.yaml"
    p.write_text("base: &b {gate_m: 0.05}\ntracker: {fieldmap: {association: *b}}\n")
    assert load_yaml(p)["tracker"]["fieldmap"]["association"] == {"gate_m": 0.05}


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("a: &a [*a]\n", "recursive alias"),
        ("a: " + "[" * 50_000 + "\n", None),  # nested too deeply: a limit or a syntax error, never a traceback
    ],
    ids=["recursive", "deep"],
)
def test_recursive_and_deep_yaml_are_one_line_errors(tmp_path: Path, text: str, fragment: str | None) -> None:
    p = tmp_path / "c.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_yaml(p)
    msg = _one_line(exc.value)
    assert msg.startswith(str(p))
    if fragment:
        assert fragment in msg


def test_oversized_yaml_file_is_refused_without_reading_it_whole(tmp_path: Path) -> None:
    p = tmp_path / "big.yaml"
    p.write_text("a: 1\n" + "#" * (MAX_YAML_BYTES + 10) + "\n")
    with pytest.raises(ConfigError, match=r"big\.yaml: expected a YAML document of at most .* got more than"):
        load_yaml(p)


def test_exponent_floats_read_as_numbers() -> None:
    # PyYAML follows YAML 1.1: "1e6" and "1.0e6" (no sign in the exponent) used to be strings
    doc = parse_yaml("a: 1e6\nb: 1.5e3\nc: -2E-3\nd: .5e2\ne: 1.0\nf: 12\ng: 1e\nh: e5\ni: '1e6'\n")
    assert doc == {"a": 1e6, "b": 1500.0, "c": -0.002, "d": 50.0, "e": 1.0, "f": 12, "g": "1e", "h": "e5",
                   "i": "1e6"}


# ------------------------------------------------------------------------------------- types and declared bounds
@dataclass(frozen=True)
class _Knobs:
    sigma_px: float = bounded(1.0, ge=0.0, le=50.0, unit="px")
    kernel_px: int = bounded(3, ge=0, le=255, unit="px")
    pair: tuple[float, float] = bounded((0.1, 0.2), gt=0.0, le=1.0)
    limit: float | None = bounded(None, gt=0.0)
    gain: float = 1.0  # no bounds: finite only

    def __post_init__(self) -> None:
        check_fields(self)


def test_numeric_strings_and_integral_floats_are_coerced() -> None:
    k = from_mapping(_Knobs, {"sigma_px": "1e1", "kernel_px": 1e2, "gain": "2.5", "limit": "3"})
    assert (k.sigma_px, k.kernel_px, k.gain, k.limit) == (10.0, 100, 2.5, 3.0)
    assert isinstance(k.kernel_px, int)


@pytest.mark.parametrize(
    ("mapping", "fragment"),
    [
        ({"sigma_px": math.inf}, "f.yaml.sigma_px: expected a finite number in [0, 50] px, got inf"),
        ({"sigma_px": math.nan}, "f.yaml.sigma_px: expected a finite number in [0, 50] px, got nan"),
        ({"kernel_px": 100_000}, "f.yaml.kernel_px: expected a finite number in [0, 255] px, got 100000"),
        ({"kernel_px": 2.5}, "f.yaml.kernel_px: expected an integer, got 2.5"),
        ({"pair": [0.5, 2.0]}, "f.yaml.pair: expected values that are each a finite number in (0, 1]"),
        ({"limit": 0.0}, "f.yaml.limit: expected a finite number > 0, got 0.0"),
        ({"gain": "fast"}, "f.yaml.gain: expected a number, got 'fast'"),
        ({"gain": math.nan}, "f.yaml.gain: expected a finite number, got nan"),
        ({"gain": [[1, 2]] * 1000}, "f.yaml.gain: expected a number, got [[1, 2], [1, 2],"),
    ],
)
def test_bad_values_name_file_key_expectation_and_value(mapping: dict, fragment: str) -> None:
    with pytest.raises(ConfigError) as exc:
        from_mapping(_Knobs, mapping, where="f.yaml")
    assert fragment in _one_line(exc.value)


def test_bounds_apply_when_built_in_python_too() -> None:
    with pytest.raises(ConfigError, match=r"_Knobs\.sigma_px: expected a finite number in \[0, 50\] px, got inf"):
        _Knobs(sigma_px=math.inf)


def test_a_mapping_is_required() -> None:
    with pytest.raises(ConfigError, match=r"f\.yaml: expected a mapping, got"):
        from_mapping(_Knobs, [1, 2], where="f.yaml")  # type: ignore[arg-type]


def test_short_repr_cuts_huge_values() -> None:
    nested: list = []
    for _ in range(200):
        nested = [nested] * 9
    assert len(short_repr(nested)) < 200


# ---------------------------------------------------------------------------------------------------- camera
INTR = CameraIntrinsics(640, 480, 500.0, 500.0, 319.5, 239.5)
R_NADIR = Camera.nadir().T_robot_camera.R
R_FORWARD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # looking at the horizon


def _pitched(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]) @ R_FORWARD


@pytest.mark.parametrize(
    ("R", "z", "fragment"),
    [
        (R_NADIR, 0.0, "a camera above the ground (T_robot_camera z in (0, 100] m), got z = 0 m (on or below"),
        (R_NADIR, -0.5, "got z = -0.5 m (on or below the ground)"),
        (R_NADIR, 1e6, "implausibly high"),
        (R_FORWARD, 1.0, "a camera looking down (optical axis at least 15° below the horizon"),
        (_pitched(5.0), 1.0, "got 5.0°"),
        (np.eye(3), 1.0, "got -90.0°"),  # looking up at the sky
    ],
    ids=["height 0", "below ground", "too high", "horizontal", "5 degrees", "looking up"],
)
def test_camera_that_cannot_see_the_ground_is_refused(R: np.ndarray, z: float, fragment: str) -> None:
    with pytest.raises(CalibrationError) as exc:
        Camera(INTR, Transform3D(R, [0.0, 0.0, z]))
    assert fragment in _one_line(exc.value)


def test_nadir_and_oblique_cameras_are_accepted() -> None:
    Camera(INTR, Transform3D(_pitched(30.0), [0.0, 0.0, 1.2]))
    cam = Camera.nadir(height_m=0.8)
    assert cam.metres_per_pixel() > 0


@pytest.mark.parametrize("height_m", [0.0, -1.0, math.nan])
def test_nadir_height_zero_is_a_calibration_error_not_a_linalg_error(height_m: float) -> None:
    with pytest.raises(CalibrationError, match=r"camera height|above the ground"):
        Camera.nadir(height_m=height_m)


@pytest.mark.parametrize("width", [0, -3, 2.5, math.nan, 10**9, True, "640"])
def test_intrinsics_refuse_bad_sizes(width: object) -> None:
    with pytest.raises(InputError, match="width_px: a positive integer"):
        CameraIntrinsics(width, 480, 500.0, 500.0, 319.5, 239.5)  # type: ignore[arg-type]


def test_check_image_size() -> None:
    cam = Camera.nadir(width_px=640, height_px=480, fx_px=500.0)
    assert cam.check_image_size(640, 480) is None
    with pytest.raises(CalibrationError) as exc:
        cam.check_image_size(810, 1080, "seq/img1")
    assert _one_line(exc.value) == (
        "seq/img1: expected images of the calibrated size 640x480 px (or the same aspect ratio), got 810x1080 px images"
    )
    warning = cam.check_image_size(1280, 960, "seq/img1")
    assert warning is not None and "640x480" in warning and "1280x960" in warning and "\n" not in warning
    scaled = cam.scaled_to(1280, 960)
    assert scaled.intrinsics.size == (1280, 960)
    assert scaled.metres_per_pixel() == pytest.approx(cam.metres_per_pixel() / 2)
    with pytest.raises(CalibrationError):
        cam.scaled_to(480, 640)  # width and height swapped
