"""The weeding app's configuration file: ``detector:`` and ``gantry:`` sections, validated, defaults shipped.

``configs/weeding.yaml`` lists every key with its default; it is generated from the dataclasses
(``python -m rowsight.apps.weeding_config > src/rowsight/configs/weeding.yaml``) and
``tests/apps/test_weeding_config.py`` keeps the two in step. A user file may list only the keys it changes;
unknown sections and keys are refused with the known ones listed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from rowsight.act.weeding import GantryConfig
from rowsight.core.config import load_sections, to_mapping
from rowsight.detect.rgbd import RGBDDetectorConfig

SHIPPED_WEEDING_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "weeding.yaml"
SECTIONS: dict[str, type] = {"detector": RGBDDetectorConfig, "gantry": GantryConfig}


@dataclass(frozen=True)
class WeedingSettings:
    """The two components' configurations.

    Attributes:
        detector: The RGB-D plant detector (its ``crop`` is the scene's unless the file sets it).
        gantry: The gantry, gripper, bins and timing.
        detector_crop_set: The file named the crop (then it wins over the scene's).
    """

    detector: RGBDDetectorConfig = field(default_factory=RGBDDetectorConfig)
    gantry: GantryConfig = field(default_factory=GantryConfig)
    detector_crop_set: bool = False


def load_weeding_settings(path: str | Path | None) -> WeedingSettings:
    """Read a weeding YAML file (``None``: the defaults).

    Raises:
        ConfigError: Unreadable YAML, an unknown section or key, a value out of its bounds (one line).
    """
    if path is None:
        return WeedingSettings()
    parts, blocks = load_sections(path, SECTIONS)
    return WeedingSettings(parts["detector"], parts["gantry"], "crop" in blocks["detector"])


def render_weeding_yaml() -> str:
    """The text of ``configs/weeding.yaml``, generated from the dataclasses."""
    import yaml

    class _Dumper(yaml.SafeDumper):
        pass

    _Dumper.add_representer(list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))
    header = (
        "# rowsight weeding configuration (rowsight weed SCENE --config FILE): every key and its default.\n"
        "# detector: the RGB-D plant detector (rowsight.detect.rgbd.RGBDDetectorConfig); its crop defaults to\n"
        "# the scene's. gantry: the gantry, gripper, bins and timing (rowsight.act.weeding.GantryConfig).\n"
        "# Regenerate with: python -m rowsight.apps.weeding_config > src/rowsight/configs/weeding.yaml\n"
    )
    doc = {"detector": to_mapping(RGBDDetectorConfig()), "gantry": to_mapping(GantryConfig())}
    return header + yaml.dump(doc, Dumper=_Dumper, sort_keys=False, default_flow_style=False)


if __name__ == "__main__":
    print(render_weeding_yaml(), end="")
