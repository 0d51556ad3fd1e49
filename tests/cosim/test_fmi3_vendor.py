"""A vendor-style FMI 3.0 structure: arrays for forces, motions and parameters (issue 11).

The FMU (``vendor3_fmus.py``, built by gcc) is a two-mass chain with every port and
parameter a Float64 array [2]; mass 1 is the damping point (``F_act[1]``, ``acc[1]`` ...).
"""

from __future__ import annotations

import numpy as np
import pytest
from cosim_helpers import max_rel_error
from vendor3_fmus import PORTS

from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import build_rig
from vco_cosim.cosim.runner import design_from_config
from vco_cosim.errors import ConfigError

LQR = {"kind": "lqr", "Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4}


def config(
    fmu, controller=None, duration=0.1, simulation=None, disturbance=None, **structure
) -> RigConfig:
    return RigConfig.from_dict(
        {
            "simulation": {"step": 5e-5, "duration": duration, "seed": 1, **(simulation or {})},
            "structure": {"fmu": str(fmu), "ports": PORTS, **structure},
            "actuator": {"preset": "proof-mass"},
            "disturbance": {"kind": "white-noise", **(disturbance or {})},
            "controller": controller or {"kind": "none"},
        },
        source="rig.toml",
    )


def run(cfg: RigConfig):
    with build_rig(cfg) as rig:
        return simulate(rig, design_from_config(cfg, rig)), rig.structure.interface


@pytest.mark.slow
def test_cs_is_stable_and_lqr_reduces_the_damping_point_acceleration(fmus, vendor3_fmus):
    """0.5 s: the lightly damped resonance needs a few hundred periods to build up."""
    open_loop, interface = run(config(vendor3_fmus["both"], duration=0.5))
    closed, _ = run(config(vendor3_fmus["both"], controller=LQR, duration=0.5))
    assert interface == "cs"
    a_open = open_loop.data["acceleration"].to_numpy()
    assert np.all(np.isfinite(a_open)) and np.max(np.abs(a_open)) < 1e3
    assert closed.summary()["rms_acceleration"] < 0.8 * open_loop.summary()["rms_acceleration"]


def test_array_parameters_change_the_structure(fmus, vendor3_fmus):
    """A stiffer chain ([k1, k2] as a TOML array) moves less under the same disturbance."""
    base, _ = run(config(vendor3_fmus["both"]))
    stiff, _ = run(config(vendor3_fmus["both"], parameters={"stiffness": [4.0e6, 2.0e5]}))
    x_base = np.std(base.data["displacement"].to_numpy())
    assert np.std(stiff.data["displacement"].to_numpy()) < 0.7 * x_base


def test_array_parameter_of_the_wrong_length_is_refused(fmus, vendor3_fmus):
    cfg = config(vendor3_fmus["both"], parameters={"mass": [1.2, 0.3, 0.1]})
    with pytest.raises(ConfigError, match=r"parameters\] mass: expected shape \[2\]"):
        build_rig(cfg)


@pytest.mark.slow
def test_me_equals_cs_and_me_only_runs_with_lqr(fmus, vendor3_fmus):
    """Inputs held in both (coupling zoh, disturbance hold), so the two interfaces solve
    the same problem: RK4 at <= 1e-5 s and CVode at rtol 1e-9 both resolve the chain's
    modes (< 300 Hz) far below the 1e-4 bound."""
    held = {"coupling": "zoh"}
    dist = {"interpolation": "hold"}
    cs, _ = run(config(vendor3_fmus["both"], simulation=held, disturbance=dist))
    me, interface = run(
        config(vendor3_fmus["both"], simulation=held, disturbance=dist, interface="me")
    )
    assert interface == "me"
    for signal in ("acceleration", "displacement", "velocity"):
        got, want = me.data[signal].to_numpy(), cs.data[signal].to_numpy()
        assert max_rel_error(got, want) < 1e-4, signal
    # ME only, LQR, against the open loop of the same chain through CS (equal, as above)
    open_cs, _ = run(config(vendor3_fmus["both"], duration=0.5))
    closed_me, interface = run(config(vendor3_fmus["me_only"], controller=LQR, duration=0.5))
    assert interface == "me"
    assert closed_me.summary()["rms_acceleration"] < 0.8 * open_cs.summary()["rms_acceleration"]
