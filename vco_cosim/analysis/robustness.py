"""Robustness map: stability and peak reduction over actuator errors ErK x ErC.

The controller keeps its NOMINAL design; the PHYSICAL actuator's k0 and c0 are varied by
ErK and ErC (fractions: 0.5 = +50 %), as in Tables 3.2, 3.3, 3.6 and 3.7.

Linear rigs (every FMU has Model Exchange and passes :func:`is_lti`): the structure and
actuator FMUs are linearised (:func:`~vco_cosim.analysis.linearize.linearize_fmu`) and
coupled (:func:`couple`), or the monolithic rig FMU is linearised; each cell's loop is
closed exactly in sampled-data form (:func:`~vco_cosim.analysis.frf.close_loop_sampled`).
A cell is stable when the discrete closed loop's spectral radius is below 1; its
reduction at each open-loop peak is closed - open in dB (``peak_table``,
``same_frequency``), both loops with that cell's physical actuator.

Other rigs (time-varying or non-linear structures, CS-only vendor FMUs) fall back to
co-simulation: an open-loop and a closed-loop run per cell, H1 estimates, and the run's
stability verdict (divergence, or sustained growth of L (3.57)).

An unstable cell has no reduction (NaN: empty in the CSV, "unstable" in the heat map).
The map's purpose is to find such cells; :attr:`RobustnessMap.nominal` says whether the
configuration's own cell is one (``vco-cosim robustness`` exits 3 only then).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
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
from vco_cosim.analysis.linear_rig import RigModels, couple, is_lti, rig_models
from vco_cosim.analysis.peaks import peak_table
from vco_cosim.errors import ConfigError, FmuError

StateSpace = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
Method = Literal["auto", "linear", "simulate"]
DEFAULT_ERRORS_PCT = (-50.0, -25.0, 0.0, 25.0, 50.0)
PEAK_MATCH = 0.05  # a cell's peak belongs to a reference peak within +-5 % in frequency
GRID_POINTS = 2000

__all__ = [
    "DEFAULT_ERRORS_PCT",
    "RobustnessMap",
    "couple",
    "is_lti",
    "robustness_map",
]


# --- the map ---------------------------------------------------------------------------------


@dataclass
class RobustnessMap:
    """One row per (ErK, ErC) cell: stable, spectral radius, reduction at each peak."""

    table: pd.DataFrame
    peaks_hz: list[float]
    method: str
    controller_kind: str
    notes: list[str] = field(default_factory=list)
    #: the configuration's own cell (its ErK, ErC): erk_pct, erc_pct, stable, spectral_radius
    nominal: dict[str, Any] = field(default_factory=dict)

    def reduction_columns(self) -> list[str]:
        return [c for c in self.table.columns if c.startswith("reduction_db@")]

    def unstable_cells(self) -> list[tuple[float, float]]:
        """(ErK, ErC) [%] of every unstable cell of the map."""
        bad = self.table[~self.table["stable"].astype(bool)]
        return [(float(k), float(c)) for k, c in zip(bad["erk_pct"], bad["erc_pct"], strict=True)]


def frequency_grid(band: tuple[float, float], a_continuous: Any = None) -> np.ndarray:
    """A log grid over the band, refined around each lightly damped mode of A in the band
    (+-max(10 zeta, 1 %) of its frequency at 1/2000 of it), so sharp peaks are resolved."""
    parts = [np.geomspace(band[0], band[1], GRID_POINTS)]
    if a_continuous is not None:
        for lam in np.linalg.eigvals(np.asarray(a_continuous, float)):
            f0 = abs(lam) / (2 * math.pi)
            if lam.imag <= 0 or not band[0] <= f0 <= band[1]:
                continue
            width = max(10.0 * -lam.real / abs(lam), 0.01) * f0
            parts.append(np.arange(f0 - width, f0 + width, f0 / 2000.0))
    f = np.unique(np.concatenate(parts))
    return f[(f >= band[0]) & (f <= band[1])]


def _peak_columns(peaks: Sequence[float]) -> list[str]:
    return [f"reduction_db@{p:.1f}Hz" for p in peaks]


def _match(reference: Sequence[float], cell: pd.DataFrame) -> list[float]:
    """Reduction of the cell's peak nearest each reference peak (NaN if none within 5 %)."""
    out = []
    for f_ref in reference:
        if cell.empty:
            out.append(math.nan)
            continue
        i = int(np.argmin(np.abs(cell["peak_hz"].to_numpy() - f_ref)))
        close = abs(cell["peak_hz"].iloc[i] - f_ref) <= PEAK_MATCH * f_ref
        out.append(float(cell["reduction_db"].iloc[i]) if close else math.nan)
    return out


Cell = tuple[np.ndarray, np.ndarray, np.ndarray, bool, float]


class _LinearCells:
    """Exact sampled-data closed loops of the linear rig, cell by cell."""

    def __init__(self, models: RigModels, controller: Any, ts: float, band: tuple) -> None:
        self.models, self.controller, self.ts = models, controller, ts
        self.structure = None if models.actuator is None else models.main.linearize()
        self.f = frequency_grid(band, models.plant(self.structure)[0])

    def __call__(self, erk: float, erc: float) -> Cell:
        """(f, open dB, closed dB, stable, spectral radius) of one cell."""
        plant = self.models.with_errors(erk, erc).plant(self.structure)
        hold = self.models.disturbance_hold
        open_loop = close_loop_sampled(plant, None, self.ts, disturbance_hold=hold)
        closed = close_loop_sampled(plant, self.controller, self.ts, disturbance_hold=hold)
        radius = spectral_radius(closed[0])
        h_open = discrete_frf(*open_loop, self.ts, self.f)
        h_closed = discrete_frf(*closed, self.ts, self.f)
        return self.f, frf_db(h_open), frf_db(h_closed), radius < 1.0, radius


class _SimulatedCells:
    """Open- and closed-loop co-simulation per cell, H1 estimates; stable = not diverged."""

    def __init__(self, cfg: Any, controller: Any | None) -> None:
        self.cfg, self.controller = cfg, controller

    def __call__(self, erk: float, erc: float) -> Cell:
        from vco_cosim.cosim.master import NullController
        from vco_cosim.cosim.runner import run_config

        actuator = replace(self.cfg.actuator, stiffness_error=erk, damping_error=erc)
        cfg = replace(self.cfg, actuator=actuator)
        opened = run_config(cfg, NullController(cfg.step))
        closed = run_config(cfg, self.controller)
        n = h1_segment(cfg.n_steps + 1, cfg.sample_rate)
        f, h_open, _ = estimate_from_result(opened.data, nperseg=n)
        if not closed.stable:  # diverged or growing: no response to estimate
            return f, frf_db(h_open), np.full(f.shape, math.nan), False, math.nan
        _, h_closed, _ = estimate_from_result(closed.data, nperseg=n)
        return f, frf_db(h_open), frf_db(h_closed), True, math.nan


def h1_segment(n_samples: int, fs: float, averages: int = 8) -> int:
    """Welch segment for the fallback: the default (df ~ 0.15 Hz) when the record holds
    ``averages`` segments at 75 % overlap, else the largest power of two that does (a
    single-segment H1 is too noisy for peak finding; coarser df biases sharp peaks low)."""
    from vco_cosim.analysis.frf import default_nperseg

    fit = n_samples / (1.0 + (averages - 1) / 4.0)
    return int(min(default_nperseg(fs), 2 ** max(int(math.floor(math.log2(fit))), 4)))


def choose_method(models: RigModels, horizon: float, method: Method) -> tuple[str, str]:
    """("linear" | "simulate", reason)."""
    if method == "simulate":
        return "simulate", "simulation + H1 (requested)"
    if not models.linearizable:
        if method == "linear":
            raise FmuError("robustness --method linear: an FMU of the rig has no Model Exchange")
        return "simulate", "an FMU has no Model Exchange interface: simulation + H1"
    if method == "linear":
        return "linear", "exact sampled-data FRF of the linearised rig (requested)"
    parts = [models.main] + ([models.actuator] if models.actuator else [])
    for part in parts:
        if not is_lti(part, horizon):
            return "simulate", f"{part.path.name} is not linear time-invariant: simulation + H1"
    return "linear", "exact sampled-data FRF of the linearised rig (LTI check passed)"


def robustness_map(
    cfg: Any,
    erk: Sequence[float] = tuple(e / 100 for e in DEFAULT_ERRORS_PCT),
    erc: Sequence[float] = tuple(e / 100 for e in DEFAULT_ERRORS_PCT),
    controller: Any | None = None,
    method: Method = "auto",
    progress: bool = False,
) -> RobustnessMap:
    """The ErK x ErC map (fractions) for ``cfg``'s structure and its nominal controller
    (or ``controller``): stability and reduction [dB] at the configured open-loop peaks."""
    for name, values in (("erk", erk), ("erc", erc)):
        if not values or any(not math.isfinite(v) or v <= -1.0 for v in values):
            raise ConfigError(f"robustness --{name}: values must be finite and > -100 %")
    models, nominal_controller = models_and_controller(cfg)
    controller = nominal_controller if controller is None else controller
    chosen, reason = choose_method(models, cfg.duration, method)
    if chosen == "linear" and not all(hasattr(controller, m) for m in "ABCD"):
        chosen, reason = "simulate", "the controller is not linear: simulation + H1"
    cells = (
        _LinearCells(models, controller, cfg.step, cfg.band)
        if chosen == "linear"
        else _SimulatedCells(cfg, controller)
    )
    erk0, erc0 = cfg.actuator.stiffness_error, cfg.actuator.damping_error
    f, open_db, closed_db, stable0, radius0 = cells(erk0, erc0)
    reference = peak_table(f, open_db, closed_db, *cfg.band)["peak_hz"].tolist()
    nominal = {"erk_pct": 100 * erk0, "erc_pct": 100 * erc0, "stable": bool(stable0),
               "spectral_radius": radius0}  # fmt: skip
    rows = []
    for k, c in _iterate(erk, erc, progress):
        f, open_db, closed_db, stable, radius = cells(k, c)
        table = peak_table(f, open_db, closed_db, *cfg.band)
        reductions = _match(reference, table) if stable else [math.nan] * len(reference)
        rows.append([100 * k, 100 * c, stable, radius, *reductions])
    columns = ["erk_pct", "erc_pct", "stable", "spectral_radius", *_peak_columns(reference)]
    kind = str(getattr(controller, "kind", type(controller).__name__))
    notes = [reason]
    if chosen == "simulate":
        n = h1_segment(cfg.n_steps + 1, cfg.sample_rate)
        notes.append(
            f"H1 with nperseg = {n} (df = {cfg.sample_rate / n:.3g} Hz): sharp peaks "
            "read low by about (df / (zeta fn))^2 / 3; lengthen the run to refine"
        )
    return RobustnessMap(
        pd.DataFrame(rows, columns=columns), reference, chosen, kind, notes, nominal
    )


def models_and_controller(cfg: Any) -> tuple[RigModels, Any]:
    """The rig's linear-analysis view and the nominal controller of ``cfg``."""
    from vco_cosim.cosim.rig import build_rig
    from vco_cosim.cosim.runner import design_from_config

    with build_rig(cfg) as rig:
        return rig_models(rig), design_from_config(cfg, rig)


def _iterate(erk: Sequence[float], erc: Sequence[float], progress: bool) -> Iterator:
    from tqdm import tqdm

    pairs = [(k, c) for k in erk for c in erc]
    yield from tqdm(pairs, desc="robustness", unit="cell", disable=not progress)
