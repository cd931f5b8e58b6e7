"""Hostile simulator parameters: what used to hang (100 s exposure, 100000 × 100000 px, 1 mm plant spacing)
or traceback (an infinite speed) is a one-line ConfigError naming the key, checked before anything renders."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

from rowsight.core.config import from_mapping, load_yaml
from rowsight.core.errors import ConfigError, InputError
from rowsight.sim.topdown import TopDownSimConfig, TopDownSimulator
from rowsight.sim.topdown.simulator import MAX_FRAMES


@pytest.mark.parametrize(
    ("mapping", "fragment"),
    [
        ({"exposure_time_s": 100.0}, "exposure_time_s: expected a finite number in [0, 0.1] s, got 100"),
        ({"width_px": 100_000, "height_px": 100_000}, "width_px: expected a finite number in [16, 8192] px"),
        ({"plant_spacing_m": [0.001, 0.001]}, "plant_spacing_m: expected values that are each a finite number in "
                                              "[0.02, 10] m"),
        ({"speed_range_mps": [0.3, math.inf]}, "speed_range_mps: expected values that are each a finite number"),
        ({"speed_range_mps": [0.0, 0.1]}, "speed_range_mps"),
        ({"frame_rate_hz": math.nan}, "frame_rate_hz: expected a finite number in [0.5, 240] Hz, got nan"),
        ({"camera_height_m": 0.0}, "camera_height_m: expected a finite number in (0, 20] m, got 0.0"),
        ({"weed_density_per_m2": 1e9}, "weed_density_per_m2"),
        ({"beds": 10_000}, "beds: expected a finite number in [1, 20]"),
        ({"fx_px": 1e5, "camera_height_m": 0.5}, "a ground sampling distance"),
        ({"width_px": 8000, "height_px": 8000}, "width_px × height_px at most"),
        ({"fx_px": 100.0, "width_px": 4000}, "a camera footprint of at most 20 m"),
        ({"exposure_time_s": 0.1, "speed_range_mps": [4.0, 5.0]}, "motion blur"),
    ],
)
def test_bad_simulator_values_are_one_line_config_errors(mapping: dict, fragment: str) -> None:
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as exc:
        from_mapping(TopDownSimConfig, mapping, where="sim.yaml")
    assert time.perf_counter() - t0 < 1.0
    msg = str(exc.value)
    assert "\n" not in msg and fragment in msg, msg


def test_the_constructor_refuses_them_too() -> None:
    with pytest.raises(ConfigError, match="speed_range_mps"):
        TopDownSimulator(speed_range_mps=(0.3, math.inf))
    with pytest.raises(ConfigError, match="exposure_time_s"):
        TopDownSimulator(exposure_time_s=100.0)


def test_a_yaml_file_names_file_and_key(tmp_path: Path) -> None:
    p = tmp_path / "sim.yaml"
    p.write_text("exposure_time_s: 1e2\n")  # 1e2: a number, not a string, since core.config.load_yaml
    with pytest.raises(ConfigError, match=rf"^{p}\.exposure_time_s: expected a finite number in \[0, 0\.1\] s"):
        from_mapping(TopDownSimConfig, load_yaml(p), where=str(p))


@pytest.mark.parametrize("frames", [MAX_FRAMES + 1, 10**12, math.inf, "10"])
def test_frame_count_is_bounded(frames: object) -> None:
    sim = TopDownSimulator(width_px=64, height_px=80, fx_px=100.0)
    with pytest.raises(InputError, match="frames"):
        sim.run("straight", seed=0, frames=frames)  # type: ignore[arg-type]


def test_defaults_and_extreme_but_sane_values_still_build() -> None:
    TopDownSimConfig()
    TopDownSimConfig(width_px=1920, height_px=1080, camera_height_m=2.0, fx_px=1500.0, plant_spacing_m=(0.02, 0.05),
                     speed_range_mps=(0.05, 2.0), exposure_time_s=0.02)
