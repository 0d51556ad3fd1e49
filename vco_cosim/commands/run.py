"""`vco-cosim run CONFIG --out DIR`: one co-simulation run, written atomically.

DIR receives ``timeseries.csv`` (time, disturbance, control, acceleration (measured),
acceleration_true, displacement, velocity, force; ``timeseries.parquet`` with ``--format
parquet``), ``summary.json`` (RMS values, index L (3.57) per 1000-sample interval,
stability, steps, wall time, message, config echo) and two PNG plots; for an online-tuned
controller (``adaptive-lqr``) also ``adaptation_history.csv`` (θ_k, Δ_k, L̂± and θ_k+1 per
SPSA iteration), ``adaptation_evaluations.csv`` (L̂ (5.7) per m-sample evaluation),
``theta.png`` and the final θ in the summary.

``--controller FILE`` runs a controller.json of `vco-cosim design` instead of designing one:
a state-space block, or an smc / adaptive-lqr law stored as its kernel parameters, which
runs in the C kernel (:mod:`vco_cosim.cosim.kernel_block`; such a law has no Python
history, so an adaptive-lqr file writes no adaptation tables).

The record is streamed to its file while the run goes (memory does not grow with the
duration), into a temporary folder beside DIR that is renamed into place at the end, so an
error, Ctrl-C or SIGTERM never leaves a half-written DIR; DIR is checked before the run
(:mod:`vco_cosim.outputs`: an existing DIR must be a previous `run` output, or
``--overwrite``). The FMUs run in a supervised worker process
(:mod:`vco_cosim.cosim.isolation`) that streams the record into the temporary folder. A
record estimated above 1 GB is announced on stderr before the run; one larger than the free
space of DIR's file system is refused up front.
The plots of a long run show the min/max envelope of each signal per pixel column. A run
that diverges (or whose L grows without end) keeps its record, says ``"stable": false``
and exits with status 3.

Start-up: this process loads only what it needs to check the configuration and DIR; the
worker loads the simulation (its modules are not needed here: the run comes back as a
:class:`~vco_cosim.cosim.record.RecordedRun`) while this process loads matplotlib, and
the two plots render in two processes at once; so does the CSV (half each).
"""

from __future__ import annotations

import argparse
import functools
import json
import shutil
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vco_cosim.commands._common import (
    add_config_arguments,
    config_inputs,
    load_run_config,
    overwrite_allowed,
)
from vco_cosim.cosim.isolation import call_isolated, isolation_options
from vco_cosim.cosim.record import FORMATS, RecordedRun, estimated_bytes
from vco_cosim.errors import ConfigError
from vco_cosim.jsonutil import json_safe
from vco_cosim.outputs import output_folder, resolve_target

if TYPE_CHECKING:
    import pandas as pd

    from vco_cosim.cosim.config import RigConfig

NAME = "run"
HELP = "run one rig configuration (TOML) and write time series, summary and plots"
EXIT_UNSTABLE = 3
#: records from this size on are announced before the run starts
ANNOUNCE_BYTES = 10**9
#: the run plots: file name, (record column, legend label) per line, y label
RUN_PLOTS = (
    (
        "acceleration.png",
        (("acceleration", "measured"), ("acceleration_true", "true")),
        "acceleration [m/s²]",
    ),
    (
        "control.png",
        (("control", "coil command u"), ("force", "actuator force on host")),
        "force [N]",
    ),
)
RUN_PLOT_SIZE, RUN_PLOT_DPI = (8, 3.5), 110


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--controller",
        type=Path,
        default=None,
        help="use this controller.json instead of designing one",
    )
    parser.add_argument(
        "--format",
        choices=FORMATS,
        default="csv",
        help="time-series file: csv (default) or parquet (smaller, faster; for long runs)",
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


def _size(n_bytes: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n_bytes < 1000 or unit == "TB":
            return f"{n_bytes:.3g} {unit}"
        n_bytes /= 1000
    raise AssertionError("unreachable")


def _free_bytes(out: Path) -> int:
    """Free space of the file system that will hold ``out`` (its nearest existing parent)."""
    here = Path(out).resolve()
    while not here.exists() and here != here.parent:
        here = here.parent
    return shutil.disk_usage(here).free


def check_record_size(n_rows: int, fmt: str, out: Path, where: Path | None = None) -> int:
    """Refuse a record larger than the free space at ``where`` (default ``out``, the name the
    messages show); announce a large one."""
    need, free = estimated_bytes(n_rows, fmt), _free_bytes(out if where is None else where)
    if need > free:
        hint = "--format parquet (about " + _size(estimated_bytes(n_rows, "parquet")) + "), "
        raise ConfigError(
            f"{out}: the record of {n_rows:,} steps needs about {_size(need)} ({fmt}), but its"
            f" file system has {_size(free)} free; use {hint if fmt == 'csv' else ''}a shorter"
            " [simulation] duration or a larger step"
        )
    if need >= ANNOUNCE_BYTES:
        print(
            f"vco-cosim run: the record of {n_rows:,} steps will take about {_size(need)}"
            f" ({fmt}) in {out}",
            file=sys.stderr,
        )
    return need


def summary_document(run: RecordedRun, config_path: Path, raw: dict) -> dict:
    """summary.json content: the run's figures plus the configuration echo."""
    doc = dict(run.summary)
    doc["record_files"] = list(run.files)
    doc["config_file"] = str(config_path)
    doc["config"] = raw
    return json_safe(doc)


def write_plots(run: RecordedRun, folder: Path) -> None:
    """acceleration.png and control.png (versus time), from the record's min/max envelope,
    and theta.png of an online-tuned controller, rendered in two processes at once
    (:func:`~vco_cosim.report.plots.in_two_processes`)."""
    from vco_cosim.report.plots import in_two_processes

    jobs = [
        functools.partial(write_run_plot, run, folder / name, lines, ylabel)
        for name, lines, ylabel in RUN_PLOTS
    ]
    if "adaptation_history" in run.tables:
        history = run.tables["adaptation_history"]
        jobs.append(functools.partial(write_theta_plot, history, folder / "theta.png"))
    in_two_processes(jobs)


def write_run_plot(
    run: RecordedRun, path: Path, lines: tuple[tuple[str, str], ...], ylabel: str
) -> Path:
    """One run plot: the envelope of each (column, label) of ``lines`` against time.

    The record's 2000 envelope bins are merged to one per pixel column of the figure
    (:func:`~vco_cosim.report.plots.merge_bins`): still the min and max of the samples in
    each column, so the picture does not change (every column's extent within a pixel of
    the 2000-bin drawing's), but Agg strokes a zigzag half as long (a white-noise
    acceleration plot renders ~1.6x faster).
    """
    from matplotlib.figure import Figure

    from vco_cosim.report.plots import plot_envelope, save_png

    env = run.envelope
    fig = Figure(figsize=RUN_PLOT_SIZE, layout="constrained")
    ax = fig.subplots()
    columns = int(RUN_PLOT_SIZE[0] * RUN_PLOT_DPI)  # the figure's; the axes span fewer
    for column, label in lines:
        lo, hi = env[f"{column}_min"], env[f"{column}_max"]
        plot_envelope(ax, env["time"], lo, hi, columns=columns, lw=0.6, label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right")
    ax.set_title(("stable" if run.stable else "UNSTABLE") + f" - {run.message}", fontsize=8)
    return save_png(fig, path, dpi=RUN_PLOT_DPI)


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


def record_run(
    cfg: RigConfig, controller: Any | None, folder: Path, fmt: str = "csv", progress: bool = False
) -> RecordedRun:
    """:func:`vco_cosim.cosim.runner.record_run`, imported where it runs (in the worker:
    this process never loads the simulation), the CSV formatted on two cores."""
    from vco_cosim.cosim.runner import record_run as run_into_folder

    return run_into_folder(cfg, controller, folder, fmt, progress, processes=2)


def load_plotting() -> None:
    """Import what :func:`write_plots` needs (done while the worker runs)."""
    import vco_cosim.report.plots  # noqa: F401 - matplotlib's Figure and Agg canvas


def write_results(
    config_path: Path,
    cfg: RigConfig,
    controller: Any | None,
    folder: Path,
    fmt: str = "csv",
    plots: bool = True,
    progress: bool = False,
) -> RecordedRun:
    """Run into ``folder`` (the temporary of :func:`output_folder`): the record streams there
    from the isolated worker during the simulation, the summary and plots follow."""
    recorded = call_isolated(
        record_run,
        cfg,
        controller,
        folder,
        fmt,
        progress,
        meanwhile=load_plotting if plots else None,
        **isolation_options(cfg),
    )
    doc = summary_document(recorded, config_path, cfg.to_dict())
    (folder / "summary.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    if plots:
        write_plots(recorded, folder)
    return recorded


def load_run_controller(path: Path) -> Any:
    """The controller of a controller.json: its state-space block, or for smc and
    adaptive-lqr (stored as kernel parameters) a block that runs the C kernel."""
    from vco_cosim.export.stored import StoredKernel, load_exportable

    controller = load_exportable(path)
    if isinstance(controller, StoredKernel):
        from vco_cosim.cosim.kernel_block import KernelBlock

        return KernelBlock(controller)
    return controller


def run(args: argparse.Namespace) -> int:
    cfg = load_run_config(args)
    controller = None
    if args.controller is not None:
        controller = load_run_controller(args.controller)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    inputs = [*config_inputs(cfg, args.config), args.controller]
    with output_folder(args.out, NAME, inputs=inputs, overwrite=overwrite_allowed(args)) as tmp:
        check_record_size(cfg.n_steps, args.format, args.out, where=tmp)
        recorded = write_results(
            args.config, cfg, controller, tmp, args.format, not args.no_plots, progress
        )
    out = resolve_target(args.out)
    s = recorded.summary
    if not recorded.stable:
        print(
            f"vco-cosim run: error: {args.config}: {recorded.message}; record kept in {out}",
            file=sys.stderr,
        )
        return EXIT_UNSTABLE
    print(
        f"{out}: {s['steps']} steps, rms acceleration {s['rms_acceleration']:.4g} m/s², "
        f"rms control {s['rms_control']:.4g} N, real-time factor {s['real_time_factor']:.1f}"
    )
    return 0
