"""`vco-cosim tune CONFIG --out DIR`: offline SPSA tuning of the VCO-based LQR (Fig. 4.2).

DIR receives ``controller.json`` (the ``lqr`` design, as `vco-cosim design` writes it, for
the tuned Q, R: with ``--select best``, the default, the final ψ of the trial with the lowest
expected J (4.18); with ``--select mean`` the mean final ψ over the trials, as Table 4.3),
``history.csv`` (trial, iteration, θ, ψ = q1..q4, r, J(θ_k) and the two SPSA losses per
iteration), ``tuning.png`` (Fig. 4.3) and ``summary.json`` (both controllers' scores).
Trials run in parallel processes (``--workers``); each writes its history as it goes. DIR is
built in a temporary sibling (:func:`vco_cosim.outputs.output_folder`), checked before any
trial runs, and renamed into place whole at the end; after Ctrl-C, SIGTERM or an error the
old DIR stays untouched and the trials' histories so far are kept, merged in
``history.csv``, in ``DIR.partial-<stamp>/``, which the message names.
``--bench`` times one trial on the fast path against the FMU co-simulation paths.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from vco_cosim.atomic import write_csv, write_json
from vco_cosim.commands._common import add_overwrite_arguments, config_inputs, overwrite_allowed
from vco_cosim.errors import ConfigError
from vco_cosim.outputs import json_marker, output_folder, resolve_target
from vco_cosim.tuning.gains import OfflineSettings

NAME = "tune"
HELP = "offline SPSA tuning of the VCO-based LQR with the RCO (thesis chapter 4)"
PSI = ("q1", "q2", "q3", "q4", "r")
CHECK_TOL = 1e-6  # largest accepted fast-path deviation from the FMU run (relative)
TRIALS = ".trials"  # per-trial histories, inside the temporary output folder


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "config", type=Path, help="rig configuration (TOML), e.g. examples/tune_rco.toml"
    )
    parser.add_argument("--out", type=Path, default=None, help="output folder")
    parser.add_argument("--trials", type=int, default=None, help="independent trials (thesis: 16)")
    parser.add_argument("--workers", type=int, default=None,
                        help="parallel processes (default: the cores, <= trials)")  # fmt: skip
    parser.add_argument("--iterations", type=int, default=None, help="C_stop (Table 4.2: 1500)")
    parser.add_argument("--loss", choices=("simulated", "exact", "fmu"), default=None)
    parser.add_argument("--param", choices=("abs", "log"), default=None)
    parser.add_argument(
        "--noise",
        choices=("independent", "common", "fixed"),
        default=None,
        help="disturbance records: new per evaluation, shared by θ±cΔ (default), one per trial",
    )
    parser.add_argument(
        "--seed", type=int, default=None, help="seed of the trials (default: config)"
    )
    for name in ("a", "c", "A", "alpha", "gamma", "d", "lower", "upper"):
        parser.add_argument(f"--{name}", dest=f"gain_{name}", type=float, default=None,
                            help=f"SPSA {name} (Table 4.2 / [tuning])")  # fmt: skip
    parser.add_argument("--eval-every", type=int, default=1,
                        help="measure J(θ_k) every n iterations (default 1)")  # fmt: skip
    parser.add_argument(
        "--select",
        choices=("best", "mean"),
        default="best",
        help="tuned ψ: the trial of lowest expected J (default) or the trials' mean (Table 4.3)",
    )
    parser.add_argument("--select-seeds", type=int, default=8,
                        help="disturbance records per trial for the selection without an "
                             "exact E[J] (--loss fmu; default 8)")  # fmt: skip
    parser.add_argument("--bench", action="store_true", help="time one trial vs the FMU paths")
    parser.add_argument(
        "--bench-iterations", type=int, default=2, help="FMU-path iterations in --bench"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_overwrite_arguments(parser)


def settings_from(args: argparse.Namespace, table: dict[str, Any]) -> Any:
    """TuningSettings from [tuning] with the command-line overrides (ConfigError if bad)."""
    try:
        return _settings(args, table)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{args.config}: [tuning]: {exc}") from None


def _settings(args: argparse.Namespace, table: dict[str, Any]) -> Any:
    from vco_cosim.tuning.rco import TuningSettings

    def pick(name: str, default: Any) -> Any:
        value = getattr(args, f"gain_{name}", None)
        return table.get(name, default) if value is None else value

    base = OfflineSettings()
    theta0 = tuple(float(v) for v in table.get("theta0", base.theta0))
    spsa = replace(
        base, a=float(pick("a", base.a)), c=float(pick("c", base.c)), A=float(pick("A", base.A)),
        alpha=float(pick("alpha", base.alpha)), gamma=float(pick("gamma", base.gamma)),
        theta0=theta0,
    )  # fmt: skip
    iterations = args.iterations if args.iterations is not None else table.get("iterations", 1500)
    settings = TuningSettings(
        spsa=spsa, iterations=int(iterations), param=args.param or table.get("param", "abs"),
        loss=args.loss or table.get("loss", "simulated"), lower=_opt(pick("lower", None)),
        upper=_opt(pick("upper", None)), d=_opt(pick("d", None)),
        duration=float(table.get("duration", 2.56)), eval_every=int(args.eval_every),
        noise=args.noise or table.get("noise", "common"),
    )  # fmt: skip
    settings.check()
    if len(theta0) != 5:
        raise ConfigError(f"[tuning] theta0 must have 5 entries, got {len(theta0)}")
    return settings


def _opt(value: Any) -> float | None:
    return None if value is None else float(value)


def build_loss(config: Path, settings: Any, check: bool = True) -> Any:
    """The RCO loss of a configuration; the fast path is checked against the FMU run."""
    from vco_cosim.tuning.linear_rig import LinearRig, check_against_master
    from vco_cosim.tuning.rco import RcoLoss, designer_from_config, load_tuning_config

    cfg, _ = load_tuning_config(config)
    par = settings.parametrization()
    if settings.loss == "fmu":
        from vco_cosim.cosim.rig import build_rig

        with build_rig(cfg) as rig:
            nominal = dict(rig.actuator_nominal)
        designer = designer_from_config(cfg, nominal)
        return RcoLoss(designer, par, None, "fmu", settings.duration, config_path=str(config)), None
    lin = LinearRig.from_config(cfg)
    # the SPSA points by the lean design (same acceptance test, ~2x cheaper); the tuned
    # controller and its check by the full one
    designer = designer_from_config(cfg, lin.actuator_nominal, lean=settings.loss == "simulated")
    if check:
        ctrl = designer.controller(par.to_psi(settings.theta0()))
        dev = check_against_master(cfg, lin, ctrl)
        if not dev <= CHECK_TOL:
            raise ConfigError(
                f"{config}: the rig is not linear time-invariant (fast path deviates from the "
                f"FMU run by {dev:.3g} relative); use --loss fmu"
            )
    return RcoLoss(designer, par, lin, settings.loss, settings.duration), cfg


def run(args: argparse.Namespace) -> int:
    from vco_cosim.tuning.rco import check_select, load_tuning_config

    cfg, table = load_tuning_config(args.config)
    settings = settings_from(args, table)
    seed = int(cfg.seed if args.seed is None else args.seed)
    if args.bench:
        return _bench(args, settings, seed)
    if args.out is None:
        raise ConfigError("--out DIR is required (except with --bench)")
    trials = int(args.trials if args.trials is not None else table.get("trials", 16))
    if args.workers is None:  # the trials are independent: one process per core
        args.workers = max(1, min(trials, os.cpu_count() or 1))
    if trials < 1 or args.workers < 1:
        raise ConfigError(f"--trials and --workers must be >= 1, got {trials}, {args.workers}")
    check_select(args.select, args.select_seeds)
    from vco_cosim.cosim.isolation import call_isolated, isolation_options

    inputs = config_inputs(cfg, args.config)
    with output_folder(args.out, NAME, inputs=inputs, overwrite=overwrite_allowed(args),
                       keep_partial=_keep_partial_history) as tmp:  # fmt: skip
        # the loss linearises the FMUs or opens the rig: isolated like every FMU call
        loss, _ = call_isolated(build_loss, args.config, settings, **isolation_options(cfg))
        summary, selection = _tune(args, tmp, loss, settings, trials, seed, cfg)
    out = resolve_target(args.out)
    print(json.dumps(summary, indent=2))
    print(selection)
    print(f"written: {out / 'controller.json'}, {out / 'history.csv'}, {out / 'tuning.png'}")
    return 0


def _tune(
    args: argparse.Namespace, tmp: Path, loss: Any, settings: Any, trials: int, seed: int, cfg
) -> tuple[dict[str, Any], str]:
    """Run the trials into ``tmp`` and write the outputs there; (summary, selection line)."""
    from vco_cosim.cosim.isolation import call_isolated, isolation_options
    from vco_cosim.tuning.rco import tune

    isolation = isolation_options(cfg) if settings.loss == "fmu" else {"isolate": False}
    trial_dir = tmp / TRIALS
    trial_dir.mkdir()
    result = call_isolated(tune, loss, settings, trials, args.workers, seed, trial_dir,
                           progress=not args.no_progress, select=args.select,
                           select_seeds=args.select_seeds, **isolation)  # fmt: skip
    summary = _write_outputs(tmp, result, loss, settings, cfg, seed)
    shutil.rmtree(trial_dir)
    return summary, _selection_line(result.selection)


def _keep_partial_history(tmp: Path) -> bool:
    """After an interruption: merge the trials' histories so far into ``tmp/history.csv``;
    False (nothing worth keeping) when no trial recorded anything."""
    import pandas as pd

    from vco_cosim.tuning.rco import merge_histories

    parts = [pd.read_csv(p) for p in sorted((tmp / TRIALS).glob("trial_*.csv"))]
    if not parts:
        return False
    write_csv(tmp / "history.csv", merge_histories(parts))
    shutil.rmtree(tmp / TRIALS, ignore_errors=True)
    return True


def _write_outputs(
    out: Path, result: Any, loss: Any, settings: Any, cfg: Any, seed: int
) -> dict[str, Any]:
    from vco_cosim.control.base import save_controller
    from vco_cosim.control.design import design_controller
    from vco_cosim.tuning.rco import plot_history

    write_csv(out / "history.csv", result.history)
    d = loss.designer
    params = {**d.params(result.psi_tuned), "band_hz": list(cfg.band)}
    ctrl = design_controller("lqr", params, d.sample_time, d.actuator, d.vco)
    sel = result.selection
    ctrl.meta["tuning"] = {"method": "SPSA + RCO (thesis Fig. 4.2)", "trials": result.trials,
                           "iterations": settings.iterations, "seed": seed,
                           "select": sel.select, "selected_trial": sel.trial}  # fmt: skip
    ctrl.meta["written_by"] = json_marker(NAME)
    save_controller(ctrl, out / "controller.json")
    plot_history(result.history, out / "tuning.png")
    summary = _summary(result, loss, settings)
    write_json(out / "summary.json", summary)
    return summary


def _summary(result: Any, loss: Any, settings: Any) -> dict[str, Any]:
    hist = result.history
    first = hist[hist["iteration"] == 0]["J"]
    last = hist.sort_values("iteration").groupby("trial").tail(1)["J"]
    out = {
        "trials": result.trials,
        "iterations": settings.iterations,
        "loss": settings.loss,
        "param": settings.param,
        "J0_mean": _num(first.mean()),
        "J_final_mean": _num(last.mean()),
        "psi_final_mean": _psi(result.psi_mean),
        **_selection_summary(result),
        "wall_time_s": result.wall_time_s,
    }
    if loss.lin is not None:
        theta = loss.parametrization.to_theta(result.psi_mean)
        out["J_final_expected"] = loss.expected(theta)  # of the mean-ψ controller
    return out


def _psi(values: Any) -> dict[str, float]:
    return dict(zip(PSI, [float(v) for v in values], strict=True))


def _selection_summary(result: Any) -> dict[str, Any]:
    """summary.json keys of the selection (scores: exact E[J] or mean J over the seeds)."""
    sel = result.selection
    return {
        "select": sel.select,
        "selection_method": sel.method,
        "selected_trial": sel.trial,
        "best_trial": sel.best_trial,
        "score_trials": {str(t): _num(v) for t, v in sel.scores.items()},
        "score_best_trial": _num(sel.scores[sel.best_trial]),
        "score_mean_psi": _num(sel.mean_score),
        "selection_seeds": list(sel.seeds),
        "psi_tuned": _psi(result.psi_tuned),
    }


def _selection_line(sel: Any) -> str:
    what = "E[J] (exact)" if sel.method == "exact" else f"mean J over {len(sel.seeds)} seeds"
    best = f"best trial {sel.best_trial}: {what} = {sel.scores[sel.best_trial]:.4g}"
    mean = f"mean-weights controller: {sel.mean_score:.4g}"
    chosen = "best trial" if sel.select == "best" else "mean weights"
    return f"tuned controller = {chosen} (--select {sel.select}); {best}; {mean}"


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(float(v)) else None


# --------------------------------------------------------------------------- benchmark


def _bench(args: argparse.Namespace, settings: Any, seed: int) -> int:
    """One full trial on the fast path vs a few iterations on the FMU paths (extrapolated)."""
    from vco_cosim.tuning.linear_rig import limit_blas_threads
    from vco_cosim.tuning.rco import RcoLoss, run_trial

    limit_blas_threads(1)
    fast_settings = replace(settings, loss="simulated")
    loss, _ = build_loss(args.config, fast_settings)
    t0, c0 = time.perf_counter(), time.process_time()
    run_trial(loss, fast_settings, 0, seed)
    fast, fast_cpu = time.perf_counter() - t0, time.process_time() - c0
    n_it = max(1, int(args.bench_iterations))
    rows = [("fast path (linear rig, compiled kernel)", fast, settings.iterations)]
    for label, compiled in (("FMU co-simulation, compiled master loop", True),
                            ("FMU co-simulation, Python master loop", False)):  # fmt: skip
        fmu_loss = RcoLoss(loss.designer, loss.parametrization, None, "fmu", settings.duration,
                           config_path=str(args.config))  # fmt: skip
        short = replace(settings, loss="fmu", iterations=n_it)
        seconds = _time_fmu_trial(fmu_loss, short, seed, compiled)
        rows.append((label, seconds / n_it * settings.iterations, n_it))
    print(f"one tuning trial of {settings.iterations} iterations "
          f"({settings.iterations * 2 + settings.iterations // settings.eval_every + 1} "
          f"loss evaluations of {settings.duration} s at 20 kHz):")  # fmt: skip
    for label, seconds, measured in rows:
        ratio = seconds / fast
        how = "measured" if measured == settings.iterations else f"{measured} it. extrapolated"
        print(f"  {label:<45} {seconds:10.1f} s  ({how})  x{ratio:8.1f} of the fast path")
    print(f"  fast-path trial: {fast:.1f} s wall, {fast_cpu:.1f} s CPU of this process "
          f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")  # fmt: skip
    return 0


def _time_fmu_trial(loss: Any, settings: Any, seed: int, compiled: bool) -> float:
    from vco_cosim.tuning import rco

    rco._FMU_FAST_PATH = compiled
    try:
        t0 = time.perf_counter()
        rco.run_trial(loss, settings, 0, seed)
        return time.perf_counter() - t0
    finally:
        rco._FMU_FAST_PATH = True
