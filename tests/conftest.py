"""Shared fixtures: paths to the repository's data."""

from __future__ import annotations

from pathlib import Path

import pytest

from vco_cosim.paths import fmus_dir, repo_root


@pytest.fixture(scope="session")
def repo() -> Path:
    return repo_root()


@pytest.fixture(scope="session")
def fmus() -> Path:
    return fmus_dir()
