"""NDVI need rules: threshold, percentile per group, unknown NDVI, the registry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rowsight.act.fertilize.config import FertilizeConfig
from rowsight.act.fertilize.need import NEED_RULES, NeedRule, need_rule
from rowsight.core.errors import ConfigError, UnknownNameError

NAN = math.nan


@pytest.mark.parametrize(("threshold", "ndvi", "expected"), [
    (0.6, [0.5, 0.6, 0.7, NAN], [True, False, False, False]),
    (0.0, [-0.1, 0.1], [True, False]),
])
def test_threshold(threshold, ndvi, expected):
    assert need_rule("threshold", {"threshold": threshold}).needs(ndvi).tolist() == expected


@pytest.mark.parametrize(("p", "ndvi", "groups", "expected"), [
    (20.0, [0.5, 0.4, 0.6, 0.7, 0.8], None, [False, True, False, False, False]),
    (50.0, [0.5, 0.4, 0.6, 0.7], ["a", "a", "b", "b"], [False, True, True, False]),
    (0.0, [0.5, 0.4], None, [False, False]),
    (100.0, [0.5, NAN, 0.4], None, [True, False, True]),
    (34.0, [0.3, 0.3, 0.3], None, [True, True, False]),  # ceil(1.02) = 2, ties by plant order
])
def test_percentile_takes_the_lowest_share_of_each_group(p, ndvi, groups, expected):
    assert need_rule("percentile", {"percentile": p}).needs(ndvi, groups).tolist() == expected


def test_every_rule_is_a_need_rule_and_unknown_names_list_the_known_ones():
    for name in NEED_RULES:
        rule = NEED_RULES.build(name)
        assert isinstance(rule, NeedRule)
        assert rule.needs(np.array([0.1, 0.9])).dtype == bool
    with pytest.raises(UnknownNameError, match="percentile, threshold"):
        need_rule("greenest")
    with pytest.raises(UnknownNameError, match="known: percentile, threshold"):
        FertilizeConfig(need="greenest")
    with pytest.raises(ConfigError):
        need_rule("threshold", {"threshold": 2.0})
