"""VCO design conditions (A4), (2.17)-(2.20)."""

from __future__ import annotations

import itertools
import math

import pytest

from vco_cosim.errors import ConfigError
from vco_cosim.vco import ActuatorParams, VCOParams, check_vco, natural_frequencies


def test_table_2_2_vco_passes_for_50_to_1000_hz() -> None:
    result = check_vco()
    assert result.passed
    assert result.band_hz == (50.0, 1000.0)
    assert [c.name for c in result.conditions] == ["A4", "2.17", "2.18", "2.19", "2.20"]
    for c in result.conditions:
        assert c.lhs > c.rhs
        assert "holds" in c.reason


def test_condition_2_19_sides() -> None:
    act, vco = ActuatorParams(), VCOParams()
    w = 2 * math.pi * 50.0
    g = w**2 / act.k0 - 1 / act.m0
    c = check_vco(act, vco)["2.19"]
    assert c.lhs == pytest.approx((g * vco.kv + w**2) / vco.mv)
    assert c.rhs == pytest.approx(g * w**2)


def test_soft_vco_violates_2_20() -> None:
    result = check_vco(vco=VCOParams(mv=1e-3, kv=1.0e4))
    assert not result.passed
    names = [c.name for c in result.failures()]
    assert "2.20" in names and "2.18" in names
    assert "violated" in result["2.20"].reason


def test_band_below_actuator_violates_a4_and_2_19() -> None:
    result = check_vco(band_hz=(10.0, 1000.0))
    assert {c.name for c in result.failures()} == {"A4", "2.17", "2.19"}


@pytest.mark.parametrize(
    ("mv", "kv", "f"),
    list(itertools.product([1e-5, 1e-3, 0.05], [1e3, 7e4, 7e5], [15.0, 50.0, 300.0, 5e3])),
)
def test_2_19_is_equivalent_to_omega_inside_omega1_omega2(mv, kv, f) -> None:
    """(2.19) at Omega holds exactly when Omega_1 < Omega < Omega_2 (derived from (2.14))."""
    vco = VCOParams(mv=mv, kv=kv)
    w1, w2 = natural_frequencies(vco=vco)
    inside = w1 < 2 * math.pi * f < w2
    assert check_vco(vco=vco, band_hz=(f, 2 * f))["2.19"].passed == inside


@pytest.mark.parametrize("band", [(100.0, 50.0), (0.0, 10.0), (50.0, math.inf)])
def test_bad_band_raises(band) -> None:
    with pytest.raises(ConfigError, match="band_hz"):
        check_vco(band_hz=band)
