"""Pure design functions: (kind, weights, Ts, actuator, VCO) -> discrete controller block.

A design never sees a structure: its only plant inputs are the actuator model (Table 2.1)
and the VCO (Table 2.2). New kinds register with :func:`register` in any module of this
package (found on first use of an unknown kind, no edit of this file needed):

    @register("hinf")
    def design_hinf(params, sample_time, actuator, vco) -> Controller: ...

``params`` arrive validated against nothing but the kind's own reader; use
:func:`take_float` / :func:`take_floats` to raise DesignError naming the key.
"""

from __future__ import annotations

import functools
import importlib
import math
import pkgutil
import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from vco_cosim.control.base import Controller, DiscreteStateSpaceController, NoController
from vco_cosim.control.estimator import DiscreteKalmanEstimator
from vco_cosim.control.kalman import DEFAULT_NOISE_RATIO, KalmanFilterDesign, kalman_gain
from vco_cosim.control.lqr import (
    DISCRETIZATIONS,
    Compensator,
    closed_loop_design_poles,
    discretize,
    lqg_compensator,
    lqr_gain,
)
from vco_cosim.errors import DesignError, plain
from vco_cosim.vco.checks import check_vco
from vco_cosim.vco.model import design_plant
from vco_cosim.vco.params import ActuatorParams, VCOParams

DesignFunction = Callable[[dict[str, Any], float, ActuatorParams, VCOParams], Controller]

_REGISTRY: dict[str, DesignFunction] = {}

#: LQR-Manual (section 4.7.1): Q = diag{1, 1, 1.5, 1}, R = 1e-4.
LQR_MANUAL: dict[str, Any] = {"Q": [1.0, 1.0, 1.5, 1.0], "R": 1.0e-4}
DEFAULT_BAND_HZ = (50.0, 1000.0)


def register(kind: str) -> Callable[[DesignFunction], DesignFunction]:
    """Decorator adding a design function under ``kind``."""

    def deco(fn: DesignFunction) -> DesignFunction:
        if kind in _REGISTRY and _REGISTRY[kind] is not fn:
            raise ValueError(f"controller kind {kind!r} registered twice")
        _REGISTRY[kind] = fn
        return fn

    return deco


_DISCOVERY_ERRORS: dict[str, str] = {}


def _discover() -> None:
    """Import every module of vco_cosim.control once, so their @register calls run."""
    if _DISCOVERY_ERRORS.get("done"):
        return
    _DISCOVERY_ERRORS["done"] = "1"
    package = importlib.import_module("vco_cosim.control")
    for info in pkgutil.iter_modules(package.__path__, "vco_cosim.control."):
        try:
            importlib.import_module(info.name)
        except Exception as exc:  # a broken optional module must not break other kinds
            _DISCOVERY_ERRORS[info.name] = f"{type(exc).__name__}: {exc}"


def available_kinds() -> list[str]:
    """Registered controller kinds (after discovering the package's modules)."""
    _discover()
    return sorted(_REGISTRY)


def design_controller(
    kind: str,
    params: Mapping[str, Any] | None,
    sample_time: float,
    actuator: ActuatorParams | None = None,
    vco: VCOParams | None = None,
    *,
    force: bool = False,
) -> Controller:
    """Design a controller of ``kind`` from the actuator model and the VCO alone (pure).

    A VCO that violates the band conditions (A4), (2.17)-(2.20) is refused with the reason
    (DesignError), or, with ``force``, accepted with a warning.
    """
    if kind not in _REGISTRY:
        _discover()
    if kind not in _REGISTRY:
        broken = [f"{m} ({e})" for m, e in _DISCOVERY_ERRORS.items() if m != "done"]
        hint = f"; modules that failed to import: {', '.join(broken)}" if broken else ""
        raise DesignError(
            f"unknown controller kind {kind!r}; known: {', '.join(available_kinds())}{hint}"
        )
    if not (
        isinstance(sample_time, int | float) and math.isfinite(sample_time) and sample_time > 0
    ):
        raise DesignError(f"sample_time must be finite and > 0, got {plain(sample_time)}")
    if params is not None and not isinstance(params, Mapping):
        raise DesignError(f"params must be a mapping, got {type(params).__name__}")
    act = actuator or ActuatorParams()
    v = vco or VCOParams()
    params = dict(params or {})
    if kind != "none":
        _vco_gate(act, v, params.get("band_hz", DEFAULT_BAND_HZ), force)
    return _REGISTRY[kind](params, float(sample_time), act, v)


def _vco_gate(act: ActuatorParams, vco: VCOParams, band: Any, force: bool) -> None:
    """Refuse a VCO violating (A4), (2.17)-(2.20) for the band; with ``force`` only warn."""
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        return  # the kind's own reader reports a malformed band_hz
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        return
    result = check_vco(act, vco, (lo, hi))
    if result.passed:
        return
    reasons = "; ".join(c.reason for c in result.failures())
    message = f"VCO unsuitable for band {lo:g}-{hi:g} Hz: {reasons}"
    if not force:
        raise DesignError(message + " (use --force to design anyway)")
    warnings.warn(message + " (designing anyway: --force)", stacklevel=3)


def take_float(params: dict[str, Any], key: str, default: float | None = None) -> float:
    """Pop params[key] as a finite float > 0, or raise DesignError naming it."""
    if key not in params:
        if default is None:
            raise DesignError(f"parameter {key!r} is required")
        return float(default)
    value = params.pop(key)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DesignError(f"parameter {key!r} must be a number, got {plain(value)}")
    if not (math.isfinite(value) and value > 0):
        raise DesignError(f"parameter {key!r} must be finite and > 0, got {plain(value)}")
    return float(value)


def take_floats(
    params: dict[str, Any], key: str, n: int, default: list[float] | None
) -> list[float]:
    """Pop params[key] as n finite floats > 0, or raise DesignError naming it."""
    value = params.pop(key, default)
    if value is None:
        raise DesignError(f"parameter {key!r} is required")
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != n:
        raise DesignError(f"parameter {key!r} must be a list of {n} numbers, got {plain(value)}")
    out = []
    for i, x in enumerate(value):
        if isinstance(x, bool) or not isinstance(x, int | float | np.floating):
            raise DesignError(f"parameter {key}[{i}] must be a number, got {plain(x)}")
        if not (math.isfinite(x) and x > 0):
            raise DesignError(f"parameter {key}[{i}] must be finite and > 0, got {plain(x)}")
        out.append(float(x))
    return out


def take_bool(params: dict[str, Any], key: str, default: bool) -> bool:
    """Pop a true/false switch; anything but a bool (e.g. the string "false") is refused."""
    value = params.pop(key, default)
    if not isinstance(value, bool):
        raise DesignError(f"parameter {key!r} must be true or false, got {value!r}")
    return value


def reject_unknown(params: dict[str, Any], kind: str) -> None:
    """DesignError naming any parameter a kind did not consume."""
    if params:
        raise DesignError(f"unknown parameter(s) for kind {kind!r}: {', '.join(sorted(params))}")


def require_nyquist(sample_time: float, band_hz: tuple[float, float]) -> None:
    """DesignError unless the Nyquist frequency 1/(2 Ts) lies above the controlled band."""
    if not 0.5 / sample_time > band_hz[1]:
        raise DesignError(
            f"sample_time {sample_time:g} s: Nyquist {0.5 / sample_time:g} Hz is not above "
            f"the band's upper edge {band_hz[1]:g} Hz"
        )


def take_band(params: dict[str, Any]) -> tuple[float, float]:
    band = params.pop("band_hz", DEFAULT_BAND_HZ)
    if not (hasattr(band, "__len__") and len(band) == 2):
        raise DesignError(f"parameter 'band_hz' must be [lower, upper] in Hz, got {plain(band)}")
    lo, hi = (float(b) for b in band)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise DesignError(f"parameter 'band_hz' must satisfy 0 < lower < upper, got {plain(band)}")
    return lo, hi


@register("none")
def design_none(
    params: dict[str, Any], sample_time: float, actuator: ActuatorParams, vco: VCOParams
) -> Controller:
    """The open loop, u = 0."""
    reject_unknown(params, "none")
    meta = {"method": "open loop (u = 0)", "actuator": actuator.to_dict(), "vco": vco.to_dict()}
    return NoController(sample_time, meta)


@register("lqr")
def design_lqr(
    params: dict[str, Any], sample_time: float, actuator: ActuatorParams, vco: VCOParams
) -> DiscreteStateSpaceController:
    """LQR (4.13)-(4.17) + steady-state Kalman filter on (2.8), discretised at sample_time.

    params: Q (4 floats > 0, default LQR-Manual), R (> 0, default 1e-4), noise_ratio
    (alias kalman_noise_ratio; Rn/Qn [(m/s^2)^2/N^2], default 1e-4, see
    kalman.DEFAULT_NOISE_RATIO), discretization ("tustin" default | "zoh" | "observer"),
    band_hz (default [50, 1000]). fs/2 must exceed the band.
    """
    p = dict(params)
    q = take_floats(p, "Q", 4, LQR_MANUAL["Q"])
    r = take_float(p, "R", LQR_MANUAL["R"])
    if "kalman_noise_ratio" in p:
        if "noise_ratio" in p:
            raise DesignError("give 'noise_ratio' or its alias 'kalman_noise_ratio', not both")
        p["noise_ratio"] = p.pop("kalman_noise_ratio")
    ratio = take_float(p, "noise_ratio", DEFAULT_NOISE_RATIO)
    method = p.pop("discretization", "tustin")
    if method not in DISCRETIZATIONS:
        raise DesignError(f"parameter 'discretization' must be one of {DISCRETIZATIONS}")
    band = take_band(p)
    reject_unknown(p, "lqr")
    require_nyquist(sample_time, band)
    settings = {"Q": q, "R": r, "noise_ratio": ratio, "discretization": method}
    return _build_lqr(settings, band, sample_time, actuator, vco)


def _build_lqr(
    settings: dict[str, Any],
    band: tuple[float, float],
    sample_time: float,
    actuator: ActuatorParams,
    vco: VCOParams,
) -> DiscreteStateSpaceController:
    """Solve (4.17) and the filter Riccati, discretise, and record the design."""
    plant = design_plant(actuator, vco)
    lqr = lqr_gain(plant, np.array(settings["Q"]), settings["R"])
    kf = _kalman(actuator, vco, settings["noise_ratio"])
    if settings["discretization"] == "observer":
        est = DiscreteKalmanEstimator(plant, kf.L, sample_time).with_state_feedback(lqr.K)
        disc = Compensator(est.A, est.B, est.C, est.D)
    else:
        comp = lqg_compensator(plant, lqr.K, kf.L)
        disc = discretize(comp, sample_time, settings["discretization"])
    disc_poles = np.linalg.eigvals(disc.A)
    # The unit circle is the exact stability limit; the compensator's slowest poles (its
    # filter's drift pair, 13 Hz at the default Rn/Qn) sit at |z| ~ 1 - 4e-3, eleven decades
    # beyond the rounding of a well-scaled 4 x 4 eigenvalue problem.
    if not np.all(np.abs(disc_poles) < 1.0):
        raise DesignError("LQR: discretised compensator has poles outside the unit circle")
    meta = {
        "method": "VCO-based LQR (4.13)-(4.17) + steady-state Kalman filter on (2.8)",
        "actuator": actuator.to_dict(),
        "vco": vco.to_dict(),
        "band_hz": list(band),
        **settings,
        "noise_ratio_units": "Rn/Qn [(m/s^2)^2 / N^2]",
        "K": lqr.K[0].tolist(),
        "L": kf.L[:, 0].tolist(),
        "lqr_poles": _pairs(lqr.poles),
        "kalman_poles": _pairs(kf.poles),
        "closed_loop_design_poles": _pairs(closed_loop_design_poles(plant, lqr.K, kf.L)),
        "discrete_compensator_poles": _pairs(disc_poles),
        "lqr_riccati_residual": lqr.residual,
        "kalman_riccati_residual": kf.residual,
        "kalman_1_minus_L3": kf.one_minus_l3,
        "kalman_identity_sqrt_rho_over_1_plus_rho": kf.identity_value,
    }
    return DiscreteStateSpaceController(disc.A, disc.B, disc.C, disc.D, sample_time, meta, "lqr")


@functools.lru_cache(maxsize=64)
def _kalman(actuator: ActuatorParams, vco: VCOParams, ratio: float) -> KalmanFilterDesign:
    """The filter does not depend on Q, R: cache it for tuning loops (SPSA, chapter 4)."""
    return kalman_gain(design_plant(actuator, vco), ratio)


def _pairs(z: np.ndarray) -> list[list[float]]:
    """Complex numbers as sorted [re, im] pairs (JSON-friendly)."""
    z = np.sort_complex(np.asarray(z, dtype=complex))
    return [[float(x.real), float(x.imag)] for x in z]
