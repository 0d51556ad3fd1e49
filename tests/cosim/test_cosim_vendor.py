"""Vendor-style FMUs run through a port map, as Co-Simulation and as Model Exchange only."""

from __future__ import annotations

from pathlib import Path

import pytest
from cosim_helpers import max_rel_error

from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import build_rig
from vco_cosim.cosim.runner import design_from_config
from vco_cosim.cosim.slaves import read_description
from vco_cosim.errors import ConfigError, SimulationError

PORTS = {
    "force_input": "frame.F_actuator",
    "disturbance_input": "shaker.F",
    "displacement": "sensor.s",
    "velocity": "sensor.v",
    "acceleration": "sensor.a",
}
LQR = {"kind": "lqr", "Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4}


def vendor_config(fmu: Path, ports=None, controller=None, duration=0.2, **structure):
    d = {
        "simulation": {"step": 5e-5, "duration": duration},
        "structure": {"fmu": str(fmu), "ports": PORTS if ports is None else ports, **structure},
        "disturbance": {"kind": "white-noise"},
        "controller": controller or {"kind": "none"},
    }
    return RigConfig.from_dict(d, source="rig.toml")


def run(cfg: RigConfig):
    with build_rig(cfg) as rig:
        return simulate(rig, design_from_config(cfg, rig)), rig


def test_vendor_fmu_looks_like_a_vendors(vendor_fmus, fmus) -> None:
    md = read_description(vendor_fmus["cs"])
    names = {v.name: v for v in md.modelVariables}
    assert "frame.F_actuator" in names and "F_actuator" not in names
    assert names["frame.m"].variability == "fixed"
    actuator = {v.valueReference for v in read_description(fmus / "actuator.fmu").modelVariables}
    assert {names[p].valueReference for p in PORTS.values()} & actuator  # references collide
    assert read_description(vendor_fmus["me"]).coSimulation is None


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_vendor_fmu_matches_library_fmu_and_lqr_reduces(vendor_fmus, kind) -> None:
    duration = 0.2 if kind == "cs" else 0.1
    params = {"frame.m": 1.2, "frame.k": 1.0e6, "frame.c": 10.95}
    vendor, rig = run(vendor_config(vendor_fmus[kind], duration=duration, parameters=params))
    assert rig.structure.interface == kind
    lib_cfg = RigConfig.from_dict(
        {
            "simulation": {"step": 5e-5, "duration": duration},
            "structure": {"preset": "rco", "interface": "cs"},
            "disturbance": {"kind": "white-noise"},
        },
        source="lib.toml",
    )
    library, _ = run(lib_cfg)
    assert (
        max_rel_error(
            vendor.data["acceleration"].to_numpy(), library.data["acceleration"].to_numpy()
        )
        < 1e-6
    )
    closed, _ = run(vendor_config(vendor_fmus[kind], controller=LQR, duration=duration))
    s_open, s_closed = vendor.summary(), closed.summary()
    assert s_closed["rms_acceleration"] < 0.8 * s_open["rms_acceleration"]


def test_fmu_without_input_interpolation_is_held(vendor_fmus) -> None:
    cfg = vendor_config(vendor_fmus["nointerp"])
    with build_rig(cfg) as rig:
        assert rig.coupling_flags() == 4  # only the actuator gets host slopes
        assert simulate(rig, None).stable


def test_parameters_only_before_initialization(vendor_fmus) -> None:
    cfg = vendor_config(vendor_fmus["cs"], parameters={"frame.m": 2.0})
    with build_rig(cfg) as rig:
        simulate(rig, None, duration=0.01)
        with pytest.raises(SimulationError):
            rig.structure.set_parameters({"frame.m": 3.0})


def test_missing_variable_is_named(vendor_fmus) -> None:
    ports = {**PORTS, "force_input": "frame.F"}
    with pytest.raises(ConfigError) as exc:
        build_rig(vendor_config(vendor_fmus["cs"], ports=ports))
    assert str(exc.value) == (
        "rig.toml: [structure.ports] force_input: variable 'frame.F' not found in vendor_frame.fmu"
    )


def test_input_mapped_to_an_output_is_refused(vendor_fmus) -> None:
    ports = {**PORTS, "force_input": "sensor.a"}
    with pytest.raises(
        ConfigError,
        match=r"force_input: variable 'sensor.a' of vendor_frame.fmu has causality "
        r"'output'.*needs a continuous Real input",
    ):
        build_rig(vendor_config(vendor_fmus["cs"], ports=ports))
    ports = {**PORTS, "acceleration": "shaker.F"}
    with pytest.raises(
        ConfigError, match="acceleration: variable 'shaker.F' of vendor_frame.fmu has causality"
    ):
        build_rig(vendor_config(vendor_fmus["cs"], ports=ports))


def test_missing_port_and_unknown_port(vendor_fmus) -> None:
    ports = {k: v for k, v in PORTS.items() if k != "velocity"}
    with pytest.raises(ConfigError, match=r"\[structure.ports\] velocity: missing"):
        build_rig(vendor_config(vendor_fmus["cs"], ports=ports))
    with pytest.raises(ConfigError, match="speed: unknown port role"):
        build_rig(vendor_config(vendor_fmus["cs"], ports={**PORTS, "speed": "sensor.v"}))


def test_unknown_parameter_and_non_positive_mass(vendor_fmus) -> None:
    with pytest.raises(ConfigError, match=r"\[structure.parameters\] m: parameter 'm' not"):
        build_rig(vendor_config(vendor_fmus["cs"], parameters={"m": 1.0}))
    with pytest.raises(ConfigError, match=r"frame.m: a mass must be > 0"):
        build_rig(vendor_config(vendor_fmus["cs"], parameters={"frame.m": 0.0}))


def test_me_only_fmu_cannot_be_forced_to_cs(vendor_fmus) -> None:
    with pytest.raises(ConfigError, match="interface: vendor_frame_me.fmu has no Co-Sim"):
        build_rig(vendor_config(vendor_fmus["me"], interface="cs"))


def test_step_the_fmu_cannot_take_is_a_simulation_error(vendor_fmus) -> None:
    # a stiffness the FMU cannot step (RK4 diverges; the exact step map is refused)
    cfg = vendor_config(vendor_fmus["cs"], parameters={"frame.k": 1e80})
    cfg.divergence_bound = float("inf")
    with build_rig(cfg) as rig, pytest.raises(SimulationError) as exc:
        simulate(rig, None)
    msg = str(exc.value)
    assert msg.startswith("vendor_frame.fmu (structure): fmi2DoStep(t=") and "fmi2Error" in msg
    assert "not finite" in msg  # the FMU's own log message is part of it


def test_me_slave_restarts_for_a_second_run(vendor_fmus) -> None:
    cfg = vendor_config(vendor_fmus["me"], duration=0.02)
    with build_rig(cfg) as rig:
        first = simulate(rig, None).data["acceleration"].to_numpy()
        second = simulate(rig, None).data["acceleration"].to_numpy()
    assert first.any() and (first == second).all()
