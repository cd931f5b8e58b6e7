"""Component configuration from YAML: ``configs/default.yaml`` documents every key and its default.

A user file has the same layout as the shipped one (``detector: {vegetation: {...}}``,
``tracker: {fieldmap: {...}}``, ``simulator: {topdown: {...}}``, …) and may list only the keys it changes;
for a single component the bare mapping of its keys is accepted too. Unknown keys are rejected with the
known ones listed.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from rowsight.core.config import from_mapping, load_yaml
from rowsight.core.errors import ConfigError

DEFAULT_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "default.yaml"

#: (section, name) → (module, component class, config class)
COMPONENTS: dict[tuple[str, str], tuple[str, str, str]] = {
    ("detector", "vegetation"): ("rowsight.detect.vegetation", "VegetationDetector", "VegetationDetectorConfig"),
    ("detector", "crops"): ("rowsight.detect.crops", "CropDetector", "CropDetectorConfig"),
    ("tracker", "fieldmap"): ("rowsight.track.fieldmap.tracker", "FieldMapTracker", "FieldMapTrackerConfig"),
    ("tracker", "sort"): ("rowsight.track.sort", "SortTracker", "SortTrackerConfig"),
    ("tracker", "lettucetrack"): ("rowsight.track.lettucetrack", "LettuceTracker", "LettuceTrackConfig"),
    ("simulator", "topdown"): ("rowsight.sim.topdown.simulator", "TopDownSimulator", "TopDownSimConfig"),
    ("planner", "spray"): ("rowsight.act.spray.planner", "SprayPlanner", "SprayPlannerConfig"),
    ("driver", "simulated"): ("rowsight.act.drivers.simulated", "SimulatedDriver", "SimulatedDriverConfig"),
    ("driver", "gpio"): ("rowsight.act.drivers.gpio", "GpioRelayDriver", "GpioRelayDriverConfig"),
    ("driver", "serial"): ("rowsight.act.drivers.serial_relay", "SerialRelayDriver", "SerialRelayDriverConfig"),
}


def component_classes(section: str, name: str) -> tuple[type, type]:
    """The component class and its config dataclass."""
    try:
        module, comp, cfg = COMPONENTS[(section, name)]
    except KeyError:
        known = ", ".join(f"{s}.{n}" for s, n in COMPONENTS)
        raise ConfigError(f"unknown component {section}.{name}; known: {known}") from None
    mod = importlib.import_module(module)
    cfg_cls = getattr(mod, cfg, None) or getattr(importlib.import_module(module.rsplit(".", 1)[0] + ".config"), cfg)
    return getattr(mod, comp), cfg_cls


def component_config(section: str, name: str, path: str | Path | None) -> Any:
    """The config dataclass of a component, from *path* (or the defaults when ``None``)."""
    _, cfg_cls = component_classes(section, name)
    if path is None:
        return cfg_cls()
    data = load_yaml(path)
    where = str(path)
    if section in data:
        block = data[section]
        if not isinstance(block, dict):
            raise ConfigError(f"{where}: expected a mapping under {section!r}, got {type(block).__name__}")
        known_names = sorted(n for s, n in COMPONENTS if s == section)
        unknown = sorted(set(block) - set(known_names))
        if unknown:
            raise ConfigError(f"{where}: unknown {section} {unknown[0]!r}; known: {', '.join(known_names)}")
        mapping = block.get(name) or {}
        where += f": {section}.{name}"
    elif set(data) & {s for s, _ in COMPONENTS}:
        mapping = {}  # a file in the shipped layout that configures other components only
    else:
        mapping = data
    return from_mapping(cfg_cls, mapping, where=where)


def build_component(section: str, name: str, path: str | Path | None = None, **extra: Any) -> Any:
    """Instantiate a component from its YAML config (plus *extra* constructor arguments, e.g. camera)."""
    comp_cls, _ = component_classes(section, name)
    cfg = component_config(section, name, path)
    import dataclasses

    return comp_cls(**{f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}, **extra)


def load_detector(path: str | Path | None = None) -> Any:
    """The vegetation detector configured by *path* (defaults when ``None``)."""
    return build_component("detector", "vegetation", path)


def default_document() -> dict[str, dict[str, dict[str, Any]]]:
    """The defaults of every component, in the shipped YAML's layout."""
    from rowsight.core.config import to_mapping

    doc: dict[str, dict[str, dict[str, Any]]] = {}
    for section, name in COMPONENTS:
        _, cfg_cls = component_classes(section, name)
        doc.setdefault(section, {})[name] = to_mapping(cfg_cls())
    return doc


def render_default_yaml() -> str:
    """The text of ``configs/default.yaml`` generated from the config dataclasses."""
    import yaml

    class _Dumper(yaml.SafeDumper):
        pass

    _Dumper.add_representer(
        list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True)
    )
    header = (
        "# rowsight default configuration: every component's keys and defaults.\n"
        "# Copy the parts you want to change into your own file and pass it with --config.\n"
        "# tests/core/test_shipped_config.py keeps this file, the config dataclasses and the constructors\n"
        "# in step (regenerate with: python -m rowsight.apps.settings > src/rowsight/configs/default.yaml).\n"
    )
    return header + yaml.dump(default_document(), Dumper=_Dumper, sort_keys=False, default_flow_style=False)


if __name__ == "__main__":
    print(render_default_yaml(), end="")
