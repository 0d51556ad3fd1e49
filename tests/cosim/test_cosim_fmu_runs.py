"""The master on the library FMUs: coupling vs the monolithic rig, CS and ME, fast path."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from cosim_helpers import damping_controller, max_rel_error, replay

from vco_cosim import ckernel
from vco_cosim.cosim import fastpath
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import build_rig
from vco_cosim.cosim.runner import design_from_config

H = 5e-5
SINE = {"kind": "sine", "frequency": 140.0, "amplitude": 1.0}


def config(main: dict, duration: float = 0.2, **sections) -> RigConfig:
    d = {
        "simulation": {"step": H, "duration": duration, **sections.pop("simulation", {})},
        "disturbance": sections.pop("disturbance", SINE),
        **main,
        **sections,
    }
    return RigConfig.from_dict(d, source="test.toml")


def acceleration(cfg: RigConfig, controller=None, **kw) -> np.ndarray:
    with build_rig(cfg) as rig:
        return simulate(rig, controller, **kw).data["acceleration"].to_numpy()


PAIRS = [("rco", "rig_sdof"), ("structure5", "rig_chain2dof")]


@pytest.mark.parametrize("interface", ["cs", "me"])
@pytest.mark.parametrize("controlled", [False, True])
@pytest.mark.parametrize(("structure", "rig"), PAIRS)
def test_coupled_matches_monolithic_rig(fmus, structure, rig, controlled, interface) -> None:
    duration = 0.2 if interface == "cs" else 0.1
    ctrl = (lambda: damping_controller(H)) if controlled else (lambda: None)
    mono = acceleration(config({"rig": {"preset": rig}}, duration), ctrl())
    cfg = config({"structure": {"preset": structure, "interface": interface}}, duration)
    err = max_rel_error(acceleration(cfg, ctrl()), mono)
    assert err <= 1e-3, err


def test_held_disturbance_and_zoh_coupling_are_worse(fmus) -> None:
    mono = acceleration(config({"rig": {"preset": "rig_sdof"}}))
    errs = {}
    for name, dist, coupling in (
        ("best", SINE, "predictor"),
        ("hold", {**SINE, "interpolation": "hold"}, "predictor"),
        ("zoh", SINE, "zoh"),
    ):
        cfg = config(
            {"structure": {"preset": "rco"}}, disturbance=dist, simulation={"coupling": coupling}
        )
        errs[name] = max_rel_error(acceleration(cfg), mono)
    assert errs["best"] < 1e-4 < errs["zoh"] < errs["hold"]


def lqr_config(main: dict | None = None, duration: float = 0.2, **kw) -> RigConfig:
    return config(
        main or {"structure": {"preset": "rco"}},
        duration,
        disturbance={"kind": "white-noise"},
        sensor={"noise_std": 0.02},
        controller={"kind": "lqr", "Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4},
        **kw,
    )


def test_fast_and_python_paths_agree(fmus) -> None:
    if fastpath.load_library() is None:
        pytest.skip("no C compiler")
    cfg = lqr_config()
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        fast = simulate(rig, ctrl, fast_path=True)
        slow = simulate(rig, ctrl, fast_path=False)
    assert fast.fast_path and not slow.fast_path
    for column in fast.data.columns:
        a, b = fast.data[column].to_numpy(), slow.data[column].to_numpy()
        scale = max(np.max(np.abs(b)), 1e-300)
        assert np.max(np.abs(a - b)) <= 1e-12 * scale, column


@pytest.mark.parametrize("fast", [True, False])
def test_controller_replays_recorded_control(fmus, fast) -> None:
    cfg = lqr_config()
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        res = simulate(rig, ctrl, fast_path=fast)
    df = res.data
    u = replay(ctrl, df["acceleration"].to_numpy())
    assert max_rel_error(u, df["control"].to_numpy()) < 1e-9
    assert not np.array_equal(df["acceleration"], df["acceleration_true"])  # noise is on


def test_rig_fmu_runs_with_the_controller(fmus) -> None:
    cfg = lqr_config({"rig": {"preset": "rig_sdof"}})
    with build_rig(cfg) as rig:
        res = simulate(rig, design_from_config(cfg, rig))
        assert rig.monolithic
    assert res.stable and res.steps == 4000


def test_actuator_error_reaches_the_simulated_actuator_only(fmus) -> None:
    cfg = lqr_config(
        actuator={"preset": "proof-mass", "stiffness_error": 0.2, "damping_error": -0.1}
    )
    with build_rig(cfg) as rig:
        assert rig.actuator_nominal == {"m0": 0.2031, "k0": 3518.0, "c0": 1.186}
        assert rig.actuator_parameters["k0"] == pytest.approx(3518.0 * 1.2)
        assert rig.actuator_parameters["c0"] == pytest.approx(1.186 * 0.9)
    rig_cfg = lqr_config(
        {"rig": {"preset": "rig_sdof"}}, actuator={"preset": "proof-mass", "stiffness_error": 0.2}
    )
    with build_rig(rig_cfg) as rig:
        assert rig.structure_parameters["act.k0"] == pytest.approx(3518.0 * 1.2)


def test_diverging_loop_stops_within_10ms_and_keeps_record(fmus) -> None:
    cfg = lqr_config(duration=1.0, simulation={"divergence_bound": 1e4})
    cfg.controller["gain_scale"] = 1000.0
    with build_rig(cfg) as rig:
        res = simulate(rig, design_from_config(cfg, rig))
    df = res.data
    assert not res.stable and res.summary()["stable"] is False
    crossed = np.flatnonzero(np.abs(df["acceleration_true"].to_numpy()) > 1e4)
    assert crossed.size >= 1
    assert df["time"].iloc[-1] - df["time"].iloc[crossed[0]] <= 0.01
    assert len(df) < 20000 and "unstable" in res.message


def test_without_gcc_the_python_loop_runs_with_a_warning(fmus, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("VCO_COSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(ckernel.shutil, "which", lambda name: None)
    fastpath.load_library.cache_clear()
    try:
        cfg = lqr_config(duration=0.01)
        with build_rig(cfg) as rig, pytest.warns(RuntimeWarning, match="no C compiler"):
            res = simulate(rig, design_from_config(cfg, rig))
        assert res.stable and not res.fast_path
    finally:
        fastpath.load_library.cache_clear()


def test_compiled_loop_is_cached_by_source_hash(fmus, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("VCO_COSIM_CACHE", str(tmp_path / "cache"))
    fastpath.load_library.cache_clear()
    try:
        if fastpath.load_library() is None:
            pytest.skip("no C compiler")
        built = list((tmp_path / "cache").glob("fastloop-*.so"))
        assert len(built) == 1
    finally:
        fastpath.load_library.cache_clear()


@pytest.mark.parametrize("fast", [True, False])
def test_a_nan_command_stops_either_loop_alike(fmus, fast) -> None:
    """The compiled loop checks u as the Python loop does (and F, after the actuator)."""
    from cosim_helpers import LinearController

    if fast and fastpath.load_library() is None:
        pytest.skip("no C compiler")
    ctrl = LinearController([[0.5]], [[1.0]], [[1.0]], [[np.nan]], H)
    cfg = config({"structure": {"preset": "rco"}}, duration=0.05)
    with build_rig(cfg) as rig:
        res = simulate(rig, ctrl, fast_path=fast)
    assert res.fast_path is fast and not res.stable and len(res.data) == 1
    assert "control (coil command) turned NaN/inf at t = 0 s" in res.message
    assert np.isnan(res.data["control"].iloc[0]) and np.isnan(res.data["force"].iloc[0])


def test_a_chunked_fast_run_is_the_python_run(fmus) -> None:
    """Longer than one chunk (4000 steps), white noise + sensor noise generated per chunk:
    both loops write the same record."""
    if fastpath.load_library() is None:
        pytest.skip("no C compiler")
    cfg = lqr_config(duration=0.45)
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        fast, slow = simulate(rig, ctrl, fast_path=True), simulate(rig, ctrl, fast_path=False)
    assert fast.fast_path and not slow.fast_path and len(fast.data) == 9000
    for column in fast.data.columns:
        a, b = fast.data[column].to_numpy(), slow.data[column].to_numpy()
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)), column


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["none", "lqr"])
def test_stable_runs_are_never_called_growing(fmus, kind) -> None:
    """The RCO under white noise, open loop (0.4 % damping: the most fluctuating L) and
    LQR, 30 seeds of 5 s: every run is stable, and the growth rule asked at the end of
    every shorter run (3 to 100 intervals) never fires."""
    from vco_cosim.cosim.record import sustained_growth

    cfg = config(
        {"structure": {"preset": "rco"}},
        duration=5.0,
        disturbance={"kind": "white-noise"},
        controller={"kind": kind},
    )
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        for seed in range(30):
            res = simulate(rig, ctrl, seed=seed)
            assert res.stable, (seed, res.message)
            levels = res.stats.energies("acceleration")
            drive = res.stats.energies("disturbance")
            assert levels.size == 100
            for end in range(3, levels.size + 1):
                assert sustained_growth(levels[:end], drive[:end]) is None, (seed, end)


def test_without_gcc_the_record_is_the_python_loops_to_the_bit(fmus, tmp_path, monkeypatch) -> None:
    """No compiler: the run falls back to the generic (Python) loop itself, not to another
    path, so its record is that loop's; the compiled loop's to its rounding (as above)."""
    cfg = lqr_config(duration=0.05)
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        slow = simulate(rig, ctrl, fast_path=False)
        fast = simulate(rig, ctrl) if fastpath.load_library() is not None else slow
    monkeypatch.setenv("VCO_COSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(ckernel.shutil, "which", lambda name: None)
    fastpath.load_library.cache_clear()
    try:
        with build_rig(cfg) as rig, pytest.warns(RuntimeWarning, match="no C compiler"):
            res = simulate(rig, design_from_config(cfg, rig))
    finally:
        fastpath.load_library.cache_clear()
    assert not res.fast_path
    pd.testing.assert_frame_equal(res.data, slow.data, check_exact=True)
    for column in fast.data.columns:
        a, b = fast.data[column].to_numpy(), res.data[column].to_numpy()
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)), column
