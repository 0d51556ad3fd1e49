"""FMI 3.0 import: slaves, array ports and parameters, refusals (issue 11).

The Modelica Association's FMI 3.0 Reference FMUs (``data/reference_fmus3``, BSD-2-Clause,
see LICENSE.txt and README.md there). StateSpace (x' = A x + B u, y = C x + D u, sizes
m = n = r = 3 in this build) is parameterised as the RCO SDOF of Table 4.1 with the
states scaled to the RCO FMU's nominals (z1 = 1e6 x, z2 = 1e4 v), so CVode's absolute
tolerances (rtol * nominal, nominal 1 here) are the RCO's: its record must then equal
the ``rco`` preset's run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.ports import bind_ports
from vco_cosim.cosim.rig import build_rig, shape_problem
from vco_cosim.cosim.runner import design_from_config
from vco_cosim.cosim.slaves_fmi3 import (
    Fmi3CoSimSlave,
    Fmi3ModelExchangeSlave,
    element_vr,
    split_vr,
)
from vco_cosim.errors import ConfigError

REF3 = Path(__file__).resolve().parent / "data" / "reference_fmus3"
STATE_SPACE = REF3 / "StateSpace.fmu"
M, C, K = 1.2, 10.95, 1.0e6  # RCO, Table 4.1 (the `rco` preset)
SX, SV = 1e6, 1e4  # state scaling to the RCO FMU's nominals (1e-6 m, 1e-4 m/s)
LQR = {"kind": "lqr", "Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4}
PORTS = {
    "force_input": "u[1]",
    "disturbance_input": "u[2]",
    "displacement": "y[1]",
    "velocity": "y[2]",
    "acceleration": "y[3]",
}


def rco_state_space() -> dict[str, list]:
    """A, B, C, D (3x3, zero-padded) of the RCO with scaled states, u = [F_act, F_dist]."""
    a = [[0.0, SX / SV, 0.0], [-K / M * SV / SX, -C / M, 0.0], [0.0, 0.0, 0.0]]
    b = [[0.0, 0.0, 0.0], [SV / M, SV / M, 0.0], [0.0, 0.0, 0.0]]
    c = [[1 / SX, 0.0, 0.0], [0.0, 1 / SV, 0.0], [-K / M / SX, -C / M / SV, 0.0]]
    d = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1 / M, 1 / M, 0.0]]
    return {"A": a, "B": b, "C": c, "D": d}


def config(structure: dict, controller: dict | None = None, duration: float = 0.1) -> RigConfig:
    return RigConfig.from_dict(
        {
            "simulation": {"step": 5e-5, "duration": duration, "seed": 1},
            "structure": structure,
            "actuator": {"preset": "proof-mass"},
            "disturbance": {"kind": "white-noise"},
            "controller": controller or {"kind": "none"},
        },
        source="rig.toml",
    )


def state_space_structure(**extra: object) -> dict:
    # u starts at "1 2 3" in the FMU: start it at rest like the RCO (u[3] is unused)
    params = {**rco_state_space(), "u": [0.0, 0.0, 0.0]}
    return {
        "fmu": str(STATE_SPACE),
        "interface": "me",
        "ports": PORTS,
        "parameters": params,
        **extra,
    }


def record(cfg: RigConfig):
    with build_rig(cfg) as rig:
        return simulate(rig, design_from_config(cfg, rig))


def rel_rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2)))


@pytest.mark.slow
@pytest.mark.parametrize("controller", [None, LQR], ids=["uncontrolled", "lqr"])
def test_state_space_fmu_equals_the_rco_preset(fmus, controller) -> None:
    ours = record(config(state_space_structure(), controller))
    rco = record(config({"preset": "rco", "interface": "me"}, controller))
    for signal in ("acceleration", "displacement", "velocity", "force"):
        got, want = ours.data[signal].to_numpy(), rco.data[signal].to_numpy()
        assert rel_rms(got, want) < 1e-5, signal


def test_element_vr_round_trip() -> None:
    assert split_vr(7) == (7, None)
    assert split_vr(element_vr(7, 0)) == (7, 0)
    assert split_vr(element_vr(2**31, 8)) == (2**31, 8)


@pytest.fixture(scope="module")
def state_space_variables() -> dict:
    with Fmi3CoSimSlave(STATE_SPACE, "structure") as slave:
        return dict(slave.variables)


def test_array_shapes_come_from_structural_parameters(state_space_variables) -> None:
    assert state_space_variables["A"].shape == (3, 3)
    assert state_space_variables["u"].shape == (3,)
    assert state_space_variables["m"].shape == ()


def test_array_element_ports_bind_with_their_flat_index(state_space_variables) -> None:
    bound = bind_ports(
        "structure", PORTS, state_space_variables, where="[structure.ports]", fmu_name="ss"
    )
    assert split_vr(bound.vr("disturbance_input")) == (9, 1)
    assert split_vr(bound.vr("acceleration")) == (10, 2)


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("y[4]", "outside the array 'y' [3]"),
        ("y[0]", "outside the array 'y' [3]"),
        ("y[1,1]", "outside the array 'y' [3]"),
        ("y", "is an array [3]; map one element"),
        ("z[1]", "variable 'z[1]' not found"),
        ("m", "is UInt64, not Real"),
    ],
)
def test_bad_array_ports_are_refused_in_one_line(state_space_variables, name, message) -> None:
    ports = {**PORTS, "acceleration": name}
    with pytest.raises(ConfigError, match="acceleration") as err:
        bind_ports("structure", ports, state_space_variables, where="[s.ports]", fmu_name="ss")
    assert message in str(err.value) and "\n" not in str(err.value)


def test_shape_problem_accepts_flat_and_nested() -> None:
    assert shape_problem([[1.0, 2.0], [3.0, 4.0]], (2, 2)) == ""
    assert shape_problem([1.0, 2.0, 3.0, 4.0], (2, 2)) == ""
    assert "expected shape [2, 2]" in shape_problem([1.0, 2.0, 3.0], (2, 2))
    assert "ragged" in shape_problem([[1.0], [2.0, 3.0]], (2, 2))
    assert "is an array [2, 2]" in shape_problem(1.0, (2, 2))
    assert "is a scalar" in shape_problem([1.0], ())
    assert shape_problem(2.0, ()) == ""


def test_wrong_array_parameter_shape_names_the_key() -> None:
    structure = state_space_structure()
    structure["parameters"]["A"] = [1.0, 2.0]
    with pytest.raises(ConfigError, match=r"\[structure.parameters\] A: expected shape \[3, 3\]"):
        build_rig(config(structure))


def test_structural_parameter_must_be_a_whole_number() -> None:
    structure = state_space_structure()
    structure["parameters"]["n"] = 2.5
    with pytest.raises(ConfigError, match=r"parameters\] n: structural parameter 'n' must be"):
        build_rig(config(structure))


def test_array_shapes_follow_a_structural_parameter_set_by_the_user() -> None:
    """n = 2 (a UInt64 structural parameter) resizes A, B, x; the ports' ranges follow."""
    with Fmi3CoSimSlave(STATE_SPACE, "structure") as slave:
        slave.resolve_structure({"n": 2})
        assert slave.variables["A"].shape == (2, 2)
        assert slave.variables["B"].shape == (2, 3)
        assert slave.variables["x"].shape == (2,)


def test_a_real_parameter_of_another_type_is_refused() -> None:
    from vco_cosim.cosim.rig import _check_parameters

    with Fmi3CoSimSlave(REF3 / "Feedthrough.fmu", "structure") as slave:
        cfg = config(state_space_structure())
        for name, kind in (("Int32_input", "Int32"), ("Float32_continuous_input", "Float32")):
            with pytest.raises(ConfigError, match=f"'{name}' is {kind}, not Real/Float64"):
                _check_parameters(cfg, "structure", slave, {name: 1.0})


def test_setting_one_element_keeps_the_others() -> None:
    """u[1] set to 5: u[2], u[3] keep their start values 2, 3 (D = I passes u to y)."""
    with Fmi3ModelExchangeSlave(STATE_SPACE, "structure") as slave:
        slave.set_parameters({"D": np.eye(3).tolist(), "C": np.zeros((3, 3)).tolist()})
        slave.initialize(0.0)
        slave.real_setter([element_vr(9, 0)])(5.0)
        y = slave.real_getter([element_vr(10, i) for i in range(3)])
        assert list(y()) == [5.0, 2.0, 3.0]
        slave.real_setter([element_vr(9, 2)])(-1.0)
        slave.do_step(0.0, 1e-3)
        assert list(y()) == [5.0, 2.0, -1.0]


def test_me_and_cs_agree_on_a_step_response() -> None:
    """x' = -x + u, u = 1 from x = 0: x(0.5) = 1 - exp(-0.5) (CS: the FMU's Euler, coarse)."""
    params = {"A": (-np.eye(3)).tolist(), "B": np.eye(3).tolist(), "C": np.eye(3).tolist()}
    params["D"] = np.zeros((3, 3)).tolist()
    exact = 1.0 - np.exp(-0.5)
    for cls, tol in ((Fmi3ModelExchangeSlave, 1e-6), (Fmi3CoSimSlave, 0.05)):
        with cls(STATE_SPACE, "structure") as slave:
            slave.set_parameters(params)
            slave.initialize(0.0)
            slave.real_setter([element_vr(9, 0)])(1.0)
            y = slave.real_getter([element_vr(10, 0)])
            for k in range(50):
                slave.do_step(k * 0.01, 0.01)
            assert abs(y()[0] - exact) < tol * exact, cls.__name__


def test_bouncing_ball_me_bounces() -> None:
    """State events: the ball (h0 = 1 m, e = 0.7) stays above the floor and bounces back."""
    with Fmi3ModelExchangeSlave(REF3 / "BouncingBall.fmu", "structure") as ball:
        ball.initialize(0.0)
        get = ball.real_getter([1, 3])
        heights, velocities = [], []
        for k in range(150):
            ball.do_step(k * 0.01, 0.01)
            h, v = get()
            heights.append(h)
            velocities.append(v)
        assert min(heights) > -1e-6
        assert max(velocities) > 1.0  # moving up after the first bounce (at ~0.45 s)


def test_fmu_with_no_continuous_states_runs() -> None:
    """Stair: a counter driven by time events only, no states."""
    with Fmi3ModelExchangeSlave(REF3 / "Stair.fmu", "structure") as stair:
        stair.initialize(0.0)
        counter = stair.variables["counter"]
        assert counter.type == "Int32"
        for k in range(30):
            stair.do_step(k * 0.1, 0.1)


def test_coarse_internal_step_picks_me_for_auto() -> None:
    structure = state_space_structure(interface="auto")
    with build_rig(config(structure)) as rig:
        assert rig.structure.interface == "me"  # fixedInternalStepSize = 1 s >> 5e-5 s


def test_coarse_internal_step_warns_for_cs() -> None:
    structure = state_space_structure(interface="cs")
    with pytest.warns(RuntimeWarning, match=r"StateSpace.fmu steps internally by 1(\.0)? s"):
        rig = build_rig(config(structure))
    rig.close()


def test_fmi3_calls_are_marked_on_the_breadcrumb() -> None:
    from vco_cosim.cosim import breadcrumb

    crumb = breadcrumb.active()
    with Fmi3CoSimSlave(STATE_SPACE, "structure") as slave:
        slave.initialize(0.0)
        before = crumb.progress()[0]
        slave.do_step(0.0, 0.5)
        where = crumb.where()
        assert crumb.progress()[0] > before
        assert (where.label, where.call, where.in_call) == (
            "StateSpace.fmu (structure)",
            "fmi3DoStep",
            False,
        )
        assert where.t == 0.5
        library, address = slave.fmi_binary()
        assert address != 0 and hasattr(library, "fmi3DoStep")
        assert slave.fmi_handles() is None  # the compiled loop falls back to Python


def test_every_fmi_slave_gives_its_binary(fmus) -> None:
    from vco_cosim.cosim.slaves import CoSimSlave, ModelExchangeSlave

    for cls, function in ((CoSimSlave, "fmi2DoStep"), (ModelExchangeSlave, "fmi2SetTime")):
        with cls(fmus / "sdof.fmu", "structure") as slave:
            library, address = slave.fmi_binary()
            assert address != 0 and hasattr(library, function)
    with Fmi3ModelExchangeSlave(STATE_SPACE, "structure") as slave:
        library, address = slave.fmi_binary()
        assert address != 0 and hasattr(library, "fmi3SetTime")


def test_a_second_run_of_the_same_rig_repeats_the_first() -> None:
    cfg = config(state_space_structure(), duration=0.005)
    with build_rig(cfg) as rig:
        first = simulate(rig, None).data["acceleration"].to_numpy()
        second = simulate(rig, None).data["acceleration"].to_numpy()
    assert np.array_equal(first, second) and np.any(first != 0.0)
