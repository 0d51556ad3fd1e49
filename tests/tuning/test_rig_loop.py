"""The linear rig closed with the C controller kernel equals the FMU co-simulation."""

from __future__ import annotations

import numpy as np
import pytest

from vco_cosim.control.design import design_controller
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import build_rig
from vco_cosim.tuning.linear_rig import LinearRig, simulate_linear
from vco_cosim.tuning.rig_loop import COLUMNS, run_rig_loop, sensor_noise_of

TS = 5e-5
#: relative to max |.| of the FMU run: the loop reproduces the FMUs' doStep and runs the
#: master's controller kernel, so only rounding is left (as tests/tuning/test_linear_rig.py)
TOL = 1e-11
LQR = design_controller("lqr", {"Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4}, TS)


def config(preset: str, noise: float, bound: float = 1e6, duration: float = 0.2) -> RigConfig:
    sim = {"step": TS, "duration": duration, "seed": 7, "divergence_bound": bound}
    return RigConfig.from_dict(
        {
            "simulation": sim,
            "structure": {"preset": preset},
            "actuator": {"preset": "proof-mass"},
            "disturbance": {"kind": "white-noise", "variance": 1.0},
            "sensor": {"noise_std": noise},
        }
    )


def loop_run(lin: LinearRig, controller, seed: int, columns=COLUMNS) -> dict:
    dist, noise = lin.signals(lin.n_steps(), seed)
    return run_rig_loop(lin, controller, dist, noise, columns)


@pytest.mark.parametrize(("preset", "noise"), [("rco", 0.3), ("s4", 0.0)])
@pytest.mark.parametrize("kind", ["none", "lqr", "smc"])
def test_rig_loop_equals_fmu_cosimulation(preset, noise, kind):
    ctrl = {"none": None, "lqr": LQR, "smc": design_controller("smc", {}, TS)}[kind]
    cfg = config(preset, noise)
    with build_rig(cfg) as rig:
        ref = simulate(rig, ctrl, cfg.duration, TS, seed=11).data
    fast = loop_run(LinearRig.from_config(cfg), ctrl, 11)
    assert fast["acceleration_true"].size == len(ref)
    for col in COLUMNS:
        r = ref[col].to_numpy()
        scale = max(np.max(np.abs(r)), 1e-300)
        assert np.max(np.abs(fast[col] - r)) <= TOL * scale, col


def test_columns_subset_and_the_noise_without_the_disturbance_draw():
    lin = LinearRig.from_config(config("s1", 0.2))
    full = loop_run(lin, LQR, 3)
    part = loop_run(lin, LQR, 3, ("force", "acceleration_true"))
    assert set(part) == {"force", "acceleration_true"}
    for col in part:
        np.testing.assert_array_equal(part[col], full[col])
    _, noise = lin.signals(lin.n_steps(), 3)
    np.testing.assert_array_equal(sensor_noise_of(lin, lin.n_steps(), 3, None), noise)
    with pytest.raises(ValueError, match="unknown columns"):
        loop_run(lin, LQR, 3, ("speed",))


def test_divergence_stops_where_the_dss_path_stops():
    lin = LinearRig.from_config(config("s1", 0.0, bound=0.5))
    fast = loop_run(lin, None, 4)
    ref = simulate_linear(lin, None, seed=4)
    stop = int(np.argmax(np.isnan(ref["acceleration_true"])))
    assert 0 < stop < lin.n_steps()  # the bound is reached within the run
    assert fast["acceleration_true"].size == stop
    assert abs(fast["acceleration_true"][-1]) > 0.5


def test_a_controller_without_a_kernel_is_left_to_the_caller():
    class Gain:  # a user's own Python block: no C kernel
        sample_time = TS

        def step(self, y: float) -> float:
            return -y

    lin = LinearRig.from_config(config("s1", 0.0))
    assert loop_run(lin, Gain(), 1) is None


def _history_cols(ctrl) -> np.ndarray:
    cols = [f"theta_next_{i}" for i in range(4)]
    return ctrl.history[cols].to_numpy()


def test_guarded_adaptive_is_tuned_by_the_block_window_by_window():
    """With the guard the block decides (its eigenvalue test), as in the master's loop."""
    from vco_cosim.tuning.adaptive import run_adaptive_linear

    params = {"a": 1e6, "d": 20.0, "lower": -30.0, "upper": 30.0, "seed": 0, "guard": True}
    cfg = config("s1", 0.0, duration=0.4)  # 4 iterations
    ref_ctrl = design_controller("adaptive-lqr", params, TS)
    with build_rig(cfg) as rig:
        simulate(rig, ref_ctrl, cfg.duration, TS, seed=2)
    ctrl = design_controller("adaptive-lqr", params, TS)
    run_adaptive_linear(LinearRig.from_config(cfg), ctrl, seed=2)
    assert ctrl.history["guard_rejected"].any()
    assert list(ctrl.history["guard_rejected"]) == list(ref_ctrl.history["guard_rejected"])
    np.testing.assert_allclose(_history_cols(ctrl), _history_cols(ref_ctrl), atol=1e-10)


def test_self_tuned_adaptive_replays_the_windows_before_a_divergence():
    """The kernel tunes itself; after a divergence the block holds the complete windows."""
    from vco_cosim.tuning.adaptive import run_adaptive_linear

    params = {"a": 0.05, "seed": 1}
    probe = run_adaptive_linear(LinearRig.from_config(config("s1", 0.0, duration=0.5)),
                                design_controller("adaptive-lqr", params, TS), seed=2)  # fmt: skip
    # first exceeded after step 2500 (the margin: both runs' rounding)
    bound = float(np.max(np.abs(probe["acceleration_true"][:2500]))) * (1 + 1e-9)
    cfg = config("s1", 0.0, bound=bound, duration=0.5)
    ref_ctrl = design_controller("adaptive-lqr", params, TS)
    with build_rig(cfg) as rig:
        ref = simulate(rig, ref_ctrl, cfg.duration, TS, seed=2)
    ctrl = design_controller("adaptive-lqr", params, TS)
    fast = run_adaptive_linear(LinearRig.from_config(cfg), ctrl, seed=2)
    assert not ref.stable and 2500 < len(fast) < 10000
    assert len(ctrl.evaluations) == len(ref_ctrl.evaluations) == (len(fast) - 1) // 1000
    np.testing.assert_allclose(ctrl.evaluations["L"], ref_ctrl.evaluations["L"], rtol=1e-10)
    np.testing.assert_allclose(_history_cols(ctrl), _history_cols(ref_ctrl), atol=1e-10)


def test_kernel_theta_is_the_replayed_blocks():
    """After a self-tuned run θ comes from the kernel until the block's records are read;
    the block's own NLSPSA over the replayed sums lands on the same θ."""
    ctrl = design_controller("adaptive-lqr", {"a": 0.05, "relative": True, "seed": 3}, TS)
    lin = LinearRig.from_config(config("s4", 0.1, duration=0.4))
    loop_run(lin, ctrl, 5, ("acceleration_true",))
    from_kernel = ctrl.theta
    assert ctrl._unsettled  # not replayed yet
    assert len(ctrl.history) == 4  # reading the records replays the run
    assert not ctrl._unsettled
    assert np.max(np.abs(from_kernel)) > 0.01  # θ moved
    np.testing.assert_allclose(ctrl.theta, from_kernel, rtol=0, atol=1e-12)


def test_without_the_compiled_loop_the_interval_path_runs(monkeypatch):
    """No compiler: run_adaptive_linear falls back to the dss kernel interval by interval
    (the Tustin compensator of each gain), the same run to rounding."""
    from vco_cosim.tuning import rig_loop
    from vco_cosim.tuning.adaptive import run_adaptive_linear

    lin = LinearRig.from_config(config("s1", 0.1, duration=0.3))
    fast_ctrl = design_controller("adaptive-lqr", {"a": 0.05, "seed": 2}, TS)
    fast = run_adaptive_linear(lin, fast_ctrl)
    monkeypatch.setattr(rig_loop, "library", lambda: None)
    slow_ctrl = design_controller("adaptive-lqr", {"a": 0.05, "seed": 2}, TS)
    slow = run_adaptive_linear(lin, slow_ctrl)
    for col in ("acceleration", "control", "acceleration_true"):
        r = slow[col].to_numpy()
        assert np.max(np.abs(fast[col].to_numpy() - r)) <= 1e-8 * np.max(np.abs(r)), col
    np.testing.assert_allclose(_history_cols(fast_ctrl), _history_cols(slow_ctrl), atol=1e-10)
    assert np.max(np.abs(_history_cols(slow_ctrl))) > 1e-3  # θ moved
