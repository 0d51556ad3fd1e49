"""Where the project's data lives: the Modelica library and the prebuilt FMUs."""

from __future__ import annotations

import os
from pathlib import Path


def repo_root() -> Path:
    """The folder holding `modelica/` and `fmus/` (``VCO_COSIM_HOME`` overrides it)."""
    env = os.environ.get("VCO_COSIM_HOME")
    if env:
        return Path(env).resolve()
    return Path(__file__).resolve().parents[1]


def modelica_dir() -> Path:
    return repo_root() / "modelica"


def fmus_dir() -> Path:
    return repo_root() / "fmus"
