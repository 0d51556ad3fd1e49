"""Chapter 4 reproductions: SPSA tuning with the RCO (Table 4.3) and its peaks (Table 4.4).

table4.3 - 16 trials of SPSA (Table 4.2, 1500 iterations) on the loss (4.18) of the RCO
rig, 2.56 s at 20 kHz, unit-variance white disturbance held over each step; loss on the
linear-rig fast path (equal to the FMU co-simulation, tests/tuning/test_linear_rig.py).
table4.4 - peak reductions of LQR-Manual, our tuned LQR-SPSA (the best of the trials of
table4.3 by exact E[J] (4.18); thesis method ψ = Ψ0 abs(θ), Table 4.2 gains), the
controller from the trials' mean weights (as Table 4.3 reports them) and the Table 4.3
weights on the RCO and Structure#5, from the exact sampled-data FRF (disturbance ->
acceleration) of the linearised rig (:func:`vco_cosim.analysis.close_loop_sampled`, ZOH
disturbance); each controller's exact E[J] on the RCO and its ratio to LQR-Manual's.

table4.4 runs its own tuning into its own ``--out`` folder (``tuning_result.json``,
``history.csv``; reused from there while the key matches): it never reads another
reproduction's folder, so what it reports is what it computed. The tuning's loss uses the
lean LQR design (:class:`~vco_cosim.tuning.rco.LqrDesigner`, ``lean``): the realised SPSA
trials differ from the refined design's in rounding only (SPSA amplifies that; their
statistics do not change); the Table 4.4 controllers are designed in full.
"""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.atomic import write_json
from vco_cosim.reproduce import Reproduction, reproduction, standard_error

THESIS_43 = {"J0": 2.0176, "J_final": 0.8462, "q1": 3.0521, "q2": 4.0298, "q3": 13.8072,
             "q4": 4.1332, "r": 0.0019}  # fmt: skip
THESIS_WEIGHTS = (3.0521, 4.0298, 13.8072, 4.1332, 0.0019)
MANUAL_WEIGHTS = (1.0, 1.0, 1.5, 1.0, 1.0e-4)
THESIS_44 = {
    ("LQR-Manual", "RCO", 146.0): -22.33,
    ("LQR-Manual", "S5", 156.0): -18.21,
    ("LQR-Manual", "S5", 407.0): -3.02,
    ("LQR-SPSA", "RCO", 146.0): -23.59,
    ("LQR-SPSA", "S5", 156.0): -19.35,
    ("LQR-SPSA", "S5", 407.0): -2.30,
}
PEAKS = {"RCO": (146.0,), "S5": (156.0, 407.0)}
CACHE_VERSION = 4  # tuning_result.json (2: the best trial and its ψ; 3: the lean design;
#                    4: the standard errors over trials)
J_OPTIMAL_CACHE_VERSION = 1  # j_optimal_weights.json
#: J(θ_k) of Fig. 4.3 measured every J_EVERY iterations (and at k = 0 and C_stop, the
#: table's J0 and J_final): each is one more run on its own seed, apart from the SPSA pair,
#: so the iterates and the table do not depend on it; every 10th keeps the curve's shape
#: at 2.1 instead of 3 runs per iteration
J_EVERY = 10
EJ_UNIT = "E[J] (4.18), 2.56 s"
SPSA_LABELS = ("LQR-SPSA", "LQR-SPSA (mean weights)", "LQR-SPSA (thesis weights)")
PRESETS = {"RCO": "rco", "S5": "structure5"}


def rco_config(preset: str = "rco", duration: float = 2.56) -> Any:
    """Actuator + structure preset, unit-variance white noise held per step, 20 kHz."""
    from vco_cosim.cosim.config import RigConfig

    return RigConfig.from_dict(
        {
            "simulation": {"step": 5e-5, "duration": duration, "seed": 1},
            "structure": {"preset": preset},
            "actuator": {"preset": "proof-mass"},
            "disturbance": {"kind": "white-noise", "variance": 1.0, "interpolation": "hold"},
        },
        source=f"{preset} (chapter 4)",
    )


def sizes(options: dict[str, Any]) -> dict[str, int]:
    """Trials, iterations and workers of the tuning (quick: a smoke-sized run)."""
    if options.get("quick"):  # one process: spawning workers costs more than the run
        return {"trials": 2, "iterations": 40, "workers": int(options.get("workers", 1))}
    workers = int(options.get("workers", min(2, os.cpu_count() or 1)))
    return {"trials": int(options.get("trials", 16)), "iterations": 1500, "workers": workers}


def rco_loss(settings: Any, lean: bool = True) -> Any:
    """The RCO loss (4.18) of the chapter 4 tunings (``lean``: the lean LQR design)."""
    from vco_cosim.tuning.linear_rig import LinearRig
    from vco_cosim.tuning.rco import RcoLoss, designer_from_config

    cfg = rco_config()
    lin = LinearRig.from_config(cfg)
    designer = designer_from_config(cfg, lin.actuator_nominal, lean=lean)
    _load_kernels()
    return RcoLoss(designer, settings.parametrization(), lin, settings.loss, settings.duration)


def _load_kernels() -> None:
    """Build (first time on a machine) and load the loss's C kernels here, so that the
    forked trial workers start with them instead of each compiling them."""
    from vco_cosim.tuning import fast_loss, lean_design

    fast_loss._split_kernel()
    lean_design._functions()
    lean_design._lapack()


def run_tuning(out_dir: Path, options: dict[str, Any]) -> dict[str, Any]:
    """Run (or reuse from ``out_dir``) the tuning of Table 4.3; its summary as a dict."""
    from vco_cosim.tuning.rco import TuningSettings, plot_history, tune

    size = sizes(options)
    settings = TuningSettings(iterations=size["iterations"], noise=options.get("noise", "common"),
                              eval_every=J_EVERY)  # fmt: skip
    key = {**size, "noise": settings.noise, "seed": int(options.get("seed", 1)),
           "eval_every": J_EVERY, "cache": CACHE_VERSION}  # fmt: skip
    key.pop("workers")
    cache = out_dir / "tuning_result.json"
    if cache.is_file():
        data = json.loads(cache.read_text())
        if data.get("key") == key:
            return data
    loss = rco_loss(settings)
    res = tune(loss, settings, size["trials"], size["workers"], key["seed"])
    res.history.to_csv(out_dir / "history.csv", index=False)
    plot_history(res.history, out_dir / "fig4_3_tuning.png")
    data = _summarise(res, loss, key)
    write_json(cache, data)
    return data


def _summarise(res: Any, loss: Any, key: dict[str, Any]) -> dict[str, Any]:
    hist = res.history
    first = hist[hist["iteration"] == 0]
    last = hist.sort_values("iteration").groupby("trial").tail(1)
    sel = res.selection  # "best" by the exact E[J] of each trial's final θ
    exp_final = [sel.scores[t] for t in sorted(sel.scores)]
    return {
        "key": key,
        "J0": float(first["J"].mean()),
        "J_final": float(last["J"].mean()),
        "J0_expected": loss.expected(np.asarray(res.settings.theta0())),
        "J_final_expected": float(np.mean(exp_final)),
        "J_final_expected_trials": exp_final,
        "J_of_mean_psi_expected": sel.mean_score,
        "psi_final": res.psi_mean.tolist(),
        "best_trial": sel.best_trial,
        "J_best_expected": sel.scores[sel.best_trial],
        "psi_best": res.psi_tuned.tolist(),
        "wall_time_s": res.wall_time_s,
        "trials": res.trials,
        "sem": _trial_sems(first, last, exp_final),
    }


def _trial_sems(first: Any, last: Any, exp_final: list[float]) -> dict[str, float]:
    """Standard error over the trials of each Table 4.3 mean (J0, J_final, E[J], q1..r)."""
    sems = {"J0": standard_error(first["J"]), "J_final": standard_error(last["J"]),
            "J_final_expected": standard_error(exp_final)}  # fmt: skip
    return sems | {name: standard_error(last[name]) for name in ("q1", "q2", "q3", "q4", "r")}


@reproduction("table4.3", "SPSA tuning of the VCO-based LQR with the RCO (mean of 16 trials)")
def table_4_3(out_dir: Path, options: dict[str, Any]) -> Reproduction:
    data = run_tuning(out_dir, options)
    sem = data["sem"]
    rows = [
        _row("J0", THESIS_43["J0"], data["J0"], "(m/s^2)^2 + N^2", "measured J(θ_0)",
             sem["J0"]),
        _row("J_final", THESIS_43["J_final"], data["J_final"], "(m/s^2)^2 + N^2",
             "measured J(θ_Cstop)", sem["J_final"]),
        _row("J0_expected", None, data["J0_expected"], "(m/s^2)^2 + N^2", "exact E[J]", 0.0),
        _row("J_final_expected", None, data["J_final_expected"], "(m/s^2)^2 + N^2",
             "exact E[J], mean over trials", sem["J_final_expected"]),
    ]  # fmt: skip
    for name, value in zip(("q1", "q2", "q3", "q4", "r"), data["psi_final"], strict=True):
        rows.append(_row(name, THESIS_43[name], value, "-", "mean over trials at C_stop",
                         sem[name]))  # fmt: skip
    notes = [
        f"{data['trials']} trials x {data['key']['iterations']} iterations, noise mode "
        f"{data['key']['noise']!r} (the two SPSA evaluations of an iteration share one "
        f"disturbance record), wall time {data['wall_time_s']:.1f} s",
        f"J of the controller from the mean Q, R: E[J] = {data['J_of_mean_psi_expected']:.4f}",
        "sem = standard error of the mean over the trials (J0_expected is exact: one θ_0); "
        "each trial's SPSA path is sensitive to rounding (another CPU or BLAS gives other "
        "paths), its mean is what reproduces, within these errors",
    ]
    figs = [p for p in (out_dir / "fig4_3_tuning.png",) if p.is_file()]
    return Reproduction("table4.3", "Tuning result (mean of trials)", rows, figs, notes)


def _row(
    quantity: str, thesis: float | None, ours: float, unit: str, what: str, sem: float
) -> dict:
    return {"quantity": quantity, "what": what, "thesis": thesis, "ours": ours, "sem": sem,
            "unit": unit}  # fmt: skip


# --------------------------------------------------------------------------- Table 4.4


def _frf(plant_c: Any, controller: Any, freq: np.ndarray) -> np.ndarray:
    from vco_cosim.analysis.frf import close_loop_sampled, discrete_frf

    a, b, c, d = close_loop_sampled(plant_c, controller, 5e-5)
    return discrete_frf(a, b, c, d, 5e-5, freq)


def table_weights(data: dict[str, Any], extra: dict | None = None) -> dict[str, tuple]:
    """Q, R of the Table 4.4 controllers: LQR-Manual, ours (best trial), the trials' mean
    weights, the thesis's Table 4.3 weights, and any ``extra``."""
    return {"LQR-Manual": MANUAL_WEIGHTS, "LQR-SPSA": tuple(data["psi_best"]),
            "LQR-SPSA (mean weights)": tuple(data["psi_final"]),
            "LQR-SPSA (thesis weights)": THESIS_WEIGHTS, **(extra or {})}  # fmt: skip


def _controllers(weights: dict[str, tuple]) -> dict[str, Any]:
    from vco_cosim.control.design import design_controller

    return {
        name: design_controller("lqr", {"Q": list(w[:4]), "R": float(w[4])}, 5e-5)
        for name, w in weights.items()
    }


def cached_j_optimal_weights(folder: Path) -> dict[str, tuple[float, ...]]:
    """:func:`j_optimal_weights`, kept in ``folder`` (a deterministic search of ~250 exact
    losses; reused while its key, the start point and the cache version, is unchanged)."""
    cache = folder / "j_optimal_weights.json"
    key = {"start": list(MANUAL_WEIGHTS), "cache": J_OPTIMAL_CACHE_VERSION}
    if cache.is_file():
        data = json.loads(cache.read_text())
        if data.get("key") == key:
            return {name: tuple(w) for name, w in data["weights"].items()}
    weights = j_optimal_weights()
    write_json(cache, {"key": key, "weights": {k: list(w) for k, w in weights.items()}})
    return weights


def j_optimal_weights() -> dict[str, tuple[float, ...]]:
    """The LQR weights minimising the exact E[J] (4.18) of the RCO (Nelder-Mead on log ψ from
    LQR-Manual): where the loss of the thesis points, for comparison."""
    from scipy.optimize import minimize

    from vco_cosim.tuning.rco import TuningSettings

    loss = rco_loss(TuningSettings(loss="exact", param="log"), lean=False)
    x0 = np.log(np.asarray(MANUAL_WEIGHTS))
    res = minimize(lambda th: loss(th, 0), x0, method="Nelder-Mead",
                   options={"maxiter": 2000, "xatol": 1e-4, "fatol": 1e-7})  # fmt: skip
    return {"J-optimal LQR (exact E[J])": tuple(float(v) for v in np.exp(res.x))}


def log_tuned_weights(folder: Path) -> dict[str, tuple[float, ...]]:
    """Mean final ψ of the log-parametrised tuning of beyond4.8, if it has been run."""
    import pandas as pd

    path = folder / "history_simulated_log.csv"
    if not path.is_file():
        return {}
    hist = pd.read_csv(path)
    last = hist.sort_values("iteration").groupby("trial").tail(1)
    psi = last[["q1", "q2", "q3", "q4", "r"]].mean().to_numpy()
    return {"LQR-SPSA (log ψ, beyond4.8)": tuple(float(v) for v in psi)}


@functools.cache
def _plants() -> dict[str, Any]:
    """The linearised RCO and Structure#5 rigs (built once per process)."""
    from vco_cosim.analysis.linear_rig import linear_rig_model
    from vco_cosim.cosim.rig import build_rig

    out = {}
    for label, preset in PRESETS.items():
        with build_rig(rco_config(preset)) as rig:
            a, b, c, d = linear_rig_model(rig)
        out[label] = (a, b, c[:1], d[:1])  # disturbance -> acceleration
    return out


def _grid() -> np.ndarray:
    return np.unique(np.concatenate([np.geomspace(50, 1000, 4000), np.linspace(130, 170, 8001),
                                     np.linspace(380, 430, 5001)]))  # fmt: skip


def peak_rows(ctrls: dict[str, Any]) -> tuple[list[dict], dict]:
    """Rows of Table 4.4 and the FRFs (for the figure) of the given controllers."""
    from vco_cosim.analysis.frf import frf_db
    from vco_cosim.analysis.peaks import peak_table

    f = _grid()
    plants = _plants()
    rows, curves = [], {}
    for s_label, plant in plants.items():
        open_db = frf_db(_frf(plant, None, f))
        curves[(s_label, "none")] = open_db
        for c_label, ctrl in ctrls.items():
            closed_db = frf_db(_frf(plant, ctrl, f))
            curves[(s_label, c_label)] = closed_db
            table = peak_table(f, open_db, closed_db, 50, 1000, 3.0)
            for nominal in PEAKS[s_label]:
                hit = table.iloc[int(np.argmin(np.abs(table["peak_hz"] - nominal)))]
                thesis = THESIS_44.get((c_label, s_label, nominal))
                rows.append({"controller": c_label, "structure": s_label, "peak_hz": nominal,
                             "peak_hz_ours": float(hit["peak_hz"]), "thesis": thesis,
                             "ours": float(hit["reduction_db"]), "unit": "dB"})  # fmt: skip
    return rows, {"freq": f, "curves": curves}


def _plot_44(frf: dict[str, Any], path: Path) -> Path:
    from matplotlib.figure import Figure

    from vco_cosim.report.plots import save_png

    fig = Figure(figsize=(11, 4.2))
    axes = fig.subplots(1, 2)
    colors = {"none": "tab:blue", "LQR-Manual": "tab:pink", "LQR-SPSA": "tab:green",
              "LQR-SPSA (mean weights)": "tab:olive",
              "LQR-SPSA (thesis weights)": "tab:orange"}  # fmt: skip
    colors.update({k: "tab:purple" for (_, k) in frf["curves"] if k not in colors})
    for ax, s_label in zip(axes, PRESETS, strict=True):
        for (s, c), db in frf["curves"].items():
            if s == s_label:
                ax.semilogx(frf["freq"], db, color=colors[c], lw=1.0, label=c)
        ax.set_xlim(50, 1000)
        ax.set_title(f"{s_label}: disturbance -> acceleration (exact sampled-data)")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("|H| [dB re 1 (m/s^2)/N]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return save_png(fig, path)


def per_trial_rows(history_csv: Path) -> list[dict[str, Any]]:
    """Reductions of each trial's own tuned controller (mean and spread over the trials),
    next to the controller designed from the trial-mean weights (as Table 4.3 reports)."""
    import pandas as pd

    from vco_cosim.analysis.frf import frf_db
    from vco_cosim.analysis.peaks import peak_table
    from vco_cosim.control.design import design_controller

    if not history_csv.is_file():
        return []
    hist = pd.read_csv(history_csv)
    last = hist.sort_values("iteration").groupby("trial").tail(1)
    psis = last[["q1", "q2", "q3", "q4", "r"]].to_numpy()
    f, plants = _grid(), _plants()
    open_dbs = {s_label: frf_db(_frf(plant, None, f)) for s_label, plant in plants.items()}
    out: dict[tuple[str, float], list[float]] = {}
    for psi in psis:
        ctrl = design_controller("lqr", {"Q": list(psi[:4]), "R": float(psi[4])}, 5e-5)
        for s_label, plant in plants.items():
            open_db = open_dbs[s_label]
            table = peak_table(f, open_db, frf_db(_frf(plant, ctrl, f)), 50, 1000, 3.0)
            for nominal in PEAKS[s_label]:
                hit = table.iloc[int(np.argmin(np.abs(table["peak_hz"] - nominal)))]
                out.setdefault((s_label, nominal), []).append(float(hit["reduction_db"]))
    rows = []
    for (s_label, nominal), vals in out.items():
        v = np.asarray(vals)
        rows.append(
            {
                "controller": "LQR-SPSA (each trial's own; mean)",
                "structure": s_label,
                "peak_hz": nominal,
                "peak_hz_ours": None,
                "thesis": THESIS_44.get(("LQR-SPSA", s_label, nominal)),
                "ours": float(v.mean()),
                "unit": f"dB (range {v.min():.2f} .. {v.max():.2f})",
            }
        )
    r_vals = psis[:, 4]
    rows.append({"controller": "LQR-SPSA trials: R at C_stop", "structure": "RCO", "peak_hz": None,
                 "peak_hz_ours": None, "thesis": 0.0019, "ours": float(np.mean(r_vals)),
                 "unit": f"mean; median {np.median(r_vals):.3g}, range {r_vals.min():.3g} .. "
                         f"{r_vals.max():.3g}"})  # fmt: skip
    return rows


def rco_expected_j(ctrl: Any) -> float:
    from vco_cosim.tuning.linear_rig import LinearRig
    from vco_cosim.tuning.rco import exact_loss

    lin = LinearRig.from_config(rco_config())
    return exact_loss(lin, ctrl, lin.n_steps(2.56), (1.0, 1.0))


def expected_j_rows(ctrls: dict[str, Any]) -> list[dict[str, Any]]:
    """Each controller's exact E[J] (4.18) on the RCO, and the LQR-SPSA ones' ratio to
    LQR-Manual's (acceptance: LQR-SPSA <= 1.05 x LQR-Manual)."""
    ej = {label: rco_expected_j(ctrl) for label, ctrl in ctrls.items()}
    rows = [_ej_row(label, value, EJ_UNIT) for label, value in ej.items()]
    for label in SPSA_LABELS:
        ratio = ej[label] / ej["LQR-Manual"]
        rows.append(_ej_row(f"{label} / LQR-Manual E[J]", ratio, f"ratio of {EJ_UNIT}"))
    return rows


def _ej_row(controller: str, value: float, unit: str) -> dict[str, Any]:
    return {"controller": controller, "structure": "RCO", "peak_hz": None,
            "peak_hz_ours": None, "thesis": None, "ours": value, "unit": unit}  # fmt: skip


@reproduction("table4.4", "Peak reductions of LQR-Manual and LQR-SPSA on the RCO and Structure#5")
def table_4_4(out_dir: Path, options: dict[str, Any]) -> Reproduction:
    data = run_tuning(out_dir, options)  # its own tuning (or its own folder's cache)
    extra = {**log_tuned_weights(out_dir.parent / "beyond4.8"),
             **cached_j_optimal_weights(out_dir)}  # fmt: skip
    weights = table_weights(data, extra)
    ctrls = _controllers(weights)
    rows, frf = peak_rows(ctrls)
    rows += expected_j_rows(ctrls)
    rows += per_trial_rows(out_dir / "history.csv")
    fig = _plot_44(frf, out_dir / "fig4_6_frf.png")
    scores = ", ".join(f"{v:.4f}" for v in data["J_final_expected_trials"])
    notes = [
        "FRFs: exact sampled-data closed loop (analysis.close_loop_sampled, ZOH) of the "
        "linearised structure + actuator, 20 kHz; reduction = closed - open at the open-loop "
        "peak (analysis.peaks, method same_frequency).",
        f"LQR-SPSA = our tuned controller: the best of {data['trials']} SPSA trials (thesis "
        f"method, ψ = Ψ0 abs(θ), Table 4.2 gains) by the exact E[J] of its final θ, trial "
        f"{data['best_trial']}: Q, R = " + ", ".join(f"{v:.4g}" for v in weights["LQR-SPSA"]),
        f"trials' exact E[J] at C_stop: {scores}",
        "LQR-SPSA (mean weights) = the mean Q, R over the trials, as Table 4.3 reports: "
        + ", ".join(f"{v:.4g}" for v in weights["LQR-SPSA (mean weights)"]),
        *(f"{k}: Q, R = " + ", ".join(f"{v:.4g}" for v in w) for k, w in extra.items()),
    ]
    return Reproduction("table4.4", "Main vibration suppression results", rows, [fig], notes)


# --------------------------------------------------------------------------- beyond 4.8

METHODS = {
    "simulated loss, abs (thesis)": ("simulated", "abs"),
    "exact loss, abs": ("exact", "abs"),
    "simulated loss, log": ("simulated", "log"),
    "exact loss, log": ("exact", "log"),
}


def expected_curve(loss: Any, history: Any, every: int) -> Any:
    """Exact E[J] of the iterates θ_k (every ``every`` iterations) per trial and iteration."""
    import pandas as pd

    th_cols = [f"theta_{i + 1}" for i in range(5)]
    sel = history[history["iteration"] % every == 0]
    vals = [loss.expected(t) for t in sel[th_cols].to_numpy()]
    return pd.DataFrame({"trial": sel["trial"].to_numpy(), "iteration": sel["iteration"].to_numpy(),
                         "EJ": vals})  # fmt: skip


def iterations_to(curve: Any, target: float) -> float:
    """First iteration at which the trial-mean E[J] is at or below target (NaN: never)."""
    mean = curve.groupby("iteration")["EJ"].mean()
    hit = mean[mean <= target]
    return float(hit.index[0]) if len(hit) else float("nan")


def _method_history(out_dir: Path, options: dict, mode: str, param: str, size: dict) -> Any:
    import pandas as pd

    from vco_cosim.tuning.rco import TuningSettings, tune

    name = f"history_{mode}_{param}.csv"
    path = out_dir / name
    if path.is_file() and not options.get("quick"):
        return pd.read_csv(path)
    settings = TuningSettings(iterations=size["iterations"], loss=mode, param=param,
                              eval_every=size["iterations"])  # fmt: skip
    res = tune(rco_loss(settings), settings, size["trials"], size["workers"], 2)
    res.history.to_csv(path, index=False)
    return res.history


@reproduction("beyond4.8", "Beyond the thesis: exact loss and log-scaled ψ vs the thesis's SPSA")
def beyond_4_8(out_dir: Path, options: dict[str, Any]) -> Reproduction:
    from vco_cosim.tuning.rco import TuningSettings

    size = sizes(options)
    size["trials"] = 2 if options.get("quick") else int(options.get("trials", 4))
    every = max(1, size["iterations"] // 150)
    curves = {}
    for label, (mode, param) in METHODS.items():
        hist = _method_history(out_dir, options, mode, param, size)
        loss = rco_loss(TuningSettings(loss=mode, param=param))
        curves[label] = expected_curve(loss, hist, every)
    ref = curves["simulated loss, abs (thesis)"]
    final = ref[ref["iteration"] == ref["iteration"].max()]["EJ"].mean()
    target = 1.02 * final
    rows = []
    for label, curve in curves.items():
        last = curve[curve["iteration"] == curve["iteration"].max()]["EJ"].mean()
        rows.append(
            {
                "method": label,
                "quantity": "iterations to E[J] <= 1.02 x thesis-method final",
                "thesis": None,
                "ours": iterations_to(curve, target),
                "unit": "iterations",
            }
        )
        rows.append({"method": label, "quantity": "E[J] at C_stop (mean of trials)",
                     "thesis": None, "ours": float(last), "unit": "(m/s^2)^2 + N^2"})  # fmt: skip
    fig = _plot_methods(curves, target, out_dir / "beyond4_8.png")
    notes = [
        f"{size['trials']} trials x {size['iterations']} iterations per method, Table 4.2 gains "
        f"for all; target E[J] = {target:.4f} (1.02 x the thesis method's final {final:.4f}); "
        "E[J] = exact finite-horizon expectation of (4.18) over 2.56 s"
    ]
    return Reproduction("beyond4.8", "SPSA variants against the thesis's", rows, [fig], notes)


def _plot_methods(curves: dict, target: float, path: Path) -> Path:
    from matplotlib.figure import Figure

    from vco_cosim.report.plots import save_png

    fig = Figure(figsize=(7, 4.2))
    ax = fig.subplots()
    for label, curve in curves.items():
        mean = curve.groupby("iteration")["EJ"].mean()
        ax.plot(mean.index, mean.to_numpy(), lw=1.2, label=label)
    ax.axhline(target, color="k", lw=0.8, ls="--", label="target")
    ax.set_xlabel("iteration k")
    ax.set_ylabel("E[J(θ_k)] (exact), mean of trials")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_png(fig, path)
