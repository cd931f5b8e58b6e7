"""The shipped YAML, the config dataclasses and the component constructors stay in step."""

import dataclasses

import pytest
import yaml

from rowsight.apps.settings import COMPONENTS, DEFAULT_CONFIG, component_classes, component_config, render_default_yaml
from rowsight.core.config import config_defaults, constructor_defaults, from_mapping
from rowsight.core.errors import ConfigError

SHIPPED = yaml.safe_load(DEFAULT_CONFIG.read_text())
NON_CONFIG_ARGS = {"camera", "boom", "serial_port"}  # runtime objects, not config


def test_shipped_yaml_is_generated_from_the_dataclasses():
    assert DEFAULT_CONFIG.read_text() == render_default_yaml()


@pytest.mark.parametrize("section, name", sorted(COMPONENTS))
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
    for section, name in COMPONENTS:
        _, cfg_cls = component_classes(section, name)
        cfg = cfg_cls()
        field = dataclasses.fields(cfg)[0].name
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(cfg, field, None)
