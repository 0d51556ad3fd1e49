"""Frequency-response study of a rig configuration: open and closed loop, peaks, reductions.

Two routes to the disturbance -> damping-point acceleration response:

- **estimate**: simulate the open and the closed loop under the configured disturbance
  (white noise -> H1 estimate, sweep -> ratio of spectra) - works for any rig, linear or
  not, ours or a vendor's;
- **exact**: for a linear time-invariant rig with a linear controller, the sampled-data
  closed loop of the linearised FMUs (:mod:`vco_cosim.analysis.linear_rig`), evaluated on
  the unit circle - noise-free, and the same loop the master runs.

``method="auto"`` takes the exact route where it applies and always runs the estimate
too when asked to (``simulate=True``), so both can be compared.

An unstable closed loop has no frequency response and no reduction: ``stable`` is False
(exact route: spectral radius of the sampled closed loop >= 1; estimate: the closed-loop
run diverged or its L (3.57) grew, see :func:`~vco_cosim.cosim.master.simulate`), the
closed-loop levels are NaN and ``stability`` says why.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import pandas as pd

from vco_cosim.analysis.frf import (
    close_loop_sampled,
    discrete_frf,
    estimate_from_result,
    frf_db,
    spectral_radius,
)
from vco_cosim.analysis.linear_rig import lti_model
from vco_cosim.analysis.peaks import peak_table
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import SimulationResult, simulate
from vco_cosim.cosim.rig import Rig, build_rig
from vco_cosim.cosim.runner import design_from_config
from vco_cosim.errors import ConfigError

Method = Literal["auto", "exact", "estimate"]


@dataclass
class FrfStudy:
    """Open/closed-loop FRF on one frequency grid, its peak table and provenance."""

    freq_hz: np.ndarray
    open_db: np.ndarray
    closed_db: np.ndarray
    method: str
    peaks: pd.DataFrame
    estimate: dict[str, np.ndarray] = field(default_factory=dict)
    runs: dict[str, SimulationResult] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    stable: bool = True
    #: why the closed loop is (un)stable, e.g. "spectral radius 1.0213 >= 1"
    stability: str = ""

    def table(self) -> pd.DataFrame:
        """frf.csv: freq_hz, open_db, closed_db (+ the estimate on its own grid, if any)."""
        return pd.DataFrame(
            {"freq_hz": self.freq_hz, "open_db": self.open_db, "closed_db": self.closed_db}
        )


def exact_grid(band: tuple[float, float], n: int = 6000) -> np.ndarray:
    """Log-spaced grid from a decade below to past twice the band's upper edge."""
    lo, hi = band
    return np.geomspace(max(lo / 10.0, 1.0), 2.5 * hi, n)


def _disturbance_hold(rig: Rig) -> str:
    return "foh" if rig.interpolates_disturbance() else "zoh"


def _linear_controller(controller: Any) -> tuple | None:
    if all(hasattr(controller, m) for m in ("A", "B", "C", "D")):
        return controller.A, controller.B, controller.C, controller.D
    return None


def exact_frf(
    rig: Rig, controller: Any, cfg: RigConfig, freq_hz: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(open, closed) complex FRFs from the linearised rig and the spectral radius of the
    sampled closed loop, or None where not applicable."""
    ctrl = _linear_controller(controller)
    if ctrl is None:
        return None
    model = lti_model(rig, cfg.duration)
    if model is None:
        return None
    hold = _disturbance_hold(rig)
    out = []
    for k in (None, ctrl):
        A, B, C, D = close_loop_sampled(model, k, cfg.step, disturbance_hold=hold)
        out.append(discrete_frf(A, B, C, D, cfg.step, freq_hz))
    return out[0], out[1], spectral_radius(A)


def _estimate(cfg: RigConfig, rig: Rig, controller: Any) -> tuple[dict, dict[str, Any]]:
    kind = cfg.disturbance.kind
    if kind not in ("white-noise", "sweep"):
        raise ConfigError(
            f"[disturbance] kind = {kind!r}: an FRF estimate needs 'white-noise' or 'sweep'"
        )
    method = "h1" if kind == "white-noise" else "sweep"
    runs = {
        "open": simulate(rig, None, cfg.duration, cfg.step),
        "closed": simulate(rig, controller, cfg.duration, cfg.step),
    }
    est: dict[str, np.ndarray] = {}
    if not runs["open"].stable:
        raise ConfigError(f"the open-loop run diverged: {runs['open'].message}")
    for name, res in runs.items():
        if not res.stable:  # the closed loop: no response to estimate
            est[f"{name}_db"] = est[f"{name}_coherence"] = np.full(est["freq_hz"].shape, np.nan)
            continue
        f, h, coh = estimate_from_result(res.data, method=method)
        est["freq_hz"], est[f"{name}_db"], est[f"{name}_coherence"] = f, frf_db(h), coh
    return est, runs


def frf_study(cfg: RigConfig, method: Method = "auto", simulate_too: bool = True) -> FrfStudy:
    """Open/closed-loop FRF of ``cfg``'s rig and controller, with the open-loop peak table."""
    if method not in ("auto", "exact", "estimate"):
        raise ConfigError(f"--method must be auto, exact or estimate, not {method!r}")
    with build_rig(cfg) as rig:
        controller = design_from_config(cfg, rig)
        exact = None
        if method in ("auto", "exact"):
            grid = exact_grid(cfg.band)
            exact = exact_frf(rig, controller, cfg, grid)
            if exact is None and method == "exact":
                raise ConfigError(
                    "no exact FRF: it needs a linear controller and a linear time-invariant"
                    " rig with Model-Exchange FMUs; use --method estimate"
                )
        est, runs, notes = {}, {}, []
        exact_stable = exact is None or exact[2] < 1.0
        if exact is None or (simulate_too and method == "auto" and exact_stable):
            est, runs = _estimate(cfg, rig, controller)
        elif simulate_too and method == "auto":
            notes.append("estimate skipped: the closed loop is unstable")
    if exact is not None:
        f, open_db, closed_db, used = grid, frf_db(exact[0]), frf_db(exact[1]), "exact"
    else:
        f, open_db, closed_db, used = est["freq_hz"], est["open_db"], est["closed_db"], "estimate"
    stable, why = _stability(exact, runs)
    if not stable:
        closed_db = np.full(f.shape, np.nan)
    peaks = peak_table(f, open_db, closed_db, fmin=cfg.band[0], fmax=cfg.band[1])
    return FrfStudy(f, open_db, closed_db, used, peaks, est, runs, notes, stable, why)


def _stability(exact: tuple | None, runs: dict[str, SimulationResult]) -> tuple[bool, str]:
    """(stable, why) of the closed loop: the exact loop's spectral radius, and the verdict
    of the closed-loop co-simulation where it ran."""
    parts, stable = [], True
    if exact is not None:
        radius = exact[2]
        stable = radius < 1.0
        relation = "<" if stable else ">="
        parts.append(f"spectral radius of the sampled closed loop {radius:.6g} {relation} 1")
    closed = runs.get("closed")
    if closed is not None and not closed.stable:
        stable = False
        parts.append(f"closed-loop run {closed.message}")
    return stable, "; ".join(parts)
