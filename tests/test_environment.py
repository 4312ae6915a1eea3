"""sim.environment: one validation for the wind and the slope, errors naming the field."""

from __future__ import annotations

import math

import pytest

from sim.checks import SpecError
from sim.environment import Environment


def test_defaults_and_round_trip():
    env = Environment(wind=(-1, 0, 0.5), wind_mode="aero", slope=0.05)
    assert env.wind == (-1.0, 0.0, 0.5) and all(isinstance(w, float) for w in env.wind)
    assert env.wind_unit == "m/s" and Environment().wind_unit == "N"
    assert Environment.from_dict(env.to_dict()) == env
    assert env.with_changes({"slope": 0.0}) == Environment(wind=(-1, 0, 0.5), wind_mode="aero")


@pytest.mark.parametrize("changes, field, words", [
    ({"wind": (1, 2)}, "wind", "wind: must be 3 numbers [N]"),
    ({"wind": "abc"}, "wind", "wind: must be 3 numbers"),
    ({"wind": (0, 0, math.inf)}, "wind", "wind[2]: must be finite"),
    ({"wind": (0, True, 0)}, "wind", "wind[1]: must be a number"),
    ({"wind": (5000, 0, 0)}, "wind", "wind[0]: 5000.0 N is beyond +-1000.0 N"),
    ({"wind_mode": "gust"}, "wind_mode", "wind_mode: unknown value 'gust'"),
    ({"slope": 0.31}, "slope", "slope: 0.31 rad is beyond +-0.3 rad"),
    ({"slope": "0.1"}, "slope", "slope: must be a number"),
    ({"mode": "aero"}, "mode", "mode: unknown field"),
])
def test_refusals_name_the_field(changes, field, words):
    with pytest.raises(SpecError) as info:
        Environment().with_changes(changes)
    assert info.value.field == field and words in str(info.value)


def test_an_aero_limit_is_stated_in_metres_per_second():
    with pytest.raises(SpecError, match=r"2000.0 m/s is beyond"):
        Environment(wind=(2000.0, 0.0, 0.0), wind_mode="aero")
