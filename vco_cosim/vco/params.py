"""Actuator (Table 2.1) and VCO (Table 2.2) parameters, validated on construction."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from vco_cosim.errors import ConfigError, plain


def _check(name: str, value: float, *, allow_zero: bool = False) -> None:
    """Raise ConfigError naming ``name`` unless ``value`` is finite and positive (or zero)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{name} must be a number, got {plain(value)}")
    if not math.isfinite(value):
        raise ConfigError(f"{name} must be finite, got {plain(value)}")
    if value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{name} must be {bound}, got {plain(value)}")


@dataclass(frozen=True)
class ActuatorParams:
    """Proof-mass actuator (A1): mass m0 [kg], stiffness k0 [N/m], damping c0 [Ns/m]."""

    m0: float = 0.2031
    k0: float = 3518.0
    c0: float = 1.186

    def __post_init__(self) -> None:
        _check("actuator.m0", self.m0)
        _check("actuator.k0", self.k0)
        _check("actuator.c0", self.c0, allow_zero=True)

    @property
    def natural_frequency_hz(self) -> float:
        """Undamped natural frequency sqrt(k0/m0)/(2 pi) used in (A4)."""
        return math.sqrt(self.k0 / self.m0) / (2.0 * math.pi)

    def to_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class VCOParams:
    """Virtual controlled object: mass mv [kg], stiffness kv [N/m], damping cv [Ns/m]."""

    mv: float = 1e-5
    kv: float = 7.0e5
    cv: float = 0.0

    def __post_init__(self) -> None:
        _check("vco.mv", self.mv)
        _check("vco.kv", self.kv)
        _check("vco.cv", self.cv, allow_zero=True)

    def to_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}
