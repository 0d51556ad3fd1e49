"""Shared pieces of the commands: the config arguments, atomic output folders and files."""

from __future__ import annotations

import argparse
import contextlib
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from vco_cosim.cosim.config import RigConfig


@contextlib.contextmanager
def atomic_folder(out: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling folder; on success it replaces ``out``, on error it goes."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path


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
