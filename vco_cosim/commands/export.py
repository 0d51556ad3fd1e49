"""`vco-cosim export`: the designed controller (or the whole rig) as artefacts other tools run.

- ``export controller.json --fmu ctl.fmu [--fmi 2|3]``: a Co-Simulation FMU of the law (any
  designed kind: smc and adaptive-lqr from controller.json's ``kernel``, export/stored.py);
- ``export controller.json --c DIR [--float32]``: the C kernel, its parameters and a test
  program (:func:`vco_cosim.control.cexport.write_c`);
- ``export CONFIG.toml --ssp rig.ssp``: the closed rig as an SSP 1.0 archive.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from vco_cosim.commands._common import add_overwrite_arguments, overwrite_allowed
from vco_cosim.errors import ConfigError

NAME = "export"
HELP = "export the controller as an FMU or C sources, or the whole rig as an SSP archive"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "source", type=Path, help="controller.json (--fmu, --c) or rig configuration (--ssp)"
    )
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--fmu", metavar="FILE", help="write a Co-Simulation FMU (.fmu)")
    what.add_argument("--c", metavar="DIR", help="write the C sources into a new folder")
    what.add_argument("--ssp", metavar="FILE", help="write the rig as an SSP archive (.ssp)")
    parser.add_argument("--fmi", choices=("2", "3"), default="2", help="FMI version of --fmu")
    parser.add_argument(
        "--float32", action="store_true", help="--c: single-precision kernel (vco_real = float)"
    )
    add_overwrite_arguments(parser)


def run(args: argparse.Namespace) -> int:
    if args.float32 and args.c is None:
        raise ConfigError("--float32: applies to --c only")
    if args.fmu is not None:
        return _export_fmu(args)
    if args.c is not None:
        return _export_c(args)
    return _export_ssp(args)


def _export_fmu(args: argparse.Namespace) -> int:
    from vco_cosim.export.fmu import controller_fmu_bytes, marked
    from vco_cosim.export.stored import load_exportable
    from vco_cosim.outputs import output_file

    controller = load_exportable(args.source)
    with output_file(
        args.fmu,
        inputs=[args.source],
        overwrite=overwrite_allowed(args),
        example="controller.fmu",
        suffixes=(".fmu",),
        option="--fmu",
    ) as tmp:
        tmp.write_bytes(marked(controller_fmu_bytes(controller, args.fmi), NAME))
    print(f"{args.source}: {controller.kind} controller, Ts = {controller.sample_time:g} s")
    print(f"written: {args.fmu} (FMI {args.fmi}.0 Co-Simulation)")
    return 0


def _export_c(args: argparse.Namespace) -> int:
    from vco_cosim.control.cexport import write_c
    from vco_cosim.export.stored import load_exportable
    from vco_cosim.outputs import output_folder

    controller = load_exportable(args.source)
    options = {"inputs": [args.source], "overwrite": overwrite_allowed(args), "option": "--c"}
    with output_folder(args.c, NAME, **options) as tmp:
        files = write_c(controller, tmp, float32=args.float32)
    precision = "float32" if args.float32 else "float64"
    print(f"{args.source}: {controller.kind} controller ({precision})")
    print(f"written: {args.c}/ ({len(files)} files)")
    return 0


def _export_ssp(args: argparse.Namespace) -> int:
    from vco_cosim.export.ssp import export_ssp

    return export_ssp(args, NAME)
