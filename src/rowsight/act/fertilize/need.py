"""Which plants need fertilizer, from their NDVI: a small registry of rules.

* ``threshold`` — a plant needs fertilizer when its NDVI is below ``threshold``;
* ``percentile`` — the lowest ``percentile`` % of the plants of each group (a row or a strip) by NDVI:
  ``ceil(p/100 · n)`` plants of a group of *n* measured plants (ties broken by plant order).

A plant without an NDVI (NaN: no bands, no map) is **not** fertilized by either rule: the robot does not
act on a measurement it does not have.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.config import bounded, check_fields
from rowsight.core.errors import InputError
from rowsight.core.registry import Registry


@runtime_checkable
class NeedRule(Protocol):
    """Decides per plant whether it needs fertilizer."""

    def needs(self, ndvi: ArrayLike, groups: ArrayLike | None = None) -> NDArray[np.bool_]:
        """``(N,)`` True where the plant needs fertilizer.

        Args:
            ndvi: ``(N,)`` per-plant NDVI (NaN: unknown).
            groups: ``(N,)`` group key per plant (row or strip), or ``None``: one group.
        """
        ...


NEED_RULES: Registry[NeedRule] = Registry("need rule")


def _ndvi(ndvi: ArrayLike) -> NDArray[np.float64]:
    v = np.asarray(ndvi, dtype=np.float64).reshape(-1)
    if np.any(np.isinf(v)):
        raise InputError(None, "finite NDVI values (NaN for unknown)", "inf")
    return v


@dataclass(frozen=True)
class ThresholdNeedConfig:
    """``threshold``: needs fertilizer when NDVI < threshold."""

    threshold: float = bounded(0.69, ge=-1.0, le=1.0)

    def __post_init__(self) -> None:
        check_fields(self)


@NEED_RULES.register("threshold", config=ThresholdNeedConfig)
class ThresholdNeed:
    """Needs fertilizer when NDVI < *threshold*."""

    def __init__(self, threshold: float = 0.69) -> None:
        self.config = ThresholdNeedConfig(threshold)

    def needs(self, ndvi: ArrayLike, groups: ArrayLike | None = None) -> NDArray[np.bool_]:
        v = _ndvi(ndvi)
        with np.errstate(invalid="ignore"):
            return np.asarray(np.isfinite(v) & (v < self.config.threshold))


@dataclass(frozen=True)
class PercentileNeedConfig:
    """``percentile``: the lowest *percentile* % of each group needs fertilizer."""

    percentile: float = bounded(20.0, ge=0.0, le=100.0, unit="%")

    def __post_init__(self) -> None:
        check_fields(self)


@NEED_RULES.register("percentile", config=PercentileNeedConfig)
class PercentileNeed:
    """The lowest *percentile* % of the measured plants of each group (module docs)."""

    def __init__(self, percentile: float = 20.0) -> None:
        self.config = PercentileNeedConfig(percentile)

    def needs(self, ndvi: ArrayLike, groups: ArrayLike | None = None) -> NDArray[np.bool_]:
        v = _ndvi(ndvi)
        g = np.zeros(len(v), dtype=object) if groups is None else np.asarray(groups, dtype=object).reshape(-1)
        if len(g) != len(v):
            raise InputError(None, f"{len(v)} group keys", f"{len(g)}")
        out = np.zeros(len(v), dtype=bool)
        for key in dict.fromkeys(g.tolist()):
            idx = np.flatnonzero((g == key) & np.isfinite(v))
            k = math.ceil(self.config.percentile / 100.0 * len(idx) - 1e-9)
            if k > 0:
                out[idx[np.argsort(v[idx], kind="stable")[:k]]] = True
        return out


def need_rule(name: str, config: object = None) -> NeedRule:
    """The rule *name* (``threshold`` or ``percentile``) built from *config* (None, its dataclass or a mapping).

    Raises:
        UnknownNameError: An unknown rule (the known ones listed).
        ConfigError: A bad configuration.
    """
    return NEED_RULES.build(name, config)
