"""`vco-cosim robustness CONFIG [--erk ...] [--erc ...] [--out DIR]`: the ErK x ErC map.

For the configured structure and the nominal controller (or --controller controller.json):
stability and peak reduction at the open-loop peaks for every actuator stiffness error
ErK and damping error ErC in percent (default -50, -25, 0, 25, 50 each; -50 = -50 %, unlike
the config's [actuator] stiffness_error, a fraction), each in (-100, 100) % as there. Writes
DIR/robustness.csv, DIR/robustness.png (heat map) and DIR/robustness.json (method, peaks),
checked before the map is computed and written whole (:mod:`vco_cosim.outputs`).

Unstable cells are what a map is for: they are marked (``stable`` False, no reduction,
"unstable" in the heat map) and the command exits 0. It exits 3 when the NOMINAL cell -
the configuration's own ErK, ErC - is unstable: then the controller fails as designed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from vco_cosim.analysis.robustness import DEFAULT_ERRORS_PCT, RobustnessMap, robustness_map
from vco_cosim.atomic import write_text
from vco_cosim.commands._common import add_overwrite_arguments, config_inputs, overwrite_allowed
from vco_cosim.cosim.config import MAX_ACTUATOR_ERROR, load_config
from vco_cosim.cosim.isolation import call_isolated, isolation_options
from vco_cosim.errors import ConfigError
from vco_cosim.jsonutil import json_safe
from vco_cosim.outputs import output_folder

NAME = "robustness"
HELP = "ErK x ErC map of stability and peak reduction (Tables 3.2, 3.3, 3.6, 3.7)"
EXIT_UNSTABLE = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, help="rig configuration (TOML)")
    parser.add_argument(
        "--erk",
        type=float,
        nargs="+",
        default=list(DEFAULT_ERRORS_PCT),
        metavar="PCT",
        help="actuator stiffness errors ErK in percent (-50 = -50 %%), each in (-100, 100)",
    )
    parser.add_argument(
        "--erc",
        type=float,
        nargs="+",
        default=list(DEFAULT_ERRORS_PCT),
        metavar="PCT",
        help="actuator damping errors ErC in percent (-50 = -50 %%), each in (-100, 100)",
    )
    parser.add_argument("--out", type=Path, default=Path("robustness"), help="output folder")
    parser.add_argument(
        "--controller",
        type=Path,
        default=None,
        help="controller.json to use instead of the configured design",
    )
    parser.add_argument(
        "--method",
        choices=("auto", "linear", "simulate"),
        default="auto",
        help="exact sampled-data FRF (linear) or simulation + H1",
    )
    progress = parser.add_mutually_exclusive_group()
    progress.add_argument("--progress", dest="progress", action="store_true", default=None)
    progress.add_argument("--no-progress", dest="progress", action="store_false")
    add_overwrite_arguments(parser)


def _write_text(path: Path, text: str) -> None:
    write_text(path, text)


def write_map(rmap: RobustnessMap, out: Path, config: Path) -> None:
    """robustness.csv, robustness.json and robustness.png in ``out``."""
    from vco_cosim.report.robustness_plot import plot_robustness_map

    _write_text(out / "robustness.csv", rmap.table.to_csv(index=False))
    meta = {
        "config": str(config),
        "method": rmap.method,
        "notes": rmap.notes,
        "controller_kind": rmap.controller_kind,
        "open_loop_peaks_hz": rmap.peaks_hz,
        "nominal": json_safe(rmap.nominal),
        "unstable_cells_pct": [list(cell) for cell in rmap.unstable_cells()],
    }
    _write_text(out / "robustness.json", json.dumps(meta, indent=2) + "\n")
    plot_robustness_map(
        rmap,
        out / "robustness.png",
        f"{config.name}: {rmap.controller_kind}, reduction at open-loop peaks",
    )


def fractions(option: str, percent: list[float], symbol: str) -> list[float]:
    """``--erk``/``--erc`` values (percent) as fractions; ConfigError naming the option and
    value, in percent, outside (-100, 100) % (the range of the config's fractions)."""
    limit = 100 * MAX_ACTUATOR_ERROR
    for value in percent:
        given = f"{option} {value:g}"
        if not math.isfinite(value):
            raise ConfigError(f"{given}: must be a finite percentage")
        if value <= -limit:
            raise ConfigError(
                f"{given}: {value:g} % makes the physical {symbol} <= 0; {option} is in "
                f"percent (-50 = -50 %) and each value must lie in (-{limit:g}, {limit:g}) %"
            )
        if value >= limit:
            raise ConfigError(
                f"{given}: +{value:g} % is {1 + value / 100:g} times the nominal {symbol}, "
                f"outside the range of actuator errors; {option} is in percent (50 = +50 %) "
                f"and each value must lie in (-{limit:g}, {limit:g}) %"
            )
    return [v / 100 for v in percent]


def run(args: argparse.Namespace) -> int:
    erk = fractions("--erk", args.erk, "k0")
    erc = fractions("--erc", args.erc, "c0")
    cfg = load_config(args.config)
    controller = None
    if args.controller is not None:
        from vco_cosim.control.base import load_controller

        controller = load_controller(args.controller)
    show = sys.stderr.isatty() if args.progress is None else args.progress
    inputs = [*config_inputs(cfg, args.config), args.controller]
    with output_folder(args.out, NAME, inputs=inputs, overwrite=overwrite_allowed(args)) as tmp:
        rmap = call_isolated(
            robustness_map,
            cfg,
            erk,
            erc,
            controller,
            args.method,
            progress=show,
            **isolation_options(cfg),
        )
        write_map(rmap, tmp, args.config)
    print(f"{args.out}: {rmap.method} ({'; '.join(rmap.notes)})")
    print(rmap.table.to_string(index=False, float_format=lambda v: f"{v:.6g}"))
    unstable = rmap.unstable_cells()
    print(f"{len(unstable)} of {len(rmap.table)} cells unstable (no reduction)")
    nominal = rmap.nominal
    if nominal and not nominal["stable"]:
        print(
            f"vco-cosim robustness: error: {args.config}: the nominal cell (ErK"
            f" {nominal['erk_pct']:g} %, ErC {nominal['erc_pct']:g} %) is unstable;"
            f" map written to {args.out}",
            file=sys.stderr,
        )
        return EXIT_UNSTABLE
    return 0
