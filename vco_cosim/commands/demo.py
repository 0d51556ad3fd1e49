"""The main job on built-in defaults (what `vco-cosim` with no arguments runs)."""

from __future__ import annotations

import argparse

from vco_cosim.commands.fmus import format_catalogue

NAME = "demo"
HELP = "the main job on built-in defaults"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="out/demo", help="output folder")


def run(args: argparse.Namespace) -> int:
    print(format_catalogue())
    return 0
