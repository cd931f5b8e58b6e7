"""TopDownSimConfig: loadable from a mapping, mirrors the constructor, rejects bad values."""

from __future__ import annotations

import pytest

from rowsight.core.config import config_defaults, constructor_defaults, from_mapping, to_mapping
from rowsight.core.errors import ConfigError, InputError
from rowsight.sim.registry import SIMULATORS
from rowsight.sim.topdown import TopDownSimConfig, TopDownSimulator


def test_config_mirrors_the_constructor() -> None:
    ctor = constructor_defaults(TopDownSimulator)
    conf = config_defaults(TopDownSimConfig)
    assert list(ctor) == list(conf)
    assert ctor == conf


def test_config_loads_from_a_mapping_and_builds_the_simulator() -> None:
    cfg = from_mapping(
        TopDownSimConfig,
        {"crop": "cabbage", "speed_range_mps": [0.3, 0.5], "beds": 2, "weed_density_per_m2": 10},
    )
    assert cfg.crop == "cabbage" and cfg.speed_range_mps == (0.3, 0.5) and cfg.weed_density_per_m2 == 10.0
    sim = SIMULATORS.build("topdown", cfg)
    assert sim.config == cfg
    assert len(cfg.layout.rows_y_m) == 4
    assert from_mapping(TopDownSimConfig, to_mapping(cfg)) == cfg
    look = from_mapping(
        TopDownSimConfig,
        {"crop": "spinach", "soil_dry_bgr": [40, 45, 54], "soil_moisture": 0.9, "leaf_hue_shift_deg": -10},
    )
    assert look.soil_dry_bgr == (40.0, 45.0, 54.0) and look.crop == "spinach"
    assert SIMULATORS.build("topdown", look).config == look


def test_default_camera_has_the_lettucemot_footprint() -> None:
    cam = TopDownSimConfig().camera()
    fp = cam.footprint_robot_m()
    assert fp[:, 1].max() - fp[:, 1].min() == pytest.approx(0.95, abs=0.01)
    assert fp[:, 0].max() - fp[:, 0].min() == pytest.approx(1.27, abs=0.01)


@pytest.mark.parametrize(
    "mapping",
    [
        {"crop": "tomato"},
        {"speed_range_mps": [0.5, 0.3]},
        {"width_px": 0},
        {"growth_stage": 5.0},
        {"missing_rate": 1.0},
        {"noise_sigma": -1.0},
        {"unknown_key": 1},
        {"crop": "redleaf"},
        {"leaf_hue_shift_deg": 60.0},
        {"plant_size_scale": 0.0},
        {"leaf_count_scale": -1.0},
        {"leaf_value_scale": float("nan")},
        {"soil_dry_bgr": [300.0, 0.0, 0.0]},
        {"soil_moist_bgr": [10.0, 20.0]},
        {"soil_moisture": 1.5},
        {"soil_clod_size_m": 0.0},
        {"stone_density_per_m2": 1000.0},
        {"stone_size_scale": 0.0},
        {"soil_ridges": 0.8},
        {"plant_shadow_strength": 1.5},
        {"white_balance_spread": -0.1},
    ],
)
def test_bad_values_are_config_errors(mapping: dict) -> None:
    with pytest.raises(ConfigError):
        from_mapping(TopDownSimConfig, mapping)


@pytest.mark.parametrize(("seed", "frames"), [(-1, None), (1.5, None), (0, 0)])
def test_bad_run_arguments(seed: object, frames: object) -> None:
    with pytest.raises(InputError):
        TopDownSimulator(width_px=64, height_px=80, fx_px=100.0).run("straight", seed=seed, frames=frames)  # type: ignore[arg-type]
