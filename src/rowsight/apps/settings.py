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
from rowsight.core.registry import Registry

DEFAULT_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "default.yaml"

#: YAML section → (module holding its registry, registry name, function importing the built-in ones). The
#: registries are the only component tables: a component registered with its config class appears here.
SECTIONS: dict[str, tuple[str, str, str]] = {
    "detector": ("rowsight.detect.base", "DETECTORS", "load_builtin_detectors"),
    "tracker": ("rowsight.track.base", "TRACKERS", "load_builtin_trackers"),
    "simulator": ("rowsight.sim.registry", "SIMULATORS", "load_builtin_simulators"),
    "planner": ("rowsight.act.registry", "PLANNERS", "load_builtin_planners"),
    "driver": ("rowsight.act.drivers.base", "DRIVERS", ""),
}


def registry(section: str) -> Registry[Any]:
    """The registry of a YAML section (its built-in components imported)."""
    try:
        module, attr, loader = SECTIONS[section]
    except KeyError:
        raise ConfigError(f"unknown configuration section {section!r}; known: {', '.join(SECTIONS)}") from None
    if section == "driver":
        importlib.import_module("rowsight.act.drivers")  # the package registers the built-in drivers
    mod = importlib.import_module(module)
    if loader:
        getattr(mod, loader)()
    reg: Registry[Any] = getattr(mod, attr)
    return reg


def components() -> list[tuple[str, str]]:
    """Every configurable ``(section, name)``: the registered components that have a config class."""
    return [(section, name) for section in SECTIONS for name in registry(section).names()
            if registry(section).config_class(name) is not None]


def component_classes(section: str, name: str) -> tuple[type, type]:
    """The component class and its config dataclass (unknown names are refused with the known ones)."""
    reg = registry(section)
    comp = reg.get(name)
    cfg = reg.config_class(name)
    if cfg is None:
        raise ConfigError(f"{section} {name!r} takes no configuration")
    return comp, cfg  # type: ignore[return-value]


def _section_mapping(section: str, name: str, path: str | Path) -> tuple[dict[str, Any], str]:
    """The keys *path* sets for one component, and where they came from (for messages)."""
    data = load_yaml(path)
    where = str(path)
    if section in data:
        block = data[section]
        if not isinstance(block, dict):
            raise ConfigError(f"{where}: expected a mapping under {section!r}, got {type(block).__name__}")
        known_names = registry(section).names()
        unknown = sorted(set(block) - set(known_names))
        if unknown:
            raise ConfigError(f"{where}: unknown {section} {unknown[0]!r}; known: {', '.join(known_names)}")
        mapping = block.get(name) or {}
        if not isinstance(mapping, dict):
            raise ConfigError(f"{where}: expected a mapping under {section}.{name}, got {type(mapping).__name__}")
        return mapping, f"{where}: {section}.{name}"
    unknown_sections = sorted(k for k in data if k not in SECTIONS)
    if set(data) & set(SECTIONS):
        if unknown_sections:
            raise ConfigError(f"{where}: unknown section {unknown_sections[0]!r}; known: {', '.join(SECTIONS)}")
        return {}, where  # a file in the shipped layout that configures other components only
    return data, where  # the bare mapping of one component's keys


def component_config(section: str, name: str, path: str | Path | None) -> Any:
    """The config dataclass of a component, from *path* (or the defaults when ``None``)."""
    _, cfg_cls = component_classes(section, name)
    if path is None:
        return cfg_cls()
    mapping, where = _section_mapping(section, name, path)
    return from_mapping(cfg_cls, mapping, where=where)


def build_component(section: str, name: str, path: str | Path | None = None, **extra: Any) -> Any:
    """Instantiate a component from its YAML config (plus *extra* runtime arguments, e.g. camera).

    This goes through :meth:`~rowsight.core.registry.Registry.build`, rowsight's one config builder.
    """
    cfg = component_config(section, name, path) if path is not None else None
    return registry(section).build(name, cfg, **extra)


def load_detector(path: str | Path | None = None) -> Any:
    """The vegetation detector configured by *path* (defaults when ``None``)."""
    return build_component("detector", "vegetation", path)


def default_document() -> dict[str, dict[str, dict[str, Any]]]:
    """The defaults of every component, in the shipped YAML's layout."""
    from rowsight.core.config import to_mapping

    doc: dict[str, dict[str, dict[str, Any]]] = {}
    for section, name in components():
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
