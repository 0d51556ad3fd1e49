"""Shared fixtures of the export tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from export_helpers import write_rig


@pytest.fixture
def rig_toml(tmp_path: Path) -> Path:
    """A short RCO + proof-mass rig with the LQR-Manual controller."""
    return write_rig(tmp_path)
