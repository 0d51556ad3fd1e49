"""`vco-cosim run CONFIG --out DIR`: one co-simulation run, written atomically.

DIR receives ``timeseries.csv`` (time, disturbance, control, acceleration (measured),
acceleration_true, displacement, velocity, force), ``summary.json`` (RMS values, index L
(3.57) per 1000-sample interval, stability, steps, wall time, message, config echo) and
two PNG plots; for an online-tuned controller (``adaptive-lqr``) also
``adaptation_history.csv`` (θ_k, Δ_k, L̂± and θ_k+1 per SPSA iteration),
``adaptation_evaluations.csv`` (L̂ (5.7) per m-sample evaluation), ``theta.png`` and the
final θ in the summary. DIR is checked before the run (:mod:`vco_cosim.outputs`: an existing
DIR must be a previous `run` output, or ``--overwrite``) and everything is written to a
temporary folder beside it, renamed into place at the end, so an error, Ctrl-C or SIGTERM
never leaves a half-written DIR. A run that diverges keeps
its record, says ``"stable": false`` and exits with status 3.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

from vco_cosim.commands._common import (
    add_config_arguments,
    config_inputs,
    load_run_config,
    overwrite_allowed,
)
from vco_cosim.cosim.isolation import call_isolated, isolation_options
from vco_cosim.cosim.master import SimulationResult
from vco_cosim.cosim.runner import run_config
from vco_cosim.jsonutil import json_safe
from vco_cosim.outputs import output_folder, resolve_target

NAME = "run"
HELP = "run one rig configuration (TOML) and write time series, summary and plots"
EXIT_UNSTABLE = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--controller",
        type=Path,
        default=None,
        help="use this controller.json instead of designing one",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    progress = parser.add_mutually_exclusive_group()
    progress.add_argument(
        "--progress",
        dest="progress",
        action="store_true",
        default=None,
        help="show a progress bar (default: when stderr is a terminal)",
    )
    progress.add_argument("--no-progress", dest="progress", action="store_false")


def summary_document(result: SimulationResult, config_path: Path, raw: dict) -> dict:
    """summary.json content: the run's figures plus the configuration echo."""
    doc = result.summary()
    doc["config_file"] = str(config_path)
    doc["config"] = raw
    return json_safe(doc)


def write_plots(result: SimulationResult, folder: Path) -> None:
    """acceleration.png and control.png (versus time)."""
    from matplotlib.figure import Figure

    from vco_cosim.report.plots import save_png

    df = result.data
    specs = (
        (
            "acceleration.png",
            [("acceleration", "measured"), ("acceleration_true", "true")],
            "acceleration [m/s²]",
        ),
        (
            "control.png",
            [("control", "coil command u"), ("force", "actuator force on host")],
            "force [N]",
        ),
    )
    for name, columns, ylabel in specs:
        fig = Figure(figsize=(8, 3.5), layout="constrained")
        ax = fig.subplots()
        for column, label in columns:
            ax.plot(df["time"], df[column], lw=0.6, label=label)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right")
        ax.set_title(
            ("stable" if result.stable else "UNSTABLE") + f" - {result.message}", fontsize=8
        )
        save_png(fig, folder / name, dpi=110)


def write_theta_plot(history: pd.DataFrame, path: Path) -> Path:
    """θ_k of an online-tuned controller against time (one line per component)."""
    from matplotlib.figure import Figure

    from vco_cosim.report.plots import save_png

    fig = Figure(figsize=(8, 3.5), layout="constrained")
    ax = fig.subplots()
    cols = [c for c in history.columns if c.startswith("theta_next_")]
    for c in cols:
        ax.plot(history["t_end"], history[c], lw=0.9, label="θ" + str(int(c.rsplit("_", 1)[1]) + 1))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("θ (5.8)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    return save_png(fig, path)


def write_results(
    result: SimulationResult, folder: Path, config_path: Path, raw: dict, plots: bool = True
) -> None:
    """Write the run's files into ``folder`` (the temporary of :func:`output_folder`)."""
    # pandas writes the shortest repr of each float: exact round trip
    result.data.to_csv(folder / "timeseries.csv", index=False)
    for name, table in result.tables.items():
        table.to_csv(folder / f"{name}.csv", index=False)
    doc = summary_document(result, config_path, raw)
    (folder / "summary.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    if plots:
        write_plots(result, folder)
        if "adaptation_history" in result.tables:
            write_theta_plot(result.tables["adaptation_history"], folder / "theta.png")


def run(args: argparse.Namespace) -> int:
    cfg = load_run_config(args)
    controller = None
    if args.controller is not None:
        from vco_cosim.control.base import load_controller

        controller = load_controller(args.controller)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    inputs = [*config_inputs(cfg, args.config), args.controller]
    with output_folder(args.out, NAME, inputs=inputs, overwrite=overwrite_allowed(args)) as tmp:
        result = call_isolated(
            run_config, cfg, controller, progress=progress, **isolation_options(cfg)
        )
        write_results(result, tmp, args.config, cfg.to_dict(), plots=not args.no_plots)
    out = resolve_target(args.out)
    s = result.summary()
    if not result.stable:
        print(
            f"vco-cosim run: error: {args.config}: {result.message}; record kept in {out}",
            file=sys.stderr,
        )
        return EXIT_UNSTABLE
    print(
        f"{out}: {s['steps']} steps, rms acceleration {s['rms_acceleration']:.4g} m/s², "
        f"rms control {s['rms_control']:.4g} N, real-time factor {s['real_time_factor']:.1f}"
    )
    return 0
