"""The fertilize configuration: shipped YAML in step with the dataclasses, unknown keys refused."""

from __future__ import annotations

from pathlib import Path

import pytest

from rowsight.apps.fertilize_config import (
    SECTIONS,
    SHIPPED_FERTILIZE_CONFIG,
    FertilizeSettings,
    load_fertilize_settings,
    render_fertilize_yaml,
)
from rowsight.core.config import to_mapping
from rowsight.core.errors import ConfigError


def test_shipped_yaml_is_the_generated_one() -> None:
    assert SHIPPED_FERTILIZE_CONFIG.read_text() == render_fertilize_yaml(), (
        "regenerate: python -m rowsight.apps.fertilize_config > src/rowsight/configs/fertilize.yaml")


def test_shipped_yaml_loads_to_the_defaults() -> None:
    s = load_fertilize_settings(SHIPPED_FERTILIZE_CONFIG)
    d = FertilizeSettings()
    for name in SECTIONS:
        assert to_mapping(getattr(s, name)) == to_mapping(getattr(d, name))


@pytest.mark.parametrize(("text", "match"), [
    ("nozzle: {}\n", "unknown section 'nozzle'"),
    ("fertilize: {flow: 3}\n", "flow"),
    ("run: {ndvi_source: guess}\n", "ndvi_source"),
    ("fertilize: {dose_ml_per_m2: -1}\n", "dose_ml_per_m2"),
    ("map: [1, 2]\n", "mapping under 'map'"),
])
def test_bad_files_are_refused_with_the_key(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "f.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_fertilize_settings(p)


def test_a_partial_file_changes_only_its_keys(tmp_path: Path) -> None:
    p = tmp_path / "f.yaml"
    p.write_text("fertilize: {order: optimised}\nrun: {ndvi_source: bands}\n")
    s = load_fertilize_settings(p)
    assert s.fertilize.order == "optimised" and s.run.ndvi_source == "bands"
    assert s.characterizer == FertilizeSettings().characterizer
