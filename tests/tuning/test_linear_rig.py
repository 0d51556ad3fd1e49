"""The linear-rig fast path equals the FMU co-simulation for the same seed."""

from __future__ import annotations

import numpy as np
import pytest

from vco_cosim.control.design import design_controller
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import build_rig
from vco_cosim.tuning.linear_rig import (
    LinearRig,
    check_against_master,
    dss_run,
    fmu_substeps,
    simulate_linear,
)
from vco_cosim.tuning.rco import exact_loss, loss_418

#: fast path vs FMU run, relative to max |.| of the FMU run. The fast path reproduces the
#: FMUs' doStep (exact discretisation, or RK4 substeps), so only rounding is left.
TOL = 1e-11
LQR_MANUAL = design_controller("lqr", {"Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4}, 5e-5)


def config(preset: str, interpolation: str = "auto", coupling: str = "predictor",
           noise: float = 0.0, duration: float = 0.2) -> RigConfig:  # fmt: skip
    return RigConfig.from_dict(
        {
            "simulation": {"step": 5e-5, "duration": duration, "seed": 7, "coupling": coupling},
            "structure": {"preset": preset},
            "actuator": {"preset": "proof-mass"},
            "disturbance": {"kind": "white-noise", "variance": 1.0, "interpolation": interpolation},
            "sensor": {"noise_std": noise},
        }
    )


CASES = [
    ("rco", "auto", "predictor", 0.0),  # the master's defaults: FOH disturbance, predictor
    ("rco", "hold", "predictor", 0.3),  # held disturbance (tuning), sensor noise
    ("structure5", "hold", "zoh", 0.0),  # plain ZOH coupling
    ("s4", "auto", "predictor", 0.0),  # 9-mode plate
]


@pytest.mark.parametrize(("preset", "interp", "coupling", "noise"), CASES)
def test_fast_path_equals_fmu_cosimulation(preset, interp, coupling, noise):
    cfg = config(preset, interp, coupling, noise)
    lin = LinearRig.from_config(cfg)
    with build_rig(cfg) as rig:
        ref = simulate(rig, LQR_MANUAL, cfg.duration, cfg.step, seed=11)
    fast = simulate_linear(lin, LQR_MANUAL, cfg.duration, seed=11)
    np.testing.assert_array_equal(fast["disturbance"], ref.data["disturbance"].to_numpy())
    for col in ("acceleration", "control", "acceleration_true", "displacement", "force"):
        r = ref.data[col].to_numpy()
        err = np.max(np.abs(fast[col] - r)) / np.max(np.abs(r))
        assert err < TOL, (col, err)


def test_loss_on_fast_path_equals_loss_of_fmu_run():
    cfg = config("rco", "hold", duration=0.5)
    lin = LinearRig.from_config(cfg)
    with build_rig(cfg) as rig:
        d = simulate(rig, LQR_MANUAL, 0.5, 5e-5, seed=3).data
    j_ref = loss_418(d["acceleration"].to_numpy(), d["control"].to_numpy())
    f = simulate_linear(lin, LQR_MANUAL, 0.5, seed=3)
    assert loss_418(f["acceleration"], f["control"]) == pytest.approx(j_ref, rel=1e-8)


def test_time_varying_rig_is_detected():
    cfg = config("s2", "hold")
    lin = LinearRig.from_config(cfg)  # linearised at t = 0
    assert check_against_master(config("rco", "hold"), LinearRig.from_config(config("rco", "hold")),
                                LQR_MANUAL) < 1e-8  # fmt: skip
    assert check_against_master(cfg, lin, LQR_MANUAL, duration=0.2) > 1e-6


def test_kernel_matches_numpy_loop(monkeypatch):
    rng = np.random.default_rng(0)
    a = 0.5 * rng.standard_normal((5, 5)) / np.sqrt(5)
    b, c, d = rng.standard_normal((5, 3)), rng.standard_normal((2, 5)), rng.standard_normal((2, 3))
    e = rng.standard_normal((300, 3))
    x1 = np.zeros(5)
    y1, k1 = dss_run((a, b, c, d), x1, e)
    from vco_cosim.tuning import linear_rig

    monkeypatch.setattr(linear_rig, "_kernel", lambda: None)
    x2 = np.zeros(5)
    y2, k2 = dss_run((a, b, c, d), x2, e)
    assert k1 == k2 == 300
    np.testing.assert_allclose(y1, y2, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(x1, x2, rtol=1e-12, atol=1e-12)


def test_divergence_stops_the_run():
    a = np.array([[1.5]])
    y, k = dss_run((a, np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1))), np.zeros(1),
                   np.ones((200, 1)), bound=1e3, row=0)  # fmt: skip
    assert k < 200 and np.all(np.isnan(y[k + 1 :]))
    assert abs(y[k, 0]) > 1e3


def test_exact_loss_is_the_mean_of_simulated_losses():
    cfg = config("rco", "auto", duration=0.5)  # FOH disturbance: d_k and d_{k+1} both enter
    lin = LinearRig.from_config(cfg)
    n = lin.n_steps()
    sims = []
    for seed in range(40):
        f = simulate_linear(lin, LQR_MANUAL, seed=seed, columns=("acceleration", "control"))
        sims.append(loss_418(f["acceleration"], f["control"]))
    sem = np.std(sims, ddof=1) / np.sqrt(len(sims))
    assert abs(np.mean(sims) - exact_loss(lin, LQR_MANUAL, n, (1.0, 1.0))) < 3 * sem


def test_substeps_follow_the_stepping_in_the_fmu_manifest(tmp_path):
    """Exact-stepping FMUs are discretised exactly (None), RK4 ones by their substeps."""
    import json
    from types import SimpleNamespace

    entries = [
        {"name": "e", "file": "e.fmu", "guid": "{1}", "max_step": 1e-5, "stepping": "exact"},
        {"name": "r", "file": "r.fmu", "guid": "{2}", "max_step": 1e-5, "stepping": "rk4"},
        {"name": "old", "file": "old.fmu", "guid": "{3}", "max_step": 1e-5},
    ]
    (tmp_path / "manifest.json").write_text(json.dumps({"fmus": entries}))

    def slave(name, guid):
        return SimpleNamespace(path=tmp_path / f"{name}.fmu", md=SimpleNamespace(guid=guid))

    assert fmu_substeps(slave("e", "{1}"), 5e-5) is None
    assert fmu_substeps(slave("r", "{2}"), 5e-5) == 5
    assert fmu_substeps(slave("old", "{3}"), 5e-5) == 5  # manifests before "stepping": RK4
    assert fmu_substeps(slave("r", "{9}"), 5e-5) is None  # another build: unknown
