"""The shipped YAML, the config dataclasses and the component constructors stay in step."""

import dataclasses

import pytest
import yaml

from rowsight.apps.settings import (
    DEFAULT_CONFIG,
    component_classes,
    component_config,
    components,
    registry,
    render_default_yaml,
)
from rowsight.core.config import config_defaults, constructor_defaults, from_mapping
from rowsight.core.errors import ConfigError

SHIPPED = yaml.safe_load(DEFAULT_CONFIG.read_text())
NON_CONFIG_ARGS = {"camera", "boom", "serial_port"}  # runtime objects, not config


def test_shipped_yaml_is_generated_from_the_dataclasses():
    assert DEFAULT_CONFIG.read_text() == render_default_yaml()


@pytest.mark.parametrize("section, name", sorted(components()))
def test_config_mirrors_constructor_and_yaml(section, name):
    comp_cls, cfg_cls = component_classes(section, name)
    ctor = {k: v for k, v in constructor_defaults(comp_cls).items() if k not in NON_CONFIG_ARGS}
    fields = config_defaults(cfg_cls)
    assert list(ctor) == list(fields), "constructor parameters and config fields differ"
    for key, default in fields.items():
        c = ctor[key]
        assert (tuple(c) if isinstance(c, list) else c) == default, f"default of {key!r} differs"
    assert list(SHIPPED[section][name]) == list(fields), "shipped YAML keys differ"
    # the shipped values load back to the defaults
    assert from_mapping(cfg_cls, SHIPPED[section][name]) == cfg_cls()


def test_user_file_overrides_and_rejects_unknown(tmp_path):
    p = tmp_path / "my.yaml"
    p.write_text("tracker:\n  fieldmap:\n    lifecycle:\n      min_hits: 4\n")
    cfg = component_config("tracker", "fieldmap", p)
    assert cfg.lifecycle.min_hits == 4 and cfg.report == type(cfg.report)()  # the rest keeps its defaults
    p.write_text("tracker:\n  fieldmap:\n    lifecycle:\n      min_hit: 4\n")
    with pytest.raises(ConfigError, match=r"unknown key 'min_hit'.*known: "):
        component_config("tracker", "fieldmap", p)
    p.write_text("tracker:\n  fieldmapp: {}\n")
    with pytest.raises(ConfigError, match=r"unknown tracker 'fieldmapp'; known: fieldmap, lettucetrack, sort"):
        component_config("tracker", "fieldmap", p)


def test_every_config_is_frozen():
    for section, name in components():
        _, cfg_cls = component_classes(section, name)
        cfg = cfg_cls()
        field = dataclasses.fields(cfg)[0].name
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(cfg, field, None)


def test_every_registered_component_has_a_config_and_a_shipped_section():
    # the registries are the only component tables: nothing registered escapes configuration
    for section, name in ((s, n) for s in ("detector", "tracker", "simulator", "planner", "driver")
                          for n in registry(s).names()):
        assert registry(section).config_class(name) is not None, f"{section}.{name} has no config class"
        assert name in SHIPPED[section]


@pytest.mark.parametrize("section, name, key, value", [
    ("detector", "vegetation", "close_kernel_px", 7),
    ("planner", "spray", "margin_m", 0.02),
    ("simulator", "topdown", "width_px", 640),
])
def test_build_component_is_the_registry_builder(tmp_path, section, name, key, value):
    from rowsight.act.spray import default_boom
    from rowsight.apps.settings import build_component

    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump({section: {name: {key: value}}}))
    extra = {"boom": default_boom()} if section == "planner" else {}
    built = build_component(section, name, p, **extra)
    got = getattr(built.config, key) if hasattr(built, "config") else getattr(built, key)
    assert got == value  # the value reached the instance


def test_unknown_section_and_names_are_refused(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("tracker: {}\ntrackr: {}\n")
    with pytest.raises(ConfigError, match=r"unknown section 'trackr'; known: detector, tracker"):
        component_config("detector", "vegetation", p)
    with pytest.raises(ConfigError, match=r"unknown planner 'sprayer'; known: spray"):
        registry("planner").build("sprayer")
    with pytest.raises(ConfigError, match=r"unknown key 'margin'"):
        registry("planner").build("spray", {"margin": 1.0})
