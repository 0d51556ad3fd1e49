"""Fixtures of the FMU builder tests: the test library built once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from vco_cosim.fmu.build import build_all

DATA = Path(__file__).parent / "data"
TEST_TOML = DATA / "build.toml"
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The FMUs of tests/fmu/data/build.toml, built into a fresh folder."""
    out = tmp_path_factory.mktemp("fmus")
    build_all(TEST_TOML, out, progress=lambda msg: None)
    return out


@pytest.fixture(scope="session")
def built_rk4(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The test library's sdof built with ``stepping = "rk4"`` (the override)."""
    out = tmp_path_factory.mktemp("fmus-rk4")
    build_all(TEST_TOML, out, only=["sdof"], progress=lambda msg: None, stepping="rk4")
    return out
