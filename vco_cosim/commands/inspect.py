"""`vco-cosim inspect FILE.fmu`: variables, causalities, FMI types, default experiment."""

from __future__ import annotations

import argparse
import json

from vco_cosim.fmu.inspect import describe, format_description

NAME = "inspect"
HELP = "show the variables, causalities, FMI types and default experiment of any FMU"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("fmu", help="path to an FMI 2.0 FMU")
    parser.add_argument("--json", action="store_true", help="print JSON")


def run(args: argparse.Namespace) -> int:
    info = describe(args.fmu)
    print(json.dumps(info, indent=2) if args.json else format_description(info))
    return 0
