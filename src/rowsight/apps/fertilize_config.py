"""The fertilize app's configuration file: ``characterizer:``, ``fertilize:``, ``map:`` and ``run:`` sections.

``configs/fertilize.yaml`` lists every key with its default; it is generated from the dataclasses
(``python -m rowsight.apps.fertilize_config > src/rowsight/configs/fertilize.yaml``) and
``tests/apps/test_fertilize_config.py`` keeps the two in step. A user file may list only the keys it changes;
unknown sections and keys are refused with the known ones listed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from rowsight.act.fertilize import FertilizeConfig
from rowsight.core.config import bounded, check_fields, load_sections, to_mapping
from rowsight.core.errors import ConfigError
from rowsight.detect.characterize import CharacterizerConfig
from rowsight.track.metric_map import PlantMapConfig

SHIPPED_FERTILIZE_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "fertilize.yaml"


@dataclass(frozen=True)
class FertilizeRunConfig:
    """How the app runs the stops.

    Attributes:
        ndvi_source: ``bands`` (this pass's red and NIR), ``map`` (the earlier multispectral pass registered
            to the plants, as paper 001 decides) or ``auto`` (this pass's bands where the frame has them —
            today's measurement of the plant — else the registered map). A plant with no NDVI from the chosen
            source is not fertilized ("no NDVI"), never guessed.
        min_plants_to_register: Plants the run must have mapped before the earlier pass's map is registered
            to them (more: a later but surer registration).
        canopy_top_without_depth_m: Without depth the canopy's height is unknown: the nozzle's clearance is
            then planned above this canopy top (metres above the soil; the tallest plant you expect). ``null``
            (the default): plants without a measured height are not fertilized ("canopy height unknown").
        reach_margin_m: A plant is planned at a stop when its centre is within the arm's reach plus this of
            the reach centre (farther ones wait for a later stop; metres).
    """

    ndvi_source: Literal["auto", "bands", "map"] = "auto"
    min_plants_to_register: int = bounded(6, ge=3, le=10000)
    canopy_top_without_depth_m: float | None = None
    reach_margin_m: float = bounded(0.0, ge=0.0, le=1.0, unit="m")

    def __post_init__(self) -> None:
        check_fields(self, "run")
        if self.ndvi_source not in ("auto", "bands", "map"):
            raise ConfigError(f"run: expected ndvi_source auto, bands or map, got {self.ndvi_source!r}")
        h = self.canopy_top_without_depth_m
        if h is not None and not 0.0 < float(h) <= 2.0:
            raise ConfigError(f"run: expected canopy_top_without_depth_m in (0, 2] m or null, got {h!r}")


SECTIONS: dict[str, type] = {"characterizer": CharacterizerConfig, "fertilize": FertilizeConfig,
                             "map": PlantMapConfig, "run": FertilizeRunConfig}


@dataclass(frozen=True)
class FertilizeSettings:
    """The components' configurations (one per section)."""

    characterizer: CharacterizerConfig = field(default_factory=CharacterizerConfig)
    fertilize: FertilizeConfig = field(default_factory=FertilizeConfig)
    map: PlantMapConfig = field(default_factory=PlantMapConfig)
    run: FertilizeRunConfig = field(default_factory=FertilizeRunConfig)


def load_fertilize_settings(path: str | Path | None) -> FertilizeSettings:
    """Read a fertilize YAML file (``None``: the defaults).

    Raises:
        ConfigError: Unreadable YAML, an unknown section or key, a value out of its bounds (one line).
    """
    if path is None:
        return FertilizeSettings()
    parts, _ = load_sections(path, SECTIONS)
    return FertilizeSettings(**parts)


def render_fertilize_yaml() -> str:
    """The text of ``configs/fertilize.yaml``, generated from the dataclasses."""
    import yaml

    class _Dumper(yaml.SafeDumper):
        pass

    _Dumper.add_representer(list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))
    _Dumper.add_representer(tuple, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", list(v),
                                                                     flow_style=True))
    header = (
        "# rowsight fertilize configuration (rowsight fertilize SOURCE --config FILE): every key and its default.\n"
        "# characterizer: detection and characterisation through the tilted camera\n"
        "#   (rowsight.detect.characterize.CharacterizerConfig); fertilize: the arm, the cone path, the dose, the\n"
        "#   need rule (rowsight.act.fertilize.FertilizeConfig); map: one id per plant across stops\n"
        "#   (rowsight.track.metric_map.PlantMapConfig); run: the app (rowsight.apps.fertilize_config).\n"
        "# Regenerate with: python -m rowsight.apps.fertilize_config > src/rowsight/configs/fertilize.yaml\n"
    )
    doc = {name: to_mapping(cls()) for name, cls in SECTIONS.items()}
    return header + yaml.dump(doc, Dumper=_Dumper, sort_keys=False, default_flow_style=False)


if __name__ == "__main__":
    print(render_fertilize_yaml(), end="")
