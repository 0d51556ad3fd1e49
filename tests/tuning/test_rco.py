"""Offline RCO tuning (Fig. 4.2): design, loss (4.18), trials, and the `tune` command."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vco_cosim.cli import main
from vco_cosim.control.base import load_controller
from vco_cosim.control.design import design_controller
from vco_cosim.control.lqr import lqr_gain
from vco_cosim.errors import ConfigError, DesignError
from vco_cosim.tuning.gains import Parametrization
from vco_cosim.tuning.linear_rig import LinearRig
from vco_cosim.tuning.rco import (
    PSI_NAMES,
    FixedSeed,
    RcoLoss,
    TuningResult,
    TuningSettings,
    designer_from_config,
    history_columns,
    load_tuning_config,
    psi_final,
    run_trial,
    select_trial,
    selection_seeds,
    shared_seed_evaluator,
    tune,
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


def _tune_command(tmp_path: Path, *extra: str) -> Path:
    out = tmp_path / ("out" + "_".join(extra))
    code = main(["tune", str(small_config(tmp_path)), "--out", str(out), "--trials", "2",
                 "--workers", "2", "--iterations", "4", "--no-progress", *extra])  # fmt: skip
    assert code == 0
    return out


def _lqr(psi: np.ndarray):
    return design_controller("lqr", {"Q": list(psi[:4]), "R": float(psi[4])}, 5e-5)


def test_tune_command_writes_controller_history_and_figure(tmp_path, capsys):
    out = _tune_command(tmp_path)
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
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 2 and summary["J0_mean"] > 0
    # the default --select best: the trial of the lowest exact E[J] at C_stop
    scores = {int(t): v for t, v in summary["score_trials"].items()}
    assert summary["select"] == "best" and summary["selection_method"] == "exact"
    assert summary["selected_trial"] == summary["best_trial"] == min(scores, key=scores.get)
    assert summary["score_mean_psi"] == pytest.approx(summary["J_final_expected"], rel=1e-12)
    last = hist[(hist["iteration"] == 4) & (hist["trial"] == summary["best_trial"])]
    psi = last[list(PSI_NAMES)].to_numpy()[0]
    np.testing.assert_allclose(ctrl.A, _lqr(psi).A, rtol=1e-12)
    np.testing.assert_allclose(list(summary["psi_tuned"].values()), psi, rtol=1e-12)
    assert len(summary["psi_final_mean"]) == 5
    text = capsys.readouterr().out
    assert f"best trial {summary['best_trial']}" in text and "mean-weights controller" in text
    assert (out / "tuning.png").stat().st_size > 10_000


def test_tune_command_select_mean_is_the_mean_psi_controller(tmp_path):
    out = _tune_command(tmp_path, "--select", "mean")
    hist = pd.read_csv(out / "history.csv")
    psi = hist[hist["iteration"] == 4][list(PSI_NAMES)].mean().to_numpy()
    ctrl = load_controller(out / "controller.json")
    np.testing.assert_allclose(ctrl.A, _lqr(psi).A, rtol=1e-12)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["select"] == "mean" and summary["selected_trial"] is None
    np.testing.assert_allclose(list(summary["psi_tuned"].values()), psi, rtol=1e-12)
    assert summary["best_trial"] in (0, 1)


def test_tune_command_rejects_a_bad_selection(tmp_path, capsys):
    code = main(["tune", str(small_config(tmp_path)), "--out", str(tmp_path / "o"),
                 "--select-seeds", "0"])  # fmt: skip
    assert code != 0 and "seeds" in capsys.readouterr().err


# --------------------------------------------------------------------------- selection


def _history(finals: dict[int, list[float]]) -> pd.DataFrame:
    """Two iterations per trial: θ = 1 at k = 0, the given θ at k = 1 (ψ = θ, "abs")."""
    rows = []
    for trial, theta in finals.items():
        for k, th in enumerate((np.ones(5), np.asarray(theta, dtype=float))):
            rows.append([trial, k, *th, *np.abs(th), 1.0, 1.0, 1.0, False])
    return pd.DataFrame(rows, columns=history_columns())


class QuadraticLoss:
    """E[J](θ) = |θ - target|² exactly; the measured J adds a seed-dependent offset."""

    parametrization = Parametrization(np.ones(5))
    target = np.array([2.0, 3.0, 1.0, 1.0, 0.5])

    def expected(self, theta):
        return float(np.sum((np.asarray(theta) - self.target) ** 2))

    def __call__(self, theta, seed):
        return self.expected(theta) + (seed % 1000) / 1000.0

    def psi(self, theta):
        return self.parametrization.to_psi(theta)


class ResampledLoss(QuadraticLoss):
    """As QuadraticLoss without ``expected`` (like the "fmu" loss); records its seeds."""

    def __init__(self) -> None:
        self.calls: list[tuple[tuple[float, ...], int]] = []

    expected = None  # type: ignore[assignment]

    def __call__(self, theta, seed):
        self.calls.append((tuple(np.asarray(theta, dtype=float)), seed))
        return float(np.sum((np.asarray(theta) - self.target) ** 2)) + seed % 7


FINALS = {0: [1.0, 1.0, 1.0, 1.0, 1.0], 1: [2.0, 3.0, 1.1, 1.0, 0.5], 2: [2.5, 2.0, 1.0, 1.0, 1.0]}


def test_selection_picks_the_trial_of_lowest_expected_loss():
    loss, hist = QuadraticLoss(), _history(FINALS)
    sel = select_trial(loss, hist)
    assert sel.method == "exact" and sel.seeds == ()
    assert sel.best_trial == sel.trial == 1
    assert sel.scores == pytest.approx({0: 5.25, 1: 0.01, 2: 1.5})
    mean = np.mean(list(FINALS.values()), axis=0)
    assert sel.mean_score == pytest.approx(loss.expected(mean))
    assert sel.score == pytest.approx(0.01)
    mean_sel = select_trial(loss, hist, "mean")
    assert mean_sel.trial is None and mean_sel.best_trial == 1
    assert mean_sel.score == pytest.approx(loss.expected(mean))


def test_selection_without_expected_resamples_on_common_seeds():
    loss, hist = ResampledLoss(), _history(FINALS)
    sel = select_trial(loss, hist, n_seeds=8, seed=3)
    assert sel.method == "resampled" and sel.seeds == selection_seeds(3, 8)
    assert len(set(sel.seeds)) == 8
    by_theta: dict[tuple, list[int]] = {}
    for theta, seed in loss.calls:
        by_theta.setdefault(theta, []).append(seed)
    assert len(by_theta) == 4  # three trials and the mean ψ
    assert all(seeds == list(sel.seeds) for seeds in by_theta.values())  # common records
    offset = np.mean([s % 7 for s in sel.seeds])
    assert sel.scores[1] == pytest.approx(0.01 + offset)
    assert sel.best_trial == 1


def test_selection_errors():
    with pytest.raises(ConfigError, match="select"):
        select_trial(QuadraticLoss(), _history(FINALS), "median")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="seeds"):
        select_trial(ResampledLoss(), _history(FINALS), n_seeds=0)


def test_tuning_result_psi_tuned_and_psi_final():
    hist = _history(FINALS)
    mean = psi_final(hist)
    best = TuningResult(hist, mean, TuningSettings(), 3, 0.0, selection=select_trial(
        QuadraticLoss(), hist))  # fmt: skip
    np.testing.assert_array_equal(best.psi_final, mean)  # the mean, as Table 4.3
    np.testing.assert_array_equal(best.psi_tuned, FINALS[1])
    avg = TuningResult(hist, mean, TuningSettings(), 3, 0.0,
                       selection=select_trial(QuadraticLoss(), hist, "mean"))  # fmt: skip
    np.testing.assert_array_equal(avg.psi_tuned, mean)


def test_tune_resamples_for_a_loss_without_exact_expectation(rco_loss):
    """The "fmu" path: a loss with no exact E[J] is re-evaluated on N common seeds."""

    short = replace(rco_loss, duration=0.05)

    class NoExact:  # no ``expected``, like RcoLoss in mode "fmu"
        parametrization = short.parametrization
        psi = staticmethod(short.psi)

        def __call__(self, theta, seed):
            return short(theta, seed)

    settings = TuningSettings(iterations=2, duration=0.05)
    res = tune(NoExact(), settings, trials=2, seed=4, select_seeds=3)
    sel = res.selection
    assert sel.method == "resampled" and sel.seeds == selection_seeds(4, 3)
    thetas = res.history.groupby("trial").tail(1)
    for trial, row in zip(thetas["trial"], thetas.filter(like="theta_").to_numpy(), strict=True):
        assert sel.scores[trial] == pytest.approx(np.mean([short(row, s) for s in sel.seeds]))
    assert sel.best_trial == min(sel.scores, key=sel.scores.get)
    np.testing.assert_array_equal(
        res.psi_tuned, thetas[thetas["trial"] == sel.best_trial][list(PSI_NAMES)].to_numpy()[0]
    )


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


def test_measuring_j_less_often_leaves_the_iterates_and_the_ends(rco_loss):
    """J(θ_k) runs on its own seed: every 4th instead of every iteration changes neither θ_k
    nor J at k = 0 and C_stop (what Table 4.3 reports), only the NaN between."""
    loss = replace(rco_loss, duration=0.05)
    every = run_trial(loss, TuningSettings(iterations=6, duration=0.05), 0, 1)
    sparse = run_trial(loss, TuningSettings(iterations=6, duration=0.05, eval_every=4), 0, 1)
    theta = [f"theta_{i + 1}" for i in range(5)]
    pd.testing.assert_frame_equal(every[theta], sparse[theta])
    assert sparse["J"].isna().tolist() == [False, True, True, True, False, True, False]
    np.testing.assert_array_equal(sparse["J"].iloc[[0, 4, 6]], every["J"].iloc[[0, 4, 6]])


def test_a_pair_on_one_seed_is_the_losses_one_at_a_time(rco_loss):
    """RcoLoss.many (the SPSA pair in one kernel call) gives what single calls give, also
    when one point has no design (R = 0: inf) and in the "fixed" noise mode."""
    loss = replace(rco_loss, duration=0.05)
    points = [np.ones(5), np.array([1.2, 0.9, 1.1, 1.0, 0.8]), np.array([1, 1, 1, 1, 0.0])]
    for pair in (points[:2], points[1:], points[::-1][:2]):
        assert loss.many(pair, 7) == [loss(p, 7) for p in pair]
    assert math.isinf(loss.many(points[1:], 7)[1])
    fixed = FixedSeed(loss, 5)
    assert fixed.many(points[:2], 1) == [loss(p, 5) for p in points[:2]]
    assert shared_seed_evaluator(loss, points[:2], (3, 3)) == [loss(p, 3) for p in points[:2]]
    assert shared_seed_evaluator(loss, points[:2], (3, 4)) == [loss(points[0], 3),
                                                               loss(points[1], 4)]  # fmt: skip


#: K from the Schur solution unrefined vs refined: both pass the backward-error test
#: (eta < 1e-12, control/riccati.py), so each is exact for data within 1e-12 relative; a
#: normwise condition number of the LQR problem up to 1e6 keeps the matrices within this
#: of each other, relative to each matrix's largest entry (measured: ~5e-11)
LEAN_RTOL = 1e-6


@pytest.mark.parametrize("psi", [np.ones(5), np.array([3.0, 4.0, 13.8, 4.1, 2e-3])])
def test_the_lean_loop_is_the_controller_up_to_rounding(rco_loss, psi):
    lean = replace(rco_loss.designer, lean=True)
    fast, ref = lean.loop(psi), rco_loss.designer.controller(psi)
    for name in "ABCD":
        a, b = getattr(fast, name), getattr(ref, name)
        assert np.max(np.abs(a - b)) <= LEAN_RTOL * np.max(np.abs(b)), name
    loss = replace(rco_loss, designer=lean, duration=0.05)
    assert loss(psi, 3) == pytest.approx(replace(rco_loss, duration=0.05)(psi, 3), rel=LEAN_RTOL)


def test_the_lean_gain_is_refined_when_not_accepted_as_it_is(rco_loss, monkeypatch):
    """A Schur solution off by 1e-8 fails the backward-error test unrefined: the lean gain
    is then the refined one (the same test, the same guarantee)."""
    from vco_cosim.control import riccati

    real = riccati.hamiltonian_schur_solution
    monkeypatch.setattr(riccati, "hamiltonian_schur_solution", lambda c: real(c) * (1 + 1e-8))
    with pytest.raises(DesignError, match="backward error"):
        lqr_gain(rco_loss.designer._plant, np.ones(4), 1.0, max_refine=0)
    real_siso = riccati._siso_schur  # the lean one-input path's Schur solution
    monkeypatch.setattr(riccati, "_siso_schur",
                        lambda *a: (real_siso(*a)[0] * (1 + 1e-8), real_siso(*a)[1]))  # fmt: skip
    plant = rco_loss.designer._plant
    with pytest.raises(DesignError, match="backward error"):
        riccati.siso_gain_unrefined(plant.A, plant.B2, np.ones(4), 1.0, "LQR (4.17)")
    psi = np.array([1.2, 0.9, 1.1, 1.0, 0.7])
    np.testing.assert_array_equal(rco_loss.designer.gain(psi, refine=False),
                                  rco_loss.designer.gain(psi))  # fmt: skip


@pytest.mark.parametrize("can_fork", [True, False])
def test_trials_in_forked_or_spawned_workers_are_the_serial_trials(rco_loss, monkeypatch, can_fork):
    """The pool forks where no other thread runs and spawns otherwise: the same histories
    as one process, in trial order."""
    import vco_cosim.forked

    monkeypatch.setattr(vco_cosim.forked, "can_fork", lambda: can_fork)
    settings = TuningSettings(iterations=6, eval_every=3)
    serial = tune(rco_loss, settings, trials=3, workers=1, seed=5)
    pooled = tune(rco_loss, settings, trials=3, workers=2, seed=5)
    pd.testing.assert_frame_equal(pooled.history, serial.history)


def test_trials_of_an_fmu_loss_are_never_forked(rco_loss, monkeypatch):
    """An FMU (maybe a foreign one with threads of its own) is opened only in a fresh
    process: an "fmu" loss spawns its workers even where forking is possible."""
    import multiprocessing

    import vco_cosim.forked

    asked = []

    class Chosen(Exception):
        pass

    def get_context(method):
        asked.append(method)
        raise Chosen

    monkeypatch.setattr(vco_cosim.forked, "can_fork", lambda: True)
    monkeypatch.setattr(multiprocessing, "get_context", get_context)
    for loss in (rco_loss, replace(rco_loss, mode="fmu")):
        with pytest.raises(Chosen):
            tune(loss, TuningSettings(iterations=2), trials=2, workers=2)
    assert asked == ["fork", "spawn"]


def _without_c(monkeypatch) -> None:
    """As on a machine without a C compiler: no lean C steps, no compiled loss loop."""
    from vco_cosim.tuning import fast_loss, lean_design

    monkeypatch.setattr(lean_design, "_functions", lambda: None)
    for name in ("_kernel", "_loss_kernel", "_split_kernel"):
        monkeypatch.setattr(fast_loss, name, lambda: None)


@pytest.mark.parametrize("psi", [np.ones(5), np.array([3.0, 4.0, 13.8, 4.1, 2e-3])])
def test_without_a_compiler_the_lean_loop_is_the_python_design(rco_loss, psi, monkeypatch):
    """The Python path of LqrDesigner.loop: the unrefined gain's compensator, one-LU
    Tustin map; the C path's loop to the rounding (LEAN_RTOL)."""
    from vco_cosim.control.lqr import lqg_compensator
    from vco_cosim.tuning.rco import _tustin_one_lu

    lean = replace(rco_loss.designer, lean=True)
    fast = lean.loop(psi)
    _without_c(monkeypatch)
    slow = lean.loop(psi)
    ref = _tustin_one_lu(
        lqg_compensator(lean._plant, lean.gain(psi, refine=False), lean._L), lean.sample_time
    )
    assert getattr(slow, "split_part", None) is None
    for name in "ABCD":
        np.testing.assert_array_equal(getattr(slow, name), getattr(ref, name))
        a, b = getattr(fast, name), getattr(slow, name)
        assert np.max(np.abs(a - b)) <= LEAN_RTOL * np.max(np.abs(b)), name


def test_without_a_compiler_a_lean_trial_runs_from_the_same_start(rco_loss, monkeypatch):
    """Chapter 4's tuning (lean design, simulated loss) with every C kernel unavailable:
    the trial runs, its J(θ_0) the compiled one's to the rounding (LEAN_RTOL)."""
    loss = replace(rco_loss, designer=replace(rco_loss.designer, lean=True), duration=0.05)
    settings = TuningSettings(iterations=3, duration=0.05)
    fast = run_trial(loss, settings, 0, 1)
    _without_c(monkeypatch)
    slow = run_trial(loss, settings, 0, 1)
    assert list(slow["iteration"]) == [0, 1, 2, 3]
    assert np.all(np.isfinite(slow[["J", "J_plus", "J_minus"]].to_numpy()[:3]))
    assert slow["J"].iloc[0] == pytest.approx(fast["J"].iloc[0], rel=LEAN_RTOL)
