"""Gain sequences a_k, c_k of SPSA and the θ -> ψ parametrizations of the tuning parameters.

Gains: thesis (4.7)-(4.8), Table 4.2 (offline tuning) and Table 5.1 (online, constant gains).
Parametrizations: (4.12)/(4.15) ψ = Ψ0 abs(θ), a log-scaled variant ψ = Ψ0 b**θ, and the
relative-gain form (5.8) ψ = (1 + θ) ψ0.

Indexing. The optimizers count iterations k = 0, 1, 2, ... (θ_0 is the start point). The
thesis writes a_k = a/(A + k)^α and c_k = c/k^γ with its sums (4.5)-(4.6) starting at k = 1
(c_k is undefined at k = 0), i.e. its first update uses index 1. A gain object called with
the 0-based counter k therefore returns a/(A + k + 1)^α and c/(k + 1)^γ: the thesis values
for its 1-based index, and the same as Spall's implementation form.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from vco_cosim.errors import ConfigError, plain

GainLike = float | Callable[[int], float]


def _check_positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ConfigError(f"{name} must be a finite positive number, got {plain(value)}")
    return value


def _check_nonnegative(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value < 0.0:
        raise ConfigError(f"{name} must be a finite non-negative number, got {plain(value)}")
    return value


@runtime_checkable
class GainSequence(Protocol):
    """A positive gain as a function of the 0-based iteration counter k."""

    def __call__(self, k: int) -> float: ...


@dataclass(frozen=True)
class ConstantGain:
    """a_k = a (or c_k = c) for all k: the online self-tuning gains of Table 5.1."""

    value: float
    name: str = "gain"

    def __post_init__(self) -> None:
        _check_positive(self.name, self.value)

    def __call__(self, k: int) -> float:
        return float(self.value)


@dataclass(frozen=True)
class StandardAGain:
    """a_k = a / (A + k + 1)^α for the 0-based counter k, i.e. thesis (4.7)."""

    a: float
    A: float  # noqa: N815 - the thesis's symbol
    alpha: float

    def __post_init__(self) -> None:
        _check_positive("a", self.a)
        _check_nonnegative("A", self.A)
        _check_positive("alpha", self.alpha)

    def __call__(self, k: int) -> float:
        return self.a / (self.A + k + 1) ** self.alpha


@dataclass(frozen=True)
class StandardCGain:
    """c_k = c / (k + 1)^γ for the 0-based counter k, i.e. thesis (4.8)."""

    c: float
    gamma: float

    def __post_init__(self) -> None:
        _check_positive("c", self.c)
        _check_positive("gamma", self.gamma)

    def __call__(self, k: int) -> float:
        return self.c / (k + 1) ** self.gamma


def as_gain(gain: GainLike, name: str) -> Callable[[int], float]:
    """A number becomes a `ConstantGain`; a callable k -> gain is used as it is."""
    if callable(gain):
        return gain
    if isinstance(gain, int | float | np.floating | np.integer):
        return ConstantGain(float(gain), name=name)
    raise ConfigError(f"{name} must be a number or a callable k -> gain, got {gain!r}")


def checked_gain(gain: Callable[[int], float], name: str, k: int) -> float:
    """Evaluate a gain at k and check that it is finite and positive."""
    value = float(gain(k))
    if not math.isfinite(value) or value <= 0.0:
        raise ConfigError(
            f"{name} at iteration k={k} must be finite and positive, got {plain(value)}"
        )
    return value


@dataclass(frozen=True)
class OfflineSettings:
    """Table 4.2: SPSA settings for tuning the VCO-based LQR with the RCO."""

    a: float = 10.0
    c: float = 0.3
    A: float = 10.0  # noqa: N815
    alpha: float = 0.602
    gamma: float = 0.101
    theta0: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0)
    c_stop: int = 1500

    def gains(self) -> tuple[StandardAGain, StandardCGain]:
        return StandardAGain(self.a, self.A, self.alpha), StandardCGain(self.c, self.gamma)


@dataclass(frozen=True)
class OnlineSettings:
    """Table 5.1: constant-gain NLSPSA settings of the online self-tuning (section 5.3.2)."""

    a: float = 1.0e-3
    c: float = 6.0e-2
    d: float = 5.0e-2
    m: int = 1000
    lower: float = -0.7
    upper: float = 0.7
    theta0: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)

    def gains(self) -> tuple[ConstantGain, ConstantGain]:
        return ConstantGain(self.a, "a"), ConstantGain(self.c, "c")


TABLE_4_2 = OfflineSettings()
TABLE_5_1 = OnlineSettings()


# --- parametrizations θ <-> ψ -------------------------------------------------------------


def _psi0_vector(psi0: np.ndarray | list[float] | float) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(psi0, dtype=float))
    if arr.ndim == 2:  # Ψ0 given as the diagonal matrix of (4.12)
        if not np.allclose(arr, np.diag(np.diag(arr))):
            raise ConfigError("psi0 must be the diagonal matrix Ψ0 or its diagonal")
        arr = np.diag(arr).copy()
    if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr == 0.0):
        raise ConfigError(f"psi0 must be finite and non-zero, got {plain(arr)}")
    return arr


@dataclass(frozen=True, eq=False)
class Parametrization:
    """ψ = f(θ) per component, with ψ0 the diagonal of Ψ0 in (4.12).

    kind:
      ``"abs"``      ψ = ψ0 abs(θ)       (4.12)/(4.15); θ = 1 gives ψ0, ψ = 0 at θ = 0.
      ``"log"``      ψ = ψ0 exp(θ)       θ = 0 gives ψ0; equal steps in θ are equal ratios.
      ``"log10"``    ψ = ψ0 10**θ        as "log" with decades.
      ``"relative"`` ψ = (1 + θ) ψ0      (5.8), θ = 0 gives ψ0.
    """

    psi0: np.ndarray
    kind: Literal["abs", "log", "log10", "relative"] = "abs"

    def __post_init__(self) -> None:
        if self.kind not in ("abs", "log", "log10", "relative"):
            raise ConfigError(f"parametrization kind must be abs/log/log10/relative: {self.kind!r}")
        object.__setattr__(self, "psi0", _psi0_vector(self.psi0))

    @property
    def theta_at_psi0(self) -> np.ndarray:
        """The θ that maps to ψ0 (the natural start point θ_0)."""
        return self.to_theta(self.psi0)

    def to_psi(self, theta: np.ndarray) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        if self.kind == "abs":
            return self.psi0 * np.abs(theta)
        if self.kind == "log":
            return self.psi0 * np.exp(theta)
        if self.kind == "log10":
            return self.psi0 * 10.0**theta
        return (1.0 + theta) * self.psi0

    def to_theta(self, psi: np.ndarray) -> np.ndarray:
        """Inverse map; for "abs" the non-negative branch θ ≥ 0 (abs is not one-to-one)."""
        ratio = np.asarray(psi, dtype=float) / self.psi0
        if self.kind == "relative":
            return ratio - 1.0
        if self.kind == "abs":
            if np.any(ratio < 0.0):
                raise ConfigError("psi must have the sign of psi0 for the abs parametrization")
            return ratio
        if np.any(ratio <= 0.0):
            raise ConfigError(
                "psi must be non-zero with the sign of psi0 for a log parametrization"
            )
        return np.log(ratio) if self.kind == "log" else np.log10(ratio)


@dataclass(frozen=True, eq=False)
class ThetaLoss:
    """A loss of the design variable θ built from a loss of the tuning parameters ψ:
    ``ThetaLoss(loss_psi, par)(theta, seed) = loss_psi(par.to_psi(theta), seed)`` (picklable
    when ``loss_psi`` is)."""

    loss_psi: Callable[[np.ndarray, int], float]
    parametrization: Parametrization

    def __call__(self, theta: np.ndarray, seed: int) -> float:
        return self.loss_psi(self.parametrization.to_psi(theta), seed)
