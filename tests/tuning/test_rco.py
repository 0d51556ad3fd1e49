"""Offline RCO tuning (Fig. 4.2): design, loss (4.18), trials, and the `tune` command."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vco_cosim.cli import main
from vco_cosim.control.base import load_controller
from vco_cosim.control.design import design_controller
from vco_cosim.tuning.linear_rig import LinearRig
from vco_cosim.tuning.rco import (
    FixedSeed,
    RcoLoss,
    TuningSettings,
    designer_from_config,
    load_tuning_config,
    run_trial,
)

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "tune_rco.toml"


@pytest.fixture(scope="module")
def rco_loss() -> RcoLoss:
    cfg, _ = load_tuning_config(EXAMPLE)
    lin = LinearRig.from_config(cfg)
    designer = designer_from_config(cfg, lin.actuator_nominal)
    return RcoLoss(designer, TuningSettings().parametrization(), lin)


def small_config(tmp_path: Path, duration: float = 0.1, extra: str = "") -> Path:
    text = EXAMPLE.read_text().replace(
        'loss = "simulated"', f'loss = "simulated"\nduration = {duration}'
    )
    path = tmp_path / "tune.toml"
    path.write_text(text + extra)
    return path


def test_designer_matches_the_lqr_kind(rco_loss):
    psi = np.array([3.0, 4.0, 13.0, 4.0, 2e-3])
    fast = rco_loss.designer.controller(psi)
    ref = design_controller("lqr", {"Q": list(psi[:4]), "R": psi[4]}, 5e-5)
    for name in "ABCD":
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name))


def test_initial_loss_matches_the_thesis(rco_loss):
    theta0 = np.ones(5)  # Q0 = I, R0 = 1 (4.15)
    expected = rco_loss.expected(theta0)
    assert expected == pytest.approx(2.0176, rel=0.05)  # Table 4.3: J0 = 2.0176
    measured = [rco_loss(theta0, s) for s in range(6)]
    assert np.all(np.isfinite(measured)) and np.std(measured) > 0  # noisy, seed-dependent
    assert rco_loss(theta0, 3) == rco_loss(theta0, 3)  # reproducible per seed


def test_abs_parametrization_and_bad_weights(rco_loss):
    assert rco_loss(-np.ones(5), 1) == rco_loss(np.ones(5), 1)  # ψ = Ψ0 abs(θ) (4.12)
    assert math.isinf(rco_loss(np.array([1.0, 1.0, 1.0, 1.0, 0.0]), 1))  # R = 0: no design


def test_trial_history_and_incremental_file(rco_loss, tmp_path):
    settings = TuningSettings(iterations=6)
    out = tmp_path / "t.csv"
    hist = run_trial(rco_loss, settings, trial=0, seed=1, out_csv=out)
    assert list(hist["iteration"]) == list(range(7))
    assert np.all(np.isfinite(hist[["J", "q1", "r", "theta_5"]].to_numpy()))
    pd.testing.assert_frame_equal(pd.read_csv(out), hist, check_dtype=False)
    np.testing.assert_allclose(hist.loc[0, ["q1", "q2", "q3", "q4", "r"]], 1.0)
    again = run_trial(rco_loss, settings, trial=0, seed=1)
    pd.testing.assert_frame_equal(hist, again)


def test_fixed_noise_mode_sees_one_record(rco_loss):
    fixed = FixedSeed(rco_loss, 5)
    assert fixed(np.ones(5), 1) == fixed(np.ones(5), 2) == rco_loss(np.ones(5), 5)


def test_interrupted_trial_keeps_a_valid_history(rco_loss, tmp_path):
    calls = {"n": 0}

    class Interrupting:
        parametrization = rco_loss.parametrization

        def psi(self, theta):
            return rco_loss.psi(theta)

        def __call__(self, theta, seed):
            calls["n"] += 1
            if calls["n"] > 10:
                raise KeyboardInterrupt
            return rco_loss(theta, seed)

    out = tmp_path / "t.csv"
    with pytest.raises(KeyboardInterrupt):
        run_trial(Interrupting(), TuningSettings(iterations=50), 0, 1, out_csv=out)
    hist = pd.read_csv(out)
    assert 1 <= len(hist) < 50 and list(hist["iteration"]) == list(range(len(hist)))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--a", "-1"], "a must be"),
        (["--gamma", "0"], "gamma must be"),
        (["--d", "0"], "d must be"),
        (["--lower", "2", "--upper", "1"], "bounds"),
    ],
)
def test_bad_spsa_parameters_exit_nonzero(tmp_path, capsys, args, message):
    code = main(["tune", str(small_config(tmp_path)), "--out", str(tmp_path / "o"), *args])
    assert code != 0
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o" / "history.csv").exists()


def test_tune_command_writes_controller_history_and_figure(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["tune", str(small_config(tmp_path)), "--out", str(out), "--trials", "2",
                 "--workers", "2", "--iterations", "4", "--no-progress"])  # fmt: skip
    assert code == 0
    hist = pd.read_csv(out / "history.csv")
    assert sorted(hist["trial"].unique()) == [0, 1] and hist["iteration"].max() == 4
    ctrl = load_controller(out / "controller.json")
    data = json.loads((out / "controller.json").read_text())
    assert data["kind"] == "lqr" and set(data) == {
        "kind",
        "sample_time",
        "A",
        "B",
        "C",
        "D",
        "design",
    }
    psi = hist[hist["iteration"] == 4][["q1", "q2", "q3", "q4", "r"]].mean().to_numpy()
    ref = design_controller("lqr", {"Q": list(psi[:4]), "R": float(psi[4])}, 5e-5)
    np.testing.assert_allclose(ctrl.A, ref.A, rtol=1e-12)
    assert (out / "tuning.png").stat().st_size > 10_000
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 2 and summary["J0_mean"] > 0


def test_bench_prints_ratios(tmp_path, capsys):
    code = main(["tune", str(small_config(tmp_path, duration=0.05)), "--bench",
                 "--iterations", "3", "--bench-iterations", "1"])  # fmt: skip
    assert code == 0
    text = capsys.readouterr().out
    assert "fast path" in text and "Python master loop" in text and "x" in text


def test_noise_modes_of_a_trial(rco_loss):
    for noise in ("independent", "common", "fixed"):
        hist = run_trial(rco_loss, TuningSettings(iterations=3, noise=noise), 0, 1)
        assert np.all(np.isfinite(hist["J_plus"].iloc[:3]))
    fixed = run_trial(rco_loss, TuningSettings(iterations=0, noise="fixed"), 0, 1)
    again = run_trial(rco_loss, TuningSettings(iterations=0, noise="fixed"), 0, 1)
    assert fixed["J"].iloc[0] == again["J"].iloc[0]
