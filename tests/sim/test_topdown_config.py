"""TopDownSimConfig: loadable from a mapping, mirrors the constructor, rejects bad values."""

from __future__ import annotations

import pytest

from rowsight.core.config import config_defaults, constructor_defaults, from_mapping, to_mapping
from rowsight.core.errors import ConfigError, InputError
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
    sim = TopDownSimulator.from_config(cfg)
    assert sim.config == cfg
    assert len(cfg.layout.rows_y_m) == 4
    assert from_mapping(TopDownSimConfig, to_mapping(cfg)) == cfg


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
    ],
)
def test_bad_values_are_config_errors(mapping: dict) -> None:
    with pytest.raises(ConfigError):
        from_mapping(TopDownSimConfig, mapping)


@pytest.mark.parametrize(("seed", "frames"), [(-1, None), (1.5, None), (0, 0)])
def test_bad_run_arguments(seed: object, frames: object) -> None:
    with pytest.raises(InputError):
        TopDownSimulator(width_px=64, height_px=80, fx_px=100.0).run("straight", seed=seed, frames=frames)  # type: ignore[arg-type]
