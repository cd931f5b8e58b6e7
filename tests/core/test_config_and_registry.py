from dataclasses import dataclass
from typing import Literal

import pytest

from rowsight.core.config import build, config_defaults, constructor_defaults, from_mapping, load_yaml
from rowsight.core.errors import ConfigError, UnknownNameError
from rowsight.core.registry import Registry


@dataclass(frozen=True)
class Inner:
    a: int = 1


@dataclass(frozen=True)
class Cfg:
    rate: float = 1.0
    name: str = "x"
    mode: Literal["fast", "slow"] = "fast"
    size: tuple[int, int] = (3, 3)
    limit: float | None = None
    inner: Inner = Inner()


def test_from_mapping_coerces_and_defaults():
    c = from_mapping(Cfg, {"rate": 2, "size": [5, 5], "inner": {"a": 4}})
    assert c == Cfg(rate=2.0, size=(5, 5), inner=Inner(4))


@pytest.mark.parametrize(
    "mapping, fragment",
    [
        ({"rat": 1}, "unknown key 'rat'"),
        ({"rate": "fast"}, "expected a number"),
        ({"mode": "medium"}, "expected one of"),
        ({"size": [1]}, "expected 2 values"),
        ({"inner": {"b": 1}}, "unknown key 'b'"),
    ],
)
def test_from_mapping_rejects(mapping, fragment):
    with pytest.raises(ConfigError, match=fragment):
        from_mapping(Cfg, mapping, where="f.yaml")


def test_unknown_key_lists_known_ones():
    with pytest.raises(ConfigError, match="known: rate, name, mode, size, limit, inner"):
        from_mapping(Cfg, {"nope": 1})


def test_load_yaml_errors_name_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml"):
        load_yaml(bad)
    lst = tmp_path / "list.yaml"
    lst.write_text("- 1\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_yaml(lst)
    with pytest.raises(ConfigError, match=r"missing\.yaml"):
        load_yaml(tmp_path / "missing.yaml")


def test_registry_rejects_unknown_with_known_names():
    reg: Registry[object] = Registry("widget")

    @reg.register("alpha")
    class Alpha:
        pass

    reg.register("beta")(lambda: 1)
    assert reg.names() == ["alpha", "beta"]
    assert isinstance(reg.create("alpha"), Alpha)
    with pytest.raises(UnknownNameError, match=r"unknown widget 'gamma'; known: alpha, beta"):
        reg.get("gamma")
    with pytest.raises(ValueError):
        reg.register("alpha")(Alpha)


def test_build_and_mirror_helpers():
    class Comp:
        def __init__(self, rate: float = 1.0, name: str = "x") -> None:
            self.rate, self.name = rate, name

    @dataclass(frozen=True)
    class CompCfg:
        rate: float = 1.0
        name: str = "x"

    assert constructor_defaults(Comp) == config_defaults(CompCfg)
    assert build(Comp, CompCfg(rate=3.0)).rate == 3.0
