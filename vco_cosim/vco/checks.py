"""VCO design conditions (2.17)-(2.20) for a controlled band [Omega_lower, Omega_upper]."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vco_cosim.errors import ConfigError, plain
from vco_cosim.vco.model import natural_frequencies
from vco_cosim.vco.params import ActuatorParams, VCOParams


@dataclass(frozen=True)
class Condition:
    """One inequality lhs > rhs, with its verdict and a readable reason."""

    name: str
    lhs: float
    rhs: float
    passed: bool
    reason: str


@dataclass(frozen=True)
class VCOCheck:
    """Result of checking a VCO against a band: all conditions and an overall verdict."""

    band_hz: tuple[float, float]
    conditions: tuple[Condition, ...] = field(default_factory=tuple)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.conditions)

    def failures(self) -> list[Condition]:
        return [c for c in self.conditions if not c.passed]

    def __getitem__(self, name: str) -> Condition:
        for c in self.conditions:
            if c.name == name:
                return c
        raise KeyError(name)


def _side(omega: float, act: ActuatorParams, vco: VCOParams) -> tuple[float, float]:
    """Both sides of (2.19)/(2.20) at angular frequency omega."""
    g = omega**2 / act.k0 - 1.0 / act.m0
    return (g * vco.kv + omega**2) / vco.mv, g * omega**2


def check_vco(
    actuator: ActuatorParams | None = None,
    vco: VCOParams | None = None,
    band_hz: tuple[float, float] = (50.0, 1000.0),
) -> VCOCheck:
    """Evaluate (A4), (2.17)/(2.19) at Omega_lower and (2.18)/(2.20) at Omega_upper."""
    act = actuator or ActuatorParams()
    v = vco or VCOParams()
    f_lo, f_hi = (float(b) for b in band_hz)
    if not (math.isfinite(f_lo) and math.isfinite(f_hi) and 0 < f_lo < f_hi):
        raise ConfigError(f"band_hz must satisfy 0 < lower < upper, got {plain(band_hz)}")
    w_lo, w_hi = 2 * math.pi * f_lo, 2 * math.pi * f_hi
    om1, om2 = natural_frequencies(act, v)
    f1, f2 = om1 / (2 * math.pi), om2 / (2 * math.pi)
    f_act = act.natural_frequency_hz
    conds = [
        _cond("A4", f_lo, f_act, f"actuator natural frequency {f_act:.4g} Hz below {f_lo:g} Hz"),
        _cond("2.17", w_lo, om1, f"Omega_1 = {f1:.4g} Hz below the lower band edge {f_lo:g} Hz"),
        _cond("2.18", om2, w_hi, f"Omega_2 = {f2:.4g} Hz above the upper band edge {f_hi:g} Hz"),
        _cond("2.19", *_side(w_lo, act, v), f"(2.19) at Omega_lower = {f_lo:g} Hz"),
        _cond("2.20", *_side(w_hi, act, v), f"(2.20) at Omega_upper = {f_hi:g} Hz"),
    ]
    return VCOCheck((f_lo, f_hi), tuple(conds))


def _cond(name: str, lhs: float, rhs: float, what: str) -> Condition:
    ok = bool(lhs > rhs)
    verdict = "holds" if ok else "violated"
    return Condition(name, float(lhs), float(rhs), ok, f"{what}: {verdict} ({lhs:.6g} > {rhs:.6g})")
