"""Chapter 3 reproductions: robustness to actuator errors (Table 3.2, Figs 3.12-3.13).

- ``table3.2``: reduction at the ~146 Hz peak of the SDOF of Table 3.1 for Controller#3.1
  (kind ``hinf``, H-infinity on (2.8) without the uncertainty) and Controller#3.2 (kind
  ``hinf-robust``, the generalized plant of Fig. 3.2), at ErK/ErC = (0, 0), (50, -50) and
  the other corners, from the exact sampled-data FRF of the linearised rig (the physical
  actuator's k0, c0 changed, the controllers keep the nominal design).
- ``fig3.12`` / ``fig3.13``: index L (3.57) on the time-varying 2-DOF of Table 3.5 under
  white noise, VCO-Hinf (``hinf-robust``) vs VCO-SMC (``smc``), mean over seeds of the mean
  L in the first and the last third of the run, with its standard error over seeds.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.reproduce import Reproduction, reproduction

#: Table 3.2: (ErK %, ErC %) -> (Controller#3.1, Controller#3.2) reduction [dB]; None =
#: unstable in the thesis; points absent from the table are not given there.
THESIS_TABLE_3_2 = {(0, 0): (-31.3, -31.6), (50, -50): (None, -31.3)}
TABLE_3_2_POINTS = ((0, 0), (50, -50), (50, 50), (-50, 50), (-50, -50))
CONTROLLERS_3_2 = (("#3.1", "hinf"), ("#3.2", "hinf-robust"))

SDOF_T31: dict[str, Any] = {
    "simulation": {"step": 5e-5, "duration": 2.0, "seed": 1},
    "structure": {"preset": "sdof-t3.1"},
    "actuator": {"preset": "proof-mass"},
    "disturbance": {"kind": "white-noise", "variance": 1.0},
}


def _config(doc: dict[str, Any], controller: dict[str, Any], **actuator: float) -> Any:
    from vco_cosim.cosim.config import RigConfig

    full = {**doc, "controller": controller, "actuator": {**doc["actuator"], **actuator}}
    return RigConfig.from_dict(full, source="reproduction")


@reproduction("table3.2", "146 Hz peak reduction under actuator errors, Controllers #3.1/#3.2")
def table3_2(out_dir: Path, options: dict[str, Any]) -> Reproduction:
    from vco_cosim.analysis.robustness import robustness_map
    from vco_cosim.report.robustness_plot import plot_robustness_map

    levels = (-0.5, 0.0, 0.5)
    rows, figures = [], []
    for label, kind in CONTROLLERS_3_2:
        rmap = robustness_map(_config(SDOF_T31, {"kind": kind}), levels, levels)
        figures.append(plot_robustness_map(rmap, out_dir / f"table3_2_{kind}.png"))
        column = rmap.reduction_columns()[0]
        cells = rmap.table.set_index(["erk_pct", "erc_pct"])
        for erk, erc in TABLE_3_2_POINTS:
            cell = cells.loc[(float(erk), float(erc))]
            thesis = THESIS_TABLE_3_2.get((erk, erc), (math.nan, math.nan))
            value = thesis[0] if label == "#3.1" else thesis[1]
            stable = bool(cell["stable"])
            rows.append(
                {
                    "controller": label,
                    "kind": kind,
                    "erk": erk,
                    "erc": erc,
                    "stable": stable,
                    "thesis_stable": None
                    if (erk, erc) not in THESIS_TABLE_3_2
                    else value is not None,
                    "thesis": None if value is None or math.isnan(value) else value,
                    "ours": float(cell[column]) if stable else None,
                    "unit": "dB",
                }
            )
    notes = [f"peak at {rmap.peaks_hz[0]:.1f} Hz; {rmap.notes[0]}"]
    return Reproduction("table3.2", "146 Hz peak reduction, ErK x ErC", rows, figures, notes)


TV2DOF: dict[str, Any] = {
    "simulation": {"step": 5e-5, "duration": 60.0, "seed": 1},
    "structure": {"preset": "tv2dof-t3.5"},
    "actuator": {"preset": "proof-mass"},
    "disturbance": {"kind": "white-noise", "variance": 1.0},
}
CONTROLLERS_3_4 = (("VCO-Hinf", "hinf-robust"), ("VCO-SMC", "smc"))
WINDOWS = ("first third", "last third")


def _windows_of_run(job: tuple[str, float, float, int, float]) -> tuple[bool, list[float]]:
    """One seeded run: (stable, [mean L over the first third, over the last third])."""
    from vco_cosim.cosim.runner import run_config
    from vco_cosim.metrics import performance_index, window_mean

    kind, erk, erc, seed, duration = job
    doc = {**TV2DOF, "simulation": {**TV2DOF["simulation"], "seed": seed, "duration": duration}}
    result = run_config(_config(doc, {"kind": kind}, stiffness_error=erk, damping_error=erc))
    if not result.stable:
        return False, [math.nan, math.nan]
    L = performance_index(result.data["acceleration"].to_numpy(), 1.0 / result.step)
    return True, [window_mean(L, w) for w in WINDOWS]


def _index_rows(fig: str, erk: float, erc: float, options: dict[str, Any]) -> Reproduction:
    quick = bool(options.get("quick"))
    seeds = int(options.get("seeds", 4 if quick else 20))
    duration = float(options.get("duration", 6.0 if quick else TV2DOF["simulation"]["duration"]))
    kinds = [("none", "none"), *CONTROLLERS_3_4]
    jobs = [(kind, erk, erc, s, duration) for _, kind in kinds for s in range(1, seeds + 1)]
    workers = max(1, min(len(jobs), os.cpu_count() or 1))
    with ProcessPoolExecutor(workers) as pool:
        results = list(pool.map(_windows_of_run, jobs))
    rows = []
    for i, (label, kind) in enumerate(kinds):
        chunk = results[i * seeds : (i + 1) * seeds]
        stable = all(ok for ok, _ in chunk)
        values = np.array([w for _, w in chunk], dtype=float)
        for j, window in enumerate(WINDOWS):
            col = values[:, j]
            rows.append(
                {
                    "controller": label,
                    "kind": kind,
                    "erk": 100 * erk,
                    "erc": 100 * erc,
                    "window": window,
                    "stable": stable,
                    "seeds": seeds,
                    "thesis": None,
                    "ours": float(np.mean(col)) if stable else None,
                    "sem": float(np.std(col, ddof=1) / math.sqrt(seeds)) if stable else None,
                    "unit": "(m/s^2)^2 s",
                }
            )
    notes = [
        f"{seeds} seeds x {duration:g} s at 20 kHz, Table 3.5 masses +-20 % with the preset's"
        " period; L per 1000 samples (3.57); the thesis shows these as curves only (Figs 3.12,"
        " 3.13), so 'thesis' is empty"
    ]
    return Reproduction(
        fig, f"index L, ErK = {100 * erk:g} %, ErC = {100 * erc:g} %", rows, [], notes
    )


@reproduction("fig3.12", "index L on the time-varying 2-DOF, ErK = ErC = 0")
def fig3_12(out_dir: Path, options: dict[str, Any]) -> Reproduction:
    return _index_rows("fig3.12", 0.0, 0.0, options)


@reproduction("fig3.13", "index L on the time-varying 2-DOF, ErK = 50 %, ErC = -50 %")
def fig3_13(out_dir: Path, options: dict[str, Any]) -> Reproduction:
    return _index_rows("fig3.13", 0.5, -0.5, options)
