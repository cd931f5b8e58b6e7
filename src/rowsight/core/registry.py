"""A tiny plug-in registry: names → factories, rejecting unknown names with the list of known ones."""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator, Mapping
from typing import Any, Generic, TypeVar

from rowsight.core.config import build, from_mapping
from rowsight.core.errors import ConfigError, UnknownNameError

T = TypeVar("T")


class Registry(Generic[T]):
    """Maps names to factories of one kind of component (detectors, trackers, …).

    Example::

        DETECTORS: Registry[Detector] = Registry("detector")

        @DETECTORS.register("vegetation", config=VegetationDetectorConfig)
        class VegetationDetector: ...

        det = DETECTORS.create("vegetation", index="exg")
        det = DETECTORS.build("vegetation", {"index": "exg"})   # validated against its config class

    :meth:`build` is rowsight's one way to build a component from configuration (a YAML section, a config
    dataclass or nothing for the defaults); :meth:`create` passes keyword arguments straight through.
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._factories: dict[str, Callable[..., T]] = {}
        self._configs: dict[str, type] = {}

    def register(
        self, name: str, *, config: type | None = None
    ) -> Callable[[Callable[..., T]], Callable[..., T]]:
        """Decorator registering a factory (usually a class) under *name*."""

        def deco(factory: Callable[..., T]) -> Callable[..., T]:
            if name in self._factories:
                raise ValueError(f"{self.kind} {name!r} is already registered")
            self._factories[name] = factory
            if config is not None:
                self._configs[name] = config
            return factory

        return deco

    def get(self, name: str) -> Callable[..., T]:
        try:
            return self._factories[name]
        except KeyError:
            known = ", ".join(sorted(self._factories)) or "(none)"
            raise UnknownNameError(f"unknown {self.kind} {name!r}; known: {known}") from None

    def config_class(self, name: str) -> type | None:
        self.get(name)
        return self._configs.get(name)

    def create(self, name: str, **kwargs: Any) -> T:
        return self.get(name)(**kwargs)

    def build(self, name: str, config: Any = None, *, where: str = "", **extra: Any) -> T:
        """Build *name* from its configuration.

        Args:
            name: A registered name (unknown names are refused with the known ones listed).
            config: ``None`` (the defaults), an instance of the component's config dataclass, or a mapping
                of some of its keys (validated: unknown keys and wrong types raise :class:`ConfigError`).
            where: Where a mapping came from (a file and section), for error messages.
            **extra: Runtime arguments that are not configuration (a camera, a boom, a serial port).

        Raises:
            ConfigError: *config* is invalid, or given for a component that takes none.
        """
        factory = self.get(name)
        if config is None:
            return factory(**extra)
        cfg_cls = self._configs.get(name)
        if cfg_cls is None:
            raise ConfigError(f"{where or self.kind + ' ' + repr(name)}: {self.kind} {name!r} takes no configuration")
        if isinstance(config, Mapping):
            config = from_mapping(cfg_cls, config, where=where or f"{self.kind}.{name}")
        elif not isinstance(config, cfg_cls):
            raise ConfigError(f"{where or self.kind + ' ' + repr(name)}: expected a {cfg_cls.__name__} or a "
                              f"mapping, got {type(config).__name__}")
        built: T = build(functools.partial(factory, **extra), config)
        return built

    def names(self) -> list[str]:
        return sorted(self._factories)

    def __contains__(self, name: object) -> bool:
        return name in self._factories

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())
