"""`vco-cosim frf CONFIG --out DIR`: open/closed-loop FRF, peak table and a Bode-style PNG.

DIR receives ``frf.csv`` (freq_hz, open_db, closed_db), ``peaks.csv`` (peak_hz, open_db,
closed_db, reduction_db at the open-loop peaks in the configured band), ``frf.png``, and
``frf_estimate.csv`` when the simulated estimate was computed. For linear time-invariant
rigs with a linear controller the main table is the exact sampled-data response of the
linearised FMUs; otherwise (or with ``--method estimate``) it is the H1 (white noise) or
sweep estimate from an open- and a closed-loop run. DIR is checked before anything is
computed and written whole (:mod:`vco_cosim.outputs`).

An unstable closed loop (spectral radius of the sampled loop >= 1, or a closed-loop run
that diverges or grows) gets no reduction: ``closed_db`` and ``reduction_db`` are empty,
the ``stable`` column of peaks.csv is False, the plot and stderr say why, exit status 3.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from vco_cosim.analysis.study import FrfStudy, frf_study
from vco_cosim.commands._common import (
    add_config_arguments,
    config_inputs,
    load_run_config,
    overwrite_allowed,
)
from vco_cosim.cosim.isolation import call_isolated, isolation_options
from vco_cosim.outputs import output_folder

if TYPE_CHECKING:
    import pandas as pd

NAME = "frf"
HELP = "frequency response disturbance -> acceleration, open and closed loop, with peaks"
EXIT_UNSTABLE = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser)
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--method",
        choices=("auto", "exact", "estimate"),
        default="auto",
        help="exact sampled-data FRF, simulated estimate, or exact where possible (default)",
    )
    parser.add_argument(
        "--no-estimate", action="store_true", help="with auto: skip the simulated estimate"
    )


def format_peaks(peaks: pd.DataFrame, stable: bool = True) -> str:
    """The peak table as text; an unstable loop's closed-loop columns read "unstable"."""
    if peaks.empty:
        return "no open-loop peaks in the band"
    if not stable:
        shown = peaks[["peak_hz", "open_db"]].assign(closed_db="unstable", reduction_db="-")
        return shown.to_string(
            index=False, formatters={"peak_hz": "{:8.2f}".format, "open_db": "{:8.2f}".format}
        )
    return peaks.to_string(
        index=False,
        formatters={
            "peak_hz": "{:8.2f}".format,
            "open_db": "{:8.2f}".format,
            "closed_db": "{:8.2f}".format,
            "reduction_db": "{:8.2f}".format,
        },
    )


def write_study(study: FrfStudy, folder: Path, title: str) -> None:
    from vco_cosim.report.plots import plot_frf

    study.table().to_csv(folder / "frf.csv", index=False)
    study.peaks.assign(stable=study.stable).to_csv(folder / "peaks.csv", index=False)
    if study.estimate:
        import pandas as pd

        pd.DataFrame(study.estimate).to_csv(folder / "frf_estimate.csv", index=False)
    plot_frf(
        study.freq_hz,
        study.open_db,
        study.closed_db,
        folder / "frf.png",
        peaks=study.peaks,
        title=f"{title} ({study.method})"
        + ("" if study.stable else f"\nclosed loop UNSTABLE: {study.stability}"),
        labels=("without control", "with control" if study.stable else "with control: unstable"),
    )


def run(args: argparse.Namespace) -> int:
    cfg = load_run_config(args)
    inputs = config_inputs(cfg, args.config)
    with output_folder(args.out, NAME, inputs=inputs, overwrite=overwrite_allowed(args)) as tmp:
        study = call_isolated(
            frf_study, cfg, args.method, simulate_too=not args.no_estimate, **isolation_options(cfg)
        )
        write_study(study, tmp, args.config.stem)
    print(
        f"{args.config}: {study.method} FRF, open-loop peaks in {cfg.band[0]:g}-{cfg.band[1]:g} Hz"
    )
    print(format_peaks(study.peaks, study.stable))
    print(f"written: {args.out}/frf.csv, peaks.csv, frf.png")
    if not study.stable:
        print(
            f"vco-cosim frf: error: {args.config}: closed loop unstable, no reduction"
            f" ({study.stability}); written to {args.out}",
            file=sys.stderr,
        )
        return EXIT_UNSTABLE
    return 0
