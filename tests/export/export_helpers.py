"""Helpers of the export tests: a short RCO + proof-mass rig configuration."""

from __future__ import annotations

from pathlib import Path

RIG_TOML = """
[simulation]
step = 5e-5
duration = {duration}
seed = 3

[structure]
preset = "rco"

[actuator]
preset = "proof-mass"
stiffness_error = 0.1

[disturbance]
kind = "white-noise"
variance = 1.0

[controller]
kind = "{kind}"
{params}
"""
LQR = "Q = [1.0, 1.0, 1.5, 1.0]\nR = 1e-4"


def write_rig(folder: Path, kind: str = "lqr", duration: float = 0.25, params: str = LQR) -> Path:
    """A rig configuration in ``folder`` (RCO, proof-mass with ErK = 10 %, white noise)."""
    path = folder / f"rig_{kind}.toml"
    text = RIG_TOML.format(duration=duration, kind=kind, params=params if kind != "none" else "")
    path.write_text(text)
    return path
