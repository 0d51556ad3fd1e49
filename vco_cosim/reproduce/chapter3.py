"""Chapter 3 reproductions: robustness to actuator errors (Table 3.2, Figs 3.12-3.13).

- ``table3.2``: reduction at the ~146 Hz peak of the SDOF of Table 3.1 for Controller#3.1
  (kind ``hinf``, H-infinity on (2.8) without the uncertainty) and Controller#3.2 (kind
  ``hinf-robust``, the generalized plant of Fig. 3.2), at ErK/ErC = (0, 0), (50, -50) and
  the other corners, from the exact sampled-data FRF of the linearised rig (the physical
  actuator's k0, c0 changed, the controllers keep the nominal design).
- ``fig3.12`` / ``fig3.13``: index L (3.57) on the time-varying 2-DOF of Table 3.5 under
  white noise, VCO-Hinf (``hinf-robust``) vs VCO-SMC (``smc``), mean over seeds of the mean
  L in the first and the last third of the run, with its standard error over seeds, and
  the mean L vs time per controller as PNG (like Figs 3.12(b), 3.13(b)). Full: 20 seeds x
  40 s with the masses' period = the run length (40 s, the preset's value); quick: 4 x 4 s.
  Each controller is designed once (nominal actuator + VCO) and shipped to the workers.
"""

from __future__ import annotations

import math
import os
import time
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
        # the design needs only the nominal actuator, the VCO and the step: share it
        cfg = _config(SDOF_T31, {"kind": "none"})
        rmap = robustness_map(cfg, levels, levels, controller=_design(kind))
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
    "simulation": {"step": 5e-5, "duration": 40.0, "seed": 1},
    "structure": {"preset": "tv2dof-t3.5"},
    "actuator": {"preset": "proof-mass"},
    "disturbance": {"kind": "white-noise", "variance": 1.0},
}
#: Full run: seeds x duration [s]. The masses' period is set to the run length: 40 s in the
#: full run (the preset's value), compressed to the run in quick / shorter runs.
FULL_SEEDS, FULL_DURATION = 20, 40.0
QUICK_SEEDS, QUICK_DURATION = 4, 4.0
CONTROLLERS_3_4 = (("VCO-Hinf", "hinf-robust"), ("VCO-SMC", "smc"))
#: A controlled run whose largest L_i exceeds this multiple of the passive run's largest
#: (same seed) is counted unstable even below the divergence bound: it is growing.
GROWTH_LIMIT = 10.0
WINDOWS = ("first third", "last third")
#: Figs 3.12-3.13 (curves only): what the thesis reports, per (ErK, ErC).
THESIS_FINDING = {
    (0, 0): "both controllers stable, attenuating and about equal",
    (50, -50): "VCO-SMC keeps its attenuation; VCO-Hinf deteriorates (around 30 s)",
}


def _tv_doc(seed: int, duration: float, period: float) -> dict[str, Any]:
    structure = {**TV2DOF["structure"], "parameters": {"mass_period": period}}
    sim = {**TV2DOF["simulation"], "seed": seed, "duration": duration}
    return {**TV2DOF, "simulation": sim, "structure": structure}


_DESIGNS: dict[str, Any] = {}


def _design(kind: str) -> Any:
    """The controller of ``kind`` from the nominal actuator and the VCO at 20 kHz (cached per
    process; it depends on neither the structure, the seed nor the actuator error, so
    Table 3.2 and Figs 3.12-3.13 share it)."""
    if kind not in _DESIGNS:
        from vco_cosim.cosim.rig import build_rig
        from vco_cosim.cosim.runner import design_from_config

        cfg = _config(_tv_doc(1, 1.0, 1.0), {"kind": kind})
        with build_rig(cfg) as rig:
            _DESIGNS[kind] = design_from_config(cfg, rig)
    return _DESIGNS[kind]


def _index_of_run(job: tuple[str, float, float, int, float, float]) -> tuple[bool, np.ndarray]:
    """One seeded run: (stable, L_i (3.57) of the run; NaN-padded when it diverged)."""
    from vco_cosim.cosim.runner import run_config
    from vco_cosim.metrics import performance_index

    kind, erk, erc, seed, duration, period = job
    cfg = _config(
        _tv_doc(seed, duration, period), {"kind": kind}, stiffness_error=erk, damping_error=erc
    )
    result = run_config(cfg, _design(kind))
    count = int(round(duration / TV2DOF["simulation"]["step"])) // 1000
    L = np.full(count, np.nan)
    y = result.data["acceleration"].to_numpy()
    part = performance_index(y[np.isfinite(y)], 1.0 / result.step)
    L[: part.size] = part
    return bool(result.stable), L


def _index_rows(
    fig: str, erk: float, erc: float, out_dir: Path, options: dict[str, Any]
) -> Reproduction:
    from vco_cosim.metrics import window_mean
    from vco_cosim.report.plots import plot_index

    quick = bool(options.get("quick"))
    seeds = int(options.get("seeds", QUICK_SEEDS if quick else FULL_SEEDS))
    duration = float(options.get("duration", QUICK_DURATION if quick else FULL_DURATION))
    period = float(options.get("mass_period", duration))
    kinds = [("none", "none"), *CONTROLLERS_3_4]
    jobs = [(kind, erk, erc, s, duration, period) for _, kind in kinds for s in range(1, seeds + 1)]
    workers = int(options.get("workers", max(1, min(len(jobs), os.cpu_count() or 1))))
    t0 = time.perf_counter()
    for _, kind in kinds:  # design once here; the workers get the designs with the jobs
        _design(kind)
    with ProcessPoolExecutor(workers, initializer=_seed_designs, initargs=(_DESIGNS,)) as pool:
        results = list(pool.map(_index_of_run, jobs))
    wall = time.perf_counter() - t0
    rows, curves, finding = [], {}, THESIS_FINDING.get((round(100 * erk), round(100 * erc)))
    passive = np.array([c for _, c in results[:seeds]], dtype=float)
    for i, (label, kind) in enumerate(kinds):
        chunk = results[i * seeds : (i + 1) * seeds]
        L = np.array([c for _, c in chunk], dtype=float)
        # growth within the divergence bound counts as unstable too (GROWTH_LIMIT)
        growth = float(np.nanmax(np.nanmax(L, axis=1) / np.nanmax(passive, axis=1)))
        stable = all(ok for ok, _ in chunk) and growth < GROWTH_LIMIT
        curves[label] = np.mean(L, axis=0)
        for window in WINDOWS:
            col = np.array([window_mean(row, window) for row in L])
            rows.append(
                {
                    "controller": label,
                    "kind": kind,
                    "erk": 100 * erk,
                    "erc": 100 * erc,
                    "window": window,
                    "stable": stable,
                    "max_vs_none": growth,
                    "seeds": seeds,
                    "thesis": None,
                    "ours": float(np.mean(col)) if stable else None,
                    "sem": float(np.std(col, ddof=1) / math.sqrt(seeds))
                    if stable and seeds > 1
                    else None,
                    "unit": "(m/s^2)^2 s",
                }
            )
    title = f"{fig}: mean L over {seeds} seeds, ErK = {100 * erk:g} %, ErC = {100 * erc:g} %"
    figure = plot_index(curves, 20e3, 1000, out_dir / f"{fig.replace('.', '_')}_index.png", title)
    notes = [
        f"{seeds} seeds x {duration:g} s at 20 kHz ({wall:.0f} s wall, {workers} workers); Table"
        f" 3.5 masses +-20 %, phases 0/pi, period {period:g} s (the thesis gives none; one full"
        " period per run, so m1 is lightest and m2 heaviest at 3/4 of the run, inside the last"
        " third: at 30 s of the full 40 s run, where Fig. 3.13 shows VCO-Hinf deteriorate);"
        " unit-variance white"
        " noise on m2; L per 1000 samples (3.57), mean over the first / last third of the"
        " intervals, sem = standard error over seeds; stable = no divergence and max L_i <"
        f" {GROWTH_LIMIT:g} x the passive run's (max_vs_none = worst ratio over seeds)",
        "thesis (Figs 3.12/3.13, curves only, so 'thesis' is empty): "
        + (finding or "not stated for this point"),
    ]
    notes.append(_verdict(rows))
    return Reproduction(
        fig, f"index L, ErK = {100 * erk:g} %, ErC = {100 * erc:g} %", rows, [figure], notes
    )


def _seed_designs(designs: dict[str, Any]) -> None:
    _DESIGNS.update(designs)


def _verdict(rows: list[dict[str, Any]]) -> str:
    """Last third: VCO-SMC vs VCO-Hinf, difference against its standard error."""
    last = {r["controller"]: r for r in rows if r["window"] == "last third"}
    smc, hinf = last["VCO-SMC"], last["VCO-Hinf"]
    if not hinf["stable"] and smc["stable"]:
        return (
            f"last third: VCO-Hinf unstable (L grows to {hinf['max_vs_none']:.3g} x the passive"
            f" maximum), VCO-SMC stable at {smc['ours'] / last['none']['ours']:.3f} x none"
        )
    if smc["ours"] is None or hinf["ours"] is None or smc["sem"] is None or hinf["sem"] is None:
        return "last third: no comparison (a controller unstable or one seed only)"
    diff = hinf["ours"] - smc["ours"]
    se = math.hypot(smc["sem"], hinf["sem"])
    return (
        f"last third: VCO-Hinf - VCO-SMC = {diff:.3g} +- {se:.2g} (standard error of the"
        f" difference); VCO-SMC/none = {smc['ours'] / last['none']['ours']:.3f},"
        f" VCO-Hinf/none = {hinf['ours'] / last['none']['ours']:.3f}"
    )


@reproduction("fig3.12", "index L on the time-varying 2-DOF, ErK = ErC = 0")
def fig3_12(out_dir: Path, options: dict[str, Any]) -> Reproduction:
    return _index_rows("fig3.12", 0.0, 0.0, out_dir, options)


@reproduction("fig3.13", "index L on the time-varying 2-DOF, ErK = 50 %, ErC = -50 %")
def fig3_13(out_dir: Path, options: dict[str, Any]) -> Reproduction:
    return _index_rows("fig3.13", 0.5, -0.5, out_dir, options)
