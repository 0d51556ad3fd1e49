"""Shared pieces of the commands: the rig-configuration argument, ``--force``,
``--overwrite`` and ``--force-vco``, and the input files of a configuration."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from vco_cosim.cosim.config import RigConfig

OVERWRITE_HELP = (
    "replace an existing output that is not a previous output of this command "
    "(never the current or home folder, nor one holding an input)"
)


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """The rig configuration argument, ``--force``, ``--overwrite`` and ``--force-vco``."""
    parser.add_argument("config", type=Path, help="rig configuration file (TOML, .ssd, .ssp)")
    parser.add_argument(
        "--force",
        action="store_true",
        help="both --overwrite and --force-vco",
    )
    parser.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)
    parser.add_argument(
        "--force-vco",
        action="store_true",
        help="design even if the VCO violates the band conditions (2.19)/(2.20) (warns)",
    )


def add_overwrite_arguments(parser: argparse.ArgumentParser) -> None:
    """``--overwrite`` and its synonym ``--force`` (commands without a VCO to force)."""
    parser.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)
    parser.add_argument("--force", action="store_true", help="the same as --overwrite")


def overwrite_allowed(args: argparse.Namespace) -> bool:
    """Whether the command line allows replacing an existing foreign output."""
    return bool(getattr(args, "force", False) or getattr(args, "overwrite", False))


def load_run_config(args: argparse.Namespace) -> RigConfig:
    """The configuration named on the command line, with the ``--force(-vco)`` run option."""
    from vco_cosim.cosim.config import load_config

    cfg = load_config(args.config)
    cfg.force_vco = bool(args.force or getattr(args, "force_vco", False))
    return cfg


def config_inputs(cfg: RigConfig, config_path: Path | None) -> list[Path]:
    """The files a rig configuration reads: itself, its FMUs (the library's folder for a
    preset), an SSP file and a disturbance CSV."""
    from vco_cosim.paths import fmus_dir

    paths = [] if config_path is None else [Path(config_path)]
    for spec in (cfg.structure, cfg.actuator, cfg.rig):
        if spec is None:
            continue
        if getattr(spec, "fmu", None) is not None:
            paths.append(Path(spec.fmu))
        if getattr(spec, "preset", None):
            paths.append(fmus_dir())
    if getattr(cfg.disturbance, "path", None) is not None:
        paths.append(Path(cfg.disturbance.path))
    ssp = cfg.raw.get("ssp") if isinstance(cfg.raw, dict) else None
    if isinstance(ssp, str):
        paths.append(Path(cfg.base_dir) / ssp)
    return paths
