"""The compiled ME integrator (cosim/me_compiled.py, c/me_adapter.c): accuracy, events,
stiffness stop, and the RCO ME rig in the compiled loop against the CS run."""

from __future__ import annotations

import ctypes
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cosim_helpers import damping_controller

from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.me_compiled import CompiledMESlave, compiled_fmi3_cs, compiled_fmi3_me
from vco_cosim.cosim.rig import build_rig
from vco_cosim.cosim.runner import design_from_config
from vco_cosim.cosim.slaves import ModelExchangeSlave
from vco_cosim.errors import ConfigError, SimulationError

DATA = Path(__file__).resolve().parent / "data"
REFERENCE = DATA / "reference_fmus2"
BALL = REFERENCE / "BouncingBall.fmu"
RTOL = 1e-9
#: BouncingBall's defaults: h0 = 1 m, g = 9.81 m/s^2, e = 0.7, at rest below v_min = 0.1 m/s
H0, G, E, V_MIN = 1.0, 9.81, 0.7, 0.1


def analytic_bounces() -> list[float]:
    """Bounce times of the ball dropped from H0: t1 = sqrt(2 H0 / g), then 2 v_n / g apart."""
    t = math.sqrt(2.0 * H0 / G)
    v, out = E * G * t, [t]
    while v > V_MIN:
        t += 2.0 * v / G
        out.append(t)
        v *= E
    return out


def open_slave(path: Path, params: dict[str, float] | None = None) -> CompiledMESlave:
    slave = CompiledMESlave(path, "structure", rtol=RTOL)
    slave.set_parameters(params or {})
    slave.initialize(0.0)
    return slave


def run_ball(h: float, n: int) -> tuple[np.ndarray, list[float]]:
    """Heights at t_k = k h and the event times the integrator reported."""
    with open_slave(BALL) as ball:
        get = ball.real_getter([ball.variables["h"].vr])
        heights, events, seen = [], [], 0
        for k in range(n):
            heights.append(get()[0])
            ball.do_step(k * h, h)
            count = ball.stats()["events"]
            if count > seen:
                events.append(ball.last_event_time())
                seen = count
        return np.array(heights), events


@pytest.mark.parametrize(("h", "bounces"), [(1e-3, 10), (0.05, 5)])
def test_bounce_times_match_the_analytic_ones(h: float, bounces: int) -> None:
    """Located on the dense output: the error is the integration error, ~rtol * 1 s, far
    below the 1e-6 s allowed. With h = 0.05 s the integrator's steps span many
    milliseconds, so the dense output (not a short step) places the event; the first five
    bounces are > 0.15 s apart, one per communication step."""
    _, events = run_ball(h, int(2.6 / h))
    expected = analytic_bounces()[:bounces]
    assert len(events) >= bounces
    np.testing.assert_allclose(events[:bounces], expected, rtol=0, atol=1e-6)


def test_bouncing_ball_matches_fmpy_cvode() -> None:
    """Same trajectory as fmpy's own CVode run: both integrate to rtol 1e-9 of |h| <= 1 m;
    1e-6 m leaves a wide margin for the error amplified at a bounce (|v| / g-scaled)."""
    from fmpy import simulate_fmu

    h, n = 1e-3, 2400
    ref = simulate_fmu(
        str(BALL),
        fmi_type="ModelExchange",
        solver="CVode",
        stop_time=n * h,
        output_interval=h,
        relative_tolerance=RTOL,
        output=["h"],
    )
    heights, events = run_ball(h, n)
    t = ref["time"]
    fmpy_events = t[1:][np.diff(t) == 0.0]  # fmpy records an event twice
    np.testing.assert_allclose(events[: len(fmpy_events)], fmpy_events, rtol=0, atol=1e-6)
    k = np.round(t / h).astype(int)
    on_grid = (np.abs(k * h - t) < 1e-12) & (k < n)
    assert on_grid.sum() > n // 2
    np.testing.assert_allclose(heights[k[on_grid]], ref["h"][on_grid], rtol=0, atol=1e-6)


def test_dahlquist_follows_the_exponential() -> None:
    """der(x) = -k x: x(t) = exp(-k t); the global error stays a few rtol."""
    with open_slave(REFERENCE / "Dahlquist.fmu", {"k": 3.0}) as s:
        get = s.real_getter([s.variables["x"].vr])
        h = 1e-2
        for k in range(100):
            s.do_step(k * h, h)
        assert get()[0] == pytest.approx(math.exp(-3.0), rel=1e3 * RTOL)
        assert s.stats()["events"] == 0 and s.fmi_handles()["component"] != 0


def test_a_stiff_fmu_stops_with_one_line_naming_cvode() -> None:
    """k h = 1e4 per communication step: far beyond DOPRI5's stability limit (~3.3)."""
    slave = open_slave(REFERENCE / "Dahlquist.fmu", {"k": 1e7})
    with slave as s, pytest.raises(SimulationError) as info:
        for k in range(10):
            s.do_step(k * 1e-3, 1e-3)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("Dahlquist.fmu (structure) is too stiff for the compiled ME integrator")
    assert msg.endswith('; set [structure] me_solver = "cvode"')


def test_no_states_just_updates_outputs() -> None:
    """Feedthrough (nx = 0): the output follows the held input after each step."""
    with open_slave(REFERENCE / "Feedthrough.fmu") as s:
        u, y = s.variables["Float64_continuous_input"].vr, s.variables["Float64_continuous_output"]
        s.real_setter([u])(2.5)
        s.do_step(0.0, 0.1)
        assert s.real_getter([y.vr])()[0] == 2.5


H = 5e-5


def rco_config(interface: str, duration: float = 0.2, **structure: str) -> RigConfig:
    return RigConfig.from_dict(
        {
            "simulation": {"step": H, "duration": duration, "seed": 1},
            "structure": {"preset": "rco", "interface": interface, **structure},
            "actuator": {"preset": "proof-mass"},
            "disturbance": {"kind": "white-noise", "variance": 1.0},
            "controller": {"kind": "lqr", "Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4},
        },
        source="test.toml",
    )


def run_lqr(cfg: RigConfig, **kw) -> tuple[np.ndarray, bool, type]:
    with build_rig(cfg) as rig:
        res = simulate(rig, design_from_config(cfg, rig), **kw)
        kind = type(rig.structure)
    return res.data["acceleration"].to_numpy(), res.fast_path, kind


def rel_rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b**2)))


def test_rco_me_rig_in_the_compiled_loop_matches_cs(fmus) -> None:
    """The library's CS FMU steps RK4 with fine substeps; both solve the same ODE far
    below 1e-6 relative (rtol 1e-9), and the predictor slopes reach the ME integrator."""
    cs, _, _ = run_lqr(rco_config("cs"))
    me, fast, kind = run_lqr(rco_config("me"))
    assert fast and kind is CompiledMESlave
    assert rel_rms(me, cs) < 1e-6


def test_python_loop_and_compiled_loop_agree_on_the_me_slave(fmus) -> None:
    """Both loops call the same adapter functions in the same order; only the controller's
    arithmetic (numpy vs C) differs by rounding, as for CS slaves."""
    fast, used_fast, _ = run_lqr(rco_config("me", duration=0.05))
    slow, used_slow, _ = run_lqr(rco_config("me", duration=0.05), fast_path=False)
    assert used_fast and not used_slow
    assert np.max(np.abs(fast - slow)) <= 1e-12 * np.max(np.abs(slow))


def test_me_solver_cvode_selects_the_cvode_slave(fmus) -> None:
    with build_rig(rco_config("me", duration=0.01, me_solver="cvode")) as rig:
        assert type(rig.structure) is ModelExchangeSlave


def test_me_solver_is_validated() -> None:
    with pytest.raises(ConfigError, match=r"\[structure\] me_solver.*compiled, cvode"):
        rco_config("me", me_solver="rk4")


def test_diverging_me_run_stops_early_and_keeps_its_record(fmus) -> None:
    cfg = rco_config("me", duration=0.5)
    cfg.divergence_bound = 1e4
    with build_rig(cfg) as rig:
        res = simulate(rig, damping_controller(H, gain=-2e4))
    assert not res.stable and "unstable" in res.message
    assert 0 < len(res.data) < cfg.n_steps
    assert np.isfinite(res.data["acceleration"].to_numpy()).all()


# --- FMI 3.0 ------------------------------------------------------------------------------

REF3 = DATA / "reference_fmus3"


def fmi3_me(name: str) -> Any:
    from fmpy import read_model_description

    path = REF3 / name
    slave = compiled_fmi3_me(path, "structure", read_model_description(str(path)), RTOL, "rig")
    slave.set_parameters({})
    slave.initialize(0.0)
    return slave


def test_fmi3_bounce_times_match_the_analytic_ones() -> None:
    with fmi3_me("BouncingBall.fmu") as ball:
        events, seen = [], 0
        for k in range(2600):
            ball.do_step(k * 1e-3, 1e-3)
            if ball.stats()["events"] > seen:
                seen = ball.stats()["events"]
                events.append(ball.last_event_time())
    expected = analytic_bounces()
    np.testing.assert_allclose(events[: len(expected) - 1], expected[:-1], rtol=0, atol=1e-6)


def test_fmi3_time_events_without_states() -> None:
    """Stair (nx = 0): its counter steps at every whole second, a time event each."""
    with fmi3_me("Stair.fmu") as stair:
        for k in range(25):
            stair.do_step(k * 0.1, 0.1)
        assert stair.stats()["events"] == 2 and stair.last_event_time() == pytest.approx(2.0)


def test_fmi3_array_ports_keep_cvode(fmus) -> None:
    """StateSpace's u and y are arrays: their elements are not plain value references."""
    from test_fmi3_slaves import config, state_space_structure

    from vco_cosim.cosim.slaves_fmi3 import Fmi3ModelExchangeSlave

    with build_rig(config(state_space_structure())) as rig:
        assert type(rig.structure) is Fmi3ModelExchangeSlave


def test_fmi3_cs_adapter_steps_like_the_python_slave() -> None:
    """Dahlquist (FMI 3 CS): fmi3DoStep through cs3_* (what the compiled loop calls) gives
    the values the Python slave's own fmi3DoStep gives."""
    from fmpy import read_model_description

    from vco_cosim.cosim.me_compiled import load_adapter

    path = REF3 / "Dahlquist.fmu"
    md = read_model_description(str(path))
    lib, values = load_adapter(), []
    for through_adapter in (True, False):
        with compiled_fmi3_cs(path, "structure", md) as s:
            s.set_parameters({"k": 2.0})
            s.initialize(0.0)
            handles, x = s.fmi_handles(), s.variables["x"].vr
            vr, out = (ctypes.c_uint * 1)(x), (ctypes.c_double * 1)()
            for k in range(20):
                if through_adapter:
                    assert (
                        lib.cs3_do_step(
                            ctypes.c_void_p(handles["component"]),
                            ctypes.c_double(k * 0.05),
                            ctypes.c_double(0.05),
                            1,
                        )
                        == 0
                    )
                else:
                    s.do_step(k * 0.05, 0.05)
            assert lib.cs3_get_real(ctypes.c_void_p(handles["component"]), vr, 1, out) == 0
            values.append(out[0])
    assert values[0] == values[1] and 0.0 < values[0] < 1.0


def test_a_stiff_structure_stops_the_compiled_loop_with_the_hint(fmus) -> None:
    """c = 1e9 N s/m on 1.2 kg: an eigenvalue of -c/m ~ -8e8 1/s, so the explicit method's
    stable step (~3.3 / 8e8 s) is ~1e-4 of the communication step: stiff."""
    cfg = rco_config("me", duration=0.01)
    cfg.structure.parameters["c"] = 1e9
    with build_rig(cfg) as rig, pytest.raises(SimulationError) as info:
        simulate(rig, design_from_config(cfg, rig))
    msg = str(info.value)
    assert msg.startswith("sdof.fmu (structure) is too stiff for the compiled ME integrator at t")
    assert msg.endswith('set [structure] me_solver = "cvode"') and "\n" not in msg
