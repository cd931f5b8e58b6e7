"""Hostile detector configs and images: values that used to hang (``blur_sigma_px: .inf``, ``open_kernel_px:
100000``) or traceback (``fixed_threshold: .nan``) are one-line ConfigErrors naming the file and key, and a
grey image warns instead of silently giving no detections."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import pytest

from rowsight.core.config import from_mapping, load_yaml
from rowsight.core.errors import ConfigError
from rowsight.core.frame import Frame
from rowsight.detect.crops import CropDetector, CropDetectorConfig
from rowsight.detect.vegetation import VegetationDetector, VegetationDetectorConfig, is_grey


def _from_yaml(tmp_path: Path, text: str, cls: type = VegetationDetectorConfig) -> object:
    p = tmp_path / "detector.yaml"
    p.write_text(text)
    return from_mapping(cls, load_yaml(p), where=str(p))


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("blur_sigma_px: .inf\n", "blur_sigma_px: expected a finite number in [0, 50] px, got inf"),
        ("blur_sigma_px: 1e6\n", "blur_sigma_px: expected a finite number in [0, 50] px, got 1000000.0"),
        ("open_kernel_px: 100000\n", "open_kernel_px: expected a finite number in [0, 255] px, got 100000"),
        ("close_kernel_px: -1\n", "close_kernel_px: expected a finite number in [0, 255] px"),
        ("fixed_threshold: .nan\n", "fixed_threshold: expected a finite number, got nan"),
        ("index_floor: -.inf\n", "index_floor: expected a finite number, got -inf"),
        ("scale: 0\n", "scale: expected a finite number in [0.01, 1], got 0.0"),
        ("min_area_px: .nan\n", "min_area_px: expected a finite number in [0, 1e+09] px²"),
        ("hsv_h_range: [0.1, .nan]\n", "hsv_h_range: expected values that are each a finite number"),
        ("open_kernel_px: three\n", "open_kernel_px: expected an integer, got 'three'"),
    ],
)
def test_bad_detector_yaml_is_one_line_naming_file_and_key(tmp_path: Path, text: str, fragment: str) -> None:
    with pytest.raises(ConfigError) as exc:
        _from_yaml(tmp_path, text)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(tmp_path / "detector.yaml")), msg
    assert fragment in msg, msg


def test_exponent_values_in_yaml_are_numbers(tmp_path: Path) -> None:
    cfg = _from_yaml(tmp_path, "max_area_px: 1e6\nmin_area_px: 6.4e1\n")
    assert isinstance(cfg, VegetationDetectorConfig)
    assert cfg.max_area_px == 1e6 and cfg.min_area_px == 64.0


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"blur_sigma_px": math.inf}, "blur_sigma_px"),
        ({"open_kernel_px": 100_000}, "open_kernel_px"),
        ({"fixed_threshold": math.nan, "threshold_method": "fixed"}, "fixed_threshold"),
        ({"fixed_threshold": 1e9, "threshold_method": "fixed"}, "a value of the 'exg_rgb' index"),
        ({"merge_max_distance_px": math.inf}, "merge_max_distance_px"),
    ],
)
def test_the_constructor_checks_the_same_bounds(kwargs: dict, fragment: str) -> None:
    with pytest.raises(ConfigError, match=fragment):
        VegetationDetector(**kwargs)


def test_crop_detector_bounds(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"detector\.yaml\.min_crop_diameter_m: expected a finite number"):
        _from_yaml(tmp_path, "min_crop_diameter_m: .inf\n", CropDetectorConfig)
    with pytest.raises(ConfigError, match=r"detector\.yaml\.vegetation\.open_kernel_px"):
        _from_yaml(tmp_path, "vegetation: {open_kernel_px: 100000}\n", CropDetectorConfig)
    with pytest.raises(ConfigError, match="relative_min"):
        CropDetector(relative_min=math.nan)


def test_grey_image_gives_a_visible_warning_once(caplog: pytest.LogCaptureFixture) -> None:
    rng = np.random.default_rng(0)
    grey = np.repeat(rng.integers(0, 255, (60, 80, 1), dtype=np.uint8), 3, axis=2)
    assert is_grey(grey)
    det = VegetationDetector()
    with caplog.at_level(logging.WARNING, logger="rowsight.detect.vegetation"):
        for i in range(3):
            assert len(det.detect(Frame(grey, i, i / 30.0, name=f"{i}.png"))) == 0
    warnings = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(warnings) == 1 and "0.png: the image has no colour" in warnings[0]


def test_colour_image_is_not_grey() -> None:
    img = np.zeros((40, 40, 3), np.uint8)
    img[20, 20, 1] = 5  # one pixel off the sample grid still counts
    assert not is_grey(img)
    img[20, 20, 1] = 0
    img[0, 0, 2] = 9
    assert not is_grey(img)
