"""Configuration: one frozen dataclass per component, loadable from YAML, rejecting unknown keys.

A component's config class mirrors its constructor (same parameter names and defaults); the test
``tests/core/test_shipped_config.py`` keeps them in step with the shipped ``configs/default.yaml``.

Validation is declarative where it can be: a numeric field declares its range with :func:`bounded`
(``blur_sigma_px: float = bounded(1.0, ge=0.0, le=50.0, unit="px")``). :func:`from_mapping` checks every
value it is given against its field's bounds (the message names the file and the key), and a dataclass
calls :func:`check_fields` in ``__post_init__`` so that building it in Python is checked the same way.
Every ``float`` field must be finite unless its bounds say otherwise.

Every YAML file rowsight reads goes through :func:`load_yaml` (or :func:`parse_yaml` with
:class:`BoundedSafeLoader`): documents are limited in size (:data:`MAX_YAML_BYTES`) and in the number of
nodes after alias expansion (:data:`MAX_YAML_NODES`, which refuses "billion laughs" alias bombs), and
``1e6`` reads as a number (PyYAML follows YAML 1.1, where a float needs a dot and a signed exponent).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
import reprlib
import types
import typing
from collections.abc import Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

import yaml

from rowsight.core.errors import ConfigError

C = TypeVar("C")

#: Largest YAML document rowsight reads, in bytes (configs and calibrations are a few kB).
MAX_YAML_BYTES = 4 * 1024 * 1024
#: Most nodes a YAML document may have once its aliases are expanded (refuses alias bombs).
MAX_YAML_NODES = 200_000
#: What a YAML document must be, for messages.
YAML_LIMITS = f"a YAML document of at most {MAX_YAML_BYTES} bytes and {MAX_YAML_NODES} values with aliases expanded"

# YAML 1.2 floats PyYAML (YAML 1.1) reads as strings: an exponent without a dot or without a sign.
_FLOAT_EXP = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$")
# Strings that a float field accepts as numbers (e.g. values quoted in YAML, or a caller's "1e6").
_NUMBER = re.compile(r"^\s*[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)?\s*$")
_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxtuple, _SHORT.maxdict, _SHORT.maxstring = 2, 4, 4, 4, 60
_SHORT.maxother = 60


def short_repr(value: Any) -> str:
    """``repr(value)`` cut to a few dozen characters (values from input can be huge or deeply nested)."""
    return _SHORT.repr(value)


class YamlLimitError(yaml.YAMLError):
    """A YAML document exceeds :data:`MAX_YAML_BYTES` or :data:`MAX_YAML_NODES`, or is recursive."""


def _expanded_nodes(root: yaml.Node, limit: int) -> int:
    """Number of nodes of *root* with every alias expanded, counting stops past *limit*."""
    sizes: dict[int, int] = {}
    active: set[int] = set()

    def size(node: yaml.Node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in active:
            raise YamlLimitError("a recursive alias (a node that contains itself)")
        active.add(key)
        total = 1
        if isinstance(node, yaml.SequenceNode):
            children: list[yaml.Node] = list(node.value)
        elif isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        else:
            children = []
        for child in children:
            total += size(child)
            if total > limit:
                break
        active.discard(key)
        sizes[key] = total
        return total

    return size(root)


class BoundedSafeLoader(yaml.SafeLoader):
    """PyYAML's ``SafeLoader`` with a node limit after alias expansion and YAML 1.2 exponent floats.

    Subclass it to add constructors (``io/calibration.py`` adds ``!!opencv-matrix``).
    """

    max_nodes: int = MAX_YAML_NODES

    def get_single_node(self) -> yaml.Node | None:  # type: ignore[override]
        node = super().get_single_node()
        if node is not None:
            n = _expanded_nodes(node, self.max_nodes)
            if n > self.max_nodes:
                raise YamlLimitError(
                    f"more than {self.max_nodes} values once its aliases are expanded (an alias bomb?)"
                )
        return node


for _first in "0123456789+-.":
    BoundedSafeLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_EXP, list(_first))


def parse_yaml(text: str, loader: type[yaml.SafeLoader] = BoundedSafeLoader) -> Any:
    """Parse one YAML document with the limits of :class:`BoundedSafeLoader`.

    Raises:
        YamlLimitError: The text is over :data:`MAX_YAML_BYTES`, or the document over
            :data:`MAX_YAML_NODES` nodes after alias expansion, recursive, or nested too deeply.
        yaml.YAMLError: A syntax error.
    """
    if len(text) > MAX_YAML_BYTES:
        raise YamlLimitError(f"{len(text)} characters (at most {MAX_YAML_BYTES})")
    try:
        return yaml.load(text, Loader=loader)  # a SafeLoader subclass: no arbitrary objects
    except RecursionError:
        raise YamlLimitError("nesting too deep") from None


def read_text_limited(path: Path, limit: int = MAX_YAML_BYTES) -> str:
    """The text of *path*, refusing files over *limit* bytes without reading them whole.

    Raises:
        OSError: The file cannot be read.
        YamlLimitError: It is larger than *limit* bytes.
    """
    with open(path, "rb") as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise YamlLimitError(f"more than {limit} bytes")
    return data.decode("utf-8", errors="replace")


# ------------------------------------------------------------------------------------------- bounds
@dataclasses.dataclass(frozen=True)
class Bounds:
    """The range a numeric config field accepts (each element of a tuple field).

    Attributes:
        ge: Smallest allowed value (inclusive), or ``None``.
        gt: Values must be greater than this, or ``None``.
        le: Largest allowed value (inclusive), or ``None``.
        lt: Values must be less than this, or ``None``.
        unit: Unit for messages (``"px"``, ``"m"``, ``"s"``).
        finite: Whether NaN and ±inf are refused (always, unless ``False``).
    """

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    unit: str = ""
    finite: bool = True

    def accepts(self, v: float) -> bool:
        """Whether the number *v* is inside the bounds."""
        if math.isnan(v):
            return not self.finite
        if self.finite and math.isinf(v):
            return False
        return not (
            (self.ge is not None and v < self.ge)
            or (self.gt is not None and v <= self.gt)
            or (self.le is not None and v > self.le)
            or (self.lt is not None and v >= self.lt)
        )

    def describe(self) -> str:
        """E.g. ``"a finite number in [0, 50] px"`` or ``"a finite number > 0 s"``."""
        lo = (f"[{self.ge:g}" if self.ge is not None else f"({self.gt:g}" if self.gt is not None else None)
        hi = (f"{self.le:g}]" if self.le is not None else f"{self.lt:g})" if self.lt is not None else None)
        base = "a finite number" if self.finite else "a number"
        if lo and hi:
            text = f"{base} in {lo}, {hi}"
        elif lo:
            text = f"{base} {'>=' if self.ge is not None else '>'} {lo[1:]}"
        elif hi:
            text = f"{base} {'<=' if self.le is not None else '<'} {hi[:-1]}"
        else:
            text = base
        return f"{text} {self.unit}" if self.unit else text


def bounded(
    default: Any,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    unit: str = "",
    finite: bool = True,
) -> Any:
    """A dataclass field with *default* and declared :class:`Bounds` (checked by :func:`check_fields`).

    Example: ``open_kernel_px: int = bounded(3, ge=0, le=255, unit="px")``.
    """
    return dataclasses.field(default=default, metadata={"bounds": Bounds(ge, gt, le, lt, unit, finite)})


_FINITE = Bounds()


@cache
def _field_rules(cls: type) -> tuple[tuple[str, Any, Bounds | None], ...]:
    hints = typing.get_type_hints(cls)
    return tuple((f.name, hints.get(f.name, Any), f.metadata.get("bounds"))
                 for f in dataclasses.fields(cls))  # type: ignore[arg-type]


def _has_float(hint: Any) -> bool:
    if hint is float:
        return True
    return any(_has_float(a) for a in typing.get_args(hint) if a is not Ellipsis)


def _problem(value: Any, hint: Any, bounds: Bounds | None) -> str | None:
    """What is wrong with *value* for a field of type *hint* and *bounds* (``None``: nothing)."""
    if value is None or isinstance(value, bool | str):
        return None
    if isinstance(value, int | float):
        rule = bounds if bounds is not None else (_FINITE if _has_float(hint) else None)
        if rule is not None and not rule.accepts(float(value)):
            return rule.describe()
        return None
    if isinstance(value, tuple | list):
        for v in value:
            bad = _problem(v, hint, bounds)
            if bad is not None:
                return f"values that are each {bad}"
    return None


def _field_problem(cls: type, name: str, value: Any) -> str | None:
    for fname, hint, bounds in _field_rules(cls):
        if fname == name:
            return _problem(value, hint, bounds)
    return None


def check_value(cls: type, name: str, value: Any, where: str = "") -> None:
    """Check *value* for field *name* of the dataclass *cls* against its bounds and finiteness.

    Raises:
        ConfigError: ``"{where or cls}.{name}: expected a finite number in [0, 50] px, got inf"``.
    """
    bad = _field_problem(cls, name, value)
    if bad is not None:
        key = f"{where}.{name}" if where else f"{cls.__name__}.{name}"
        raise ConfigError(f"{key}: expected {bad}, got {short_repr(value)}")


def check_fields(obj: Any, where: str = "") -> None:
    """Check every field of the dataclass instance *obj* (call it from ``__post_init__``).

    Raises:
        ConfigError: The first field out of its bounds or not finite, named as in :func:`check_value`.
    """
    cls = type(obj)
    for name, _, _ in _field_rules(cls):
        check_value(cls, name, getattr(obj, name), where)


def _coerce(value: Any, hint: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{where}: unexpected value {short_repr(value)}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: expected one of {list(args)}, got {short_repr(value)}")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where}: expected a list, got {short_repr(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if args and len(args) != len(value):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        if isinstance(value, hint):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {short_repr(value)}")
        return from_mapping(hint, value, where=where)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, float) and value.is_integer() and abs(value) <= 2**53:
            return int(value)  # 1e3 in YAML is a float
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {short_repr(value)}")
        return value
    if hint is float:
        if isinstance(value, str) and _NUMBER.match(value):
            return float(value.replace("_", ""))  # "1e6": a number PyYAML left as a string
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {short_repr(value)}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {short_repr(value)}")
        return value
    return value


def from_mapping(cls: type[C], mapping: Mapping[str, Any] | None, where: str = "") -> C:
    """Build the frozen dataclass *cls* from *mapping*, rejecting unknown keys and wrong types.

    Args:
        cls: A dataclass type.
        mapping: Keys are field names; missing keys take the defaults.
        where: Prefix for error messages (a file name and section).

    Raises:
        ConfigError: An unknown key (the message lists the known ones), a value of the wrong type, or
            one outside its field's bounds (:func:`bounded`) or not finite (``float`` fields); the
            message names *where* and the key.
    """
    if mapping is not None and not isinstance(mapping, Mapping):
        raise ConfigError(f"{where or cls.__name__}: expected a mapping, got {short_repr(mapping)}")
    mapping = dict(mapping or {})
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(mapping) - set(fields))
    prefix = f"{where}: " if where else ""
    if unknown:
        raise ConfigError(f"{prefix}unknown key {unknown[0]!r} for {cls.__name__}; known: {', '.join(fields)}")
    hints = typing.get_type_hints(cls)
    kwargs = {
        k: _coerce(v, hints.get(k, Any), f"{where + '.' if where else ''}{k}") for k, v in mapping.items()
    }
    for k, v in kwargs.items():
        bad = None if dataclasses.is_dataclass(v) else _field_problem(cls, k, v)
        if bad is not None:
            raise ConfigError(f"{where + '.' if where else ''}{k}: expected {bad}, got {short_repr(v)}")
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{prefix}{cls.__name__}: {exc}") from None


def to_mapping(config: Any) -> dict[str, Any]:
    """A plain ``dict`` of a config dataclass (tuples become lists, for YAML)."""

    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, tuple | list):
            return [plain(x) for x in v]
        return v

    return typing.cast(dict[str, Any], plain(config))


def parse_key_values(items: Sequence[str], option: str = "--set") -> dict[str, Any]:
    """``KEY=VALUE`` command-line settings → a mapping; values are read as YAML (numbers, lists, ``null``) with
    the limits of :func:`parse_yaml`, and kept as the raw string when they are not valid YAML.

    Raises:
        ConfigError: An item without ``=`` or with an empty key, named with *option*.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{option}: expected KEY=VALUE, got {item!r}")
        try:
            out[key.strip()] = parse_yaml(raw) if raw.strip() else raw
        except yaml.YAMLError:
            out[key.strip()] = raw
    return out


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping with the limits of :func:`parse_yaml`; errors name the file.

    Raises:
        ConfigError: The file cannot be read, is larger than :data:`MAX_YAML_BYTES`, is not valid YAML,
            expands past :data:`MAX_YAML_NODES` nodes (an alias bomb), or is not a mapping.
    """
    p = Path(path)
    try:
        text = read_text_limited(p)
    except YamlLimitError as exc:
        raise ConfigError(f"{p}: expected {YAML_LIMITS}, got {exc}") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read ({exc.strerror or exc})") from None
    try:
        data = parse_yaml(text)
    except YamlLimitError as exc:
        raise ConfigError(f"{p}: expected {YAML_LIMITS}, got {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{p}: expected valid YAML, got a syntax error{line}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a YAML mapping at the top level, got {type(data).__name__}")
    return data


def load_sections(path: str | Path, sections: Mapping[str, type]) -> tuple[dict[str, Any], dict[str, Any]]:
    """A YAML file of sections, each a mapping of one dataclass's keys (a component's configuration).

    Args:
        path: The file.
        sections: Section name → its frozen config dataclass (missing sections get the defaults).

    Returns:
        ``(configs, blocks)``: each section's validated dataclass, and the raw mapping it was read from.

    Raises:
        ConfigError: Unreadable YAML, an unknown section (the known ones listed), a section that is not a
            mapping, or a key or value :func:`from_mapping` refuses — one line naming the file and section.
    """
    data = load_yaml(path)
    unknown = sorted(set(data) - set(sections))
    if unknown:
        raise ConfigError(f"{path}: unknown section {unknown[0]!r}; known: {', '.join(sections)}")
    configs: dict[str, Any] = {}
    blocks: dict[str, Any] = {}
    for name, cls in sections.items():
        block = data.get(name) or {}
        if not isinstance(block, dict):
            raise ConfigError(f"{path}: expected a mapping under {name!r}, got {type(block).__name__}")
        configs[name], blocks[name] = from_mapping(cls, block, where=f"{path}: {name}"), block
    return configs, blocks


def constructor_defaults(component: Any) -> dict[str, Any]:
    """Parameter names and defaults of a component's constructor (for mirror tests)."""
    sig = inspect.signature(component)
    return {
        name: p.default
        for name, p in sig.parameters.items()
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    }


def config_defaults(config_cls: type) -> dict[str, Any]:
    """Field names and defaults of a config dataclass."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config_cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
        else:
            out[f.name] = inspect.Parameter.empty
    return out


def build(component: Any, config: Any) -> Any:
    """Instantiate *component* with the fields of its config dataclass as keyword arguments."""
    return component(**{f.name: getattr(config, f.name) for f in dataclasses.fields(config)})
