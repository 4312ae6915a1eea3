"""sim.spec: the run specification travels as a dict and comes back equal."""

from __future__ import annotations

import json
import math

import pytest

from sim.checks import SpecError
from sim.counterbalance import CorrectionConfig
from sim.environment import Environment
from sim.spec import RunSpec


def test_a_spec_survives_json_and_back():
    spec = RunSpec(motion="walk", preset="exp3", environment=Environment(slope=0.063),
                   settings=CorrectionConfig(joints=("back_1",), zeta=0.004, interp="akima",
                                             max_total=math.inf))
    again = RunSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
    assert again == spec
    assert again.run_config().slope == 0.063 and again.run_config().interp == "akima"


def test_every_correction_setting_is_described_and_travels():
    doc = CorrectionConfig.describe()
    data = CorrectionConfig().to_dict()
    assert set(doc) == set(data) and all(doc.values())
    assert data["zeta"] == 0.002  # one default, the loop's, for the command line and the API


@pytest.mark.parametrize("data, field", [
    ({"motion": "../etc"}, "motion"),
    ({"motion": "walk", "robot": "x"}, "robot"),
    ({"motion": "walk", "settings": {"alpha": 2}}, "alpha"),
    ({"motion": "walk", "settings": {"gain": 1}}, "gain"),
    ({"motion": "walk", "environment": {"slope": True}}, "slope"),
])
def test_a_bad_spec_names_the_field(data, field):
    with pytest.raises(SpecError) as info:
        RunSpec.from_dict(data)
    assert info.value.field == field
