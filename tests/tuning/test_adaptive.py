"""VCO-LQR-A: the θ ≡ 0 controller is the fixed LQR, the fast loops equal the master's run,
and the stability guard rejects a destabilising update."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vco_cosim.control.adaptive_lqr import (
    Q_INITIAL,
    R_INITIAL,
    AdaptiveLQRController,
    design_loop_radius,
)
from vco_cosim.control.design import design_controller
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import build_rig
from vco_cosim.errors import DesignError
from vco_cosim.tuning.adaptive import interval_sums, run_adaptive_fmu, run_adaptive_linear
from vco_cosim.tuning.linear_rig import LinearRig

TS = 5e-5


def adaptive(**params) -> AdaptiveLQRController:
    return design_controller("adaptive-lqr", params, TS)


def rig_config(preset: str, duration: float = 0.3, noise: float = 0.2) -> RigConfig:
    return RigConfig.from_dict(
        {
            "simulation": {"step": TS, "duration": duration, "seed": 5},
            "structure": {"preset": preset},
            "actuator": {"preset": "proof-mass"},
            "disturbance": {"kind": "white-noise", "variance": 1.0},
            "sensor": {"noise_std": noise},
        }
    )


def test_theta_zero_gives_the_fixed_lqr_commands():
    ad = adaptive()
    frozen = AdaptiveLQRController(
        ad.plant, ad.K_initial, ad.L, TS, replace(ad.tuning, enabled=False)
    )
    lqr = design_controller("lqr", {"Q": list(Q_INITIAL), "R": R_INITIAL}, TS)
    for mine, ref in zip(frozen.linear_matrices(np.zeros(4)), (lqr.A, lqr.B, lqr.C, lqr.D),
                         strict=True):  # fmt: skip
        np.testing.assert_array_equal(mine, ref)
    cfg = rig_config("s1", duration=0.5)
    with build_rig(cfg) as rig:  # the separable observer + gain, step by step (Python loop)
        u_a = simulate(rig, frozen, 0.5, TS, fast_path=False).data["control"].to_numpy()
        u_l = simulate(rig, lqr, 0.5, TS).data["control"].to_numpy()
    # measured 1.7e-11; the observer's VCO row carries the (L3 - 1)/mv cancellation of lqr.py
    assert np.max(np.abs(u_a - u_l)) < 1e-9 * np.max(np.abs(u_l))


def test_online_spsa_follows_table_5_1():
    ad = adaptive(seed=3)
    y = np.random.default_rng(1).standard_normal(10 * 1000)
    for v in y:
        ad.step(v)
    hist, ev = ad.history, ad.evaluations
    assert len(hist) == 5 and len(ev) == 10
    assert list(ev["side"][:2]) == ["plus", "minus"]
    # L̂ (5.7) of each evaluation is (1/fs) Σ y² over its m = 1000 samples
    np.testing.assert_allclose(ev["L"], interval_sums(y, 1 / TS), rtol=1e-12)
    th = hist[[f"theta_{i}" for i in range(4)]].to_numpy()
    nxt = hist[[f"theta_next_{i}" for i in range(4)]].to_numpy()
    assert np.all(np.abs(nxt - th) <= 0.05 + 1e-15)  # d of (5.6)
    first = ev.iloc[0][[f"theta_{i}" for i in range(1, 5)]].to_numpy(dtype=float)
    np.testing.assert_allclose(np.abs(first), 0.06)


def _compare(ref, other, cols=("acceleration", "control")) -> float:
    worst = 0.0
    for col in cols:
        r = ref[col].to_numpy()
        worst = max(worst, np.max(np.abs(other[col].to_numpy() - r)) / np.max(np.abs(r)))
    return worst


@pytest.mark.parametrize("preset", ["s1", "s3"])
def test_fmu_interval_loop_equals_master_python_loop(preset):
    cfg = rig_config(preset)
    ctrl = adaptive(a=0.05, seed=2)  # a larger a: θ moves visibly in 3 iterations
    with build_rig(cfg) as rig:
        ref = simulate(rig, ctrl, cfg.duration, TS).data  # Python loop: ctrl.step per sample
        h_ref = ctrl.history
        fast = run_adaptive_fmu(rig, ctrl, cfg.duration)
    assert np.max(np.abs(h_ref["theta_next_0"])) > 1e-3
    assert _compare(ref, fast) < 1e-8
    np.testing.assert_allclose(ctrl.history["theta_next_0"], h_ref["theta_next_0"], atol=1e-10)


def test_linear_interval_loop_equals_master_python_loop():
    cfg = rig_config("s1")
    ctrl = adaptive(a=0.05, seed=4)
    with build_rig(cfg) as rig:
        ref = simulate(rig, ctrl, cfg.duration, TS).data
    h_ref = ctrl.history
    fast = run_adaptive_linear(LinearRig.from_config(cfg), ctrl)
    assert _compare(ref, fast, ("acceleration", "control", "acceleration_true")) < 1e-8
    cols = [f"theta_next_{i}" for i in range(4)]
    np.testing.assert_allclose(ctrl.history[cols], h_ref[cols], atol=1e-10)


def test_guard_rejects_a_destabilising_update():
    # a forced large step: a huge a and d = 20 in bounds ±30 make every update saturate
    params = dict(a=1e6, d=20.0, lower=-30.0, upper=30.0, seed=0)
    y = np.random.default_rng(2).standard_normal(8 * 1000)
    free, guarded = adaptive(**params), adaptive(guard=True, **params)
    for v in y:
        free.step(v)
        guarded.step(v)
    radius = [design_loop_radius(free.plant, free.gain(t), free.L, TS)
              for t in free.history[[f"theta_next_{i}" for i in range(4)]].to_numpy()]  # fmt: skip
    assert max(radius) >= 1.0  # unguarded, some update destabilises the design loop
    hist = guarded.history
    assert hist["guard_rejected"].any()
    rej = hist[hist["guard_rejected"]]
    for i in range(4):  # θ stays where it was
        np.testing.assert_array_equal(rej[f"theta_next_{i}"], rej[f"theta_{i}"])
    kept = hist[[f"theta_next_{i}" for i in range(4)]].to_numpy()
    assert all(guarded.is_design_stable(t) for t in kept)


def _theta_path(ctrl: AdaptiveLQRController, y: np.ndarray) -> np.ndarray:
    for v in y:
        ctrl.step(float(v))
    return ctrl.history[[f"theta_next_{i}" for i in range(4)]].to_numpy()


def test_relative_step_does_not_depend_on_the_vibration_level():
    """relative=True: SPSA sees L̂± / mean(L̂±), so the θ path is the same for a measured
    signal 30x larger; with the absolute loss of (5.7) it is not."""
    y = np.random.default_rng(3).standard_normal(12 * 1000)
    rel = [_theta_path(adaptive(relative=True, a=0.04, c=0.3, seed=1), g * y) for g in (1, 30)]
    np.testing.assert_allclose(rel[0], rel[1], rtol=0, atol=1e-12)
    assert np.any(rel[0] != 0.0)
    ab = [_theta_path(adaptive(a=0.04, c=0.3, seed=1), g * y) for g in (1, 30)]
    assert np.max(np.abs(ab[0] - ab[1])) > 1e-3


def test_bad_parameters_raise():
    with pytest.raises(DesignError, match="unknown"):
        adaptive(gain=3)
    with pytest.raises(DesignError, match="'a'"):
        adaptive(a=-1.0)
    for key in ("relative", "guard"):
        with pytest.raises(DesignError, match=f"'{key}' must be true or false"):
            adaptive(**{key: "false"})


def test_fast_loops_refuse_a_run_shorter_than_one_iteration():
    cfg = rig_config("s1", duration=0.05)  # 1000 samples < 2 m = 2000
    with pytest.raises(DesignError, match="the run has 1000"):
        run_adaptive_linear(LinearRig.from_config(cfg), adaptive(), duration=0.05)
    with build_rig(cfg) as rig, pytest.raises(DesignError, match="m = 1000"):
        run_adaptive_fmu(rig, adaptive(), 0.05)
