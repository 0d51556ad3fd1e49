"""Actuator (Table 2.1) and VCO (Table 2.2) parameters and their validation."""

from __future__ import annotations

import math

import pytest

from vco_cosim.errors import ConfigError
from vco_cosim.vco import ActuatorParams, VCOParams


def test_defaults_are_the_thesis_tables() -> None:
    assert ActuatorParams() == ActuatorParams(m0=0.2031, k0=3518.0, c0=1.186)
    assert VCOParams() == VCOParams(mv=1e-5, kv=7.0e5, cv=0.0)


def test_actuator_natural_frequency_is_below_the_band() -> None:
    f = ActuatorParams().natural_frequency_hz
    assert f == pytest.approx(math.sqrt(3518.0 / 0.2031) / (2 * math.pi))
    assert 20.0 < f < 50.0  # (A4) for the 50-1000 Hz band


@pytest.mark.parametrize(
    ("cls", "field", "value"),
    [
        (ActuatorParams, "m0", 0.0),
        (ActuatorParams, "m0", -1.0),
        (ActuatorParams, "k0", math.nan),
        (ActuatorParams, "c0", -0.1),
        (ActuatorParams, "k0", "3518"),
        (VCOParams, "mv", 0.0),
        (VCOParams, "kv", -7e5),
        (VCOParams, "kv", math.inf),
        (VCOParams, "cv", -1.0),
        (VCOParams, "mv", True),
    ],
)
def test_bad_values_raise_config_error_naming_the_parameter(cls, field, value) -> None:
    with pytest.raises(ConfigError, match=field):
        cls(**{field: value})


def test_zero_damping_is_allowed() -> None:
    assert ActuatorParams(c0=0.0).c0 == 0.0
    assert VCOParams(cv=0.0).cv == 0.0


def test_to_dict_round_trips() -> None:
    a = ActuatorParams(m0=0.3, k0=4000.0, c0=2.0)
    assert ActuatorParams(**a.to_dict()) == a
    v = VCOParams(mv=2e-5, kv=8e5, cv=0.1)
    assert VCOParams(**v.to_dict()) == v
