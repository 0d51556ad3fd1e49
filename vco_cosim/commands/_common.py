"""Shared pieces of the commands: the rig-configuration argument and ``--force``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from vco_cosim.cosim.config import RigConfig


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """The rig configuration argument and ``--force`` (accept a VCO violating the band)."""
    parser.add_argument("config", type=Path, help="rig configuration file (TOML, .ssd, .ssp)")
    parser.add_argument(
        "--force",
        action="store_true",
        help="design even if the VCO violates the band conditions (2.19)/(2.20) (warns)",
    )


def load_run_config(args: argparse.Namespace) -> RigConfig:
    """The configuration named on the command line, with the ``--force`` run option."""
    from vco_cosim.cosim.config import load_config

    cfg = load_config(args.config)
    cfg.force_vco = args.force
    return cfg
