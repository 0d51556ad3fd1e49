"""The master loop on exact Python fakes: step order, coupling, divergence, errors."""

from __future__ import annotations

import numpy as np
import pytest
from cosim_fakes import FakeActuator, FakeRig, FakeSDOF
from cosim_helpers import LinearController, damping_controller, max_rel_error, replay
from scipy.linalg import expm

from vco_cosim.cosim.master import performance_index, simulate
from vco_cosim.cosim.record import CsvSink, ParquetSink
from vco_cosim.cosim.rig import Rig
from vco_cosim.cosim.signals import DisturbanceSpec
from vco_cosim.errors import ConfigError, SimulationError

H = 5e-5
SINE = DisturbanceSpec(kind="sine", amplitude=1.0, frequency=140.0)
M, K, C, M0, K0, C0 = 1.2, 1e6, 10.95, 0.2031, 3518.0, 1.186


def coupled(**kw) -> Rig:
    return Rig.from_slaves(FakeSDOF(), FakeActuator(), step=H, duration=0.05, **kw)


def monolithic(**kw) -> Rig:
    return Rig.from_slaves(FakeRig(), step=H, duration=0.05, **kw)


def _phi(A: np.ndarray, B: np.ndarray, h: float) -> np.ndarray:
    """Exact map of x' = A x + B (w + s t) over h, acting on [x, w, s]."""
    n, m = B.shape
    M_ = np.zeros((n + 2 * m, n + 2 * m))
    M_[:n, :n], M_[:n, n : n + m], M_[n : n + m, n + m :] = A, B, np.eye(m)
    return expm(M_ * h)


def reference_loop(
    ctrl, d: np.ndarray, n: int, interpolate: bool, predictor: bool
) -> dict[str, np.ndarray]:
    """The sampled-data loop written out: a_k sees u_{k-1}; u_k is held over step k.

    "zoh": F_k and the host motion are held. "predictor": the actuator gets the host
    slopes (v_k, a_k), steps first, and its end force gives the structure F's slope.
    At t_0 the structure's inputs are still at their start value 0.
    """
    phs = _phi(np.array([[0, 1], [-K / M, -C / M]]), np.array([[0, 0], [1 / M, 1 / M]]), H)
    pha = _phi(
        np.array([[0, 1], [-K0 / M0, -C0 / M0]]),
        np.array([[0, 0, 0], [1 / M0, K0 / M0, C0 / M0]]),
        H,
    )
    zs, za, f_in, d_in = np.zeros(2), np.zeros(2), 0.0, 0.0
    out = {key: np.zeros(n) for key in ("a", "u", "F", "x")}
    ctrl.reset()
    for j in range(n):
        a = (-K * zs[0] - C * zs[1] + f_in + d_in) / M
        u = ctrl.step(a)
        force = K0 * (za[0] - zs[0]) + C0 * (za[1] - zs[1]) - u
        out["a"][j], out["u"][j], out["F"][j], out["x"][j] = a, u, force, zs[0]
        host_slopes = (zs[1], a) if predictor else (0.0, 0.0)
        za = (pha @ np.r_[za, u, zs[0], zs[1], 0.0, *host_slopes])[:2]
        f_slope = 0.0
        if predictor:
            x_end, v_end = zs[0] + H * zs[1], zs[1] + H * a
            f_slope = (K0 * (za[0] - x_end) + C0 * (za[1] - v_end) - u - force) / H
        d_slope = (d[j + 1] - d[j]) / H if interpolate else 0.0
        zs = (phs @ np.r_[zs, force, d[j], f_slope, d_slope])[:2]
        f_in, d_in = force + f_slope * H, d[j] + d_slope * H
    return out


@pytest.mark.parametrize("coupling", ["predictor", "zoh"])
@pytest.mark.parametrize("interpolate", [True, False])
def test_step_order_is_the_sampled_data_loop(interpolate: bool, coupling: str) -> None:
    spec = (
        SINE if interpolate else DisturbanceSpec(kind="sine", frequency=140.0, interpolation="hold")
    )
    res = simulate(coupled(disturbance=spec, coupling=coupling), damping_controller(H))
    n = res.steps
    t = np.arange(n + 1) * H
    ref = reference_loop(
        damping_controller(H),
        np.sin(2 * np.pi * 140.0 * t),
        n,
        interpolate,
        coupling == "predictor",
    )
    df = res.data
    assert res.stable and n == 1000 and len(df) == n
    for column, key in (
        ("acceleration", "a"),
        ("control", "u"),
        ("force", "F"),
        ("displacement", "x"),
    ):
        assert max_rel_error(df[column].to_numpy(), ref[key]) < 1e-10, column


@pytest.mark.parametrize("make_ctrl", [None, damping_controller])
def test_coupled_matches_monolithic_under_140hz_sine(make_ctrl) -> None:
    runs = []
    for rig in (coupled(disturbance=SINE), monolithic(disturbance=SINE)):
        runs.append(simulate(rig, make_ctrl(H) if make_ctrl else None, duration=0.2))
    a_cpl, a_mono = (r.data["acceleration"].to_numpy() for r in runs)
    err = max_rel_error(a_cpl, a_mono)
    assert err <= 1e-3, err
    assert err > 0  # the explicit coupling is not exact: the test would notice a mix-up


def test_holding_disturbance_or_force_costs_accuracy() -> None:
    hold = DisturbanceSpec(kind="sine", frequency=140.0, interpolation="hold")
    mono = simulate(monolithic(disturbance=SINE), None, duration=0.2).data["acceleration"]
    errs = {}
    for name, spec, coupling in (
        ("best", SINE, "predictor"),
        ("hold_d", hold, "predictor"),
        ("zoh", SINE, "zoh"),
    ):
        rig = coupled(disturbance=spec, coupling=coupling)
        a = simulate(rig, None, duration=0.2).data["acceleration"]
        errs[name] = max_rel_error(a.to_numpy(), mono.to_numpy())
    assert errs["best"] < 1e-4
    assert errs["zoh"] > 10 * errs["best"]
    assert errs["hold_d"] > 1e-2


def test_recorded_control_replays_from_recorded_acceleration() -> None:
    ctrl = damping_controller(H)
    res = simulate(coupled(disturbance=DisturbanceSpec(kind="white-noise")), ctrl, noise_std=0.05)
    u = replay(ctrl, res.data["acceleration"].to_numpy())
    assert max_rel_error(u, res.data["control"].to_numpy()) < 1e-9


def test_seed_reproduces_and_changes_the_run() -> None:
    spec = DisturbanceSpec(kind="white-noise", variance=2.0)
    runs = [simulate(coupled(disturbance=spec), None, seed=s, noise_std=0.1) for s in (3, 3, 4)]
    a = [r.data["acceleration"].to_numpy() for r in runs]
    assert np.array_equal(a[0], a[1])
    assert not np.allclose(a[0], a[2])
    d = runs[0].data["disturbance"].to_numpy()
    assert abs(np.var(d) - 2.0) < 0.4


def test_sensor_noise_only_on_the_measurement() -> None:
    res = simulate(coupled(disturbance=SINE), None, noise_std=0.5, duration=0.5)
    diff = (res.data["acceleration"] - res.data["acceleration_true"]).to_numpy()
    assert abs(np.std(diff) - 0.5) < 0.05
    quiet = simulate(coupled(disturbance=SINE), None, noise_std=0.0, duration=0.5)
    # open loop: the noise does not reach the structure
    np.testing.assert_array_equal(res.data["displacement"], quiet.data["displacement"])


def test_diverging_loop_stops_at_the_bound_and_keeps_the_record() -> None:
    ctrl = LinearController([[0.0]], [[0.0]], [[0.0]], [[-5e4]], H)  # destabilising gain
    rig = coupled(disturbance=DisturbanceSpec(kind="white-noise"), divergence_bound=1e3)
    res = simulate(rig, ctrl, duration=1.0)
    a = res.data["acceleration_true"].to_numpy()
    assert not res.stable and "unstable" in res.message
    first = int(np.flatnonzero(np.abs(a) > 1e3)[0])
    assert first == len(a) - 1 and res.steps == first
    assert res.data["time"].iloc[-1] - first * H <= 0.01
    assert np.all(np.isfinite(res.data["control"].to_numpy()[:-1]))
    assert res.summary()["stable"] is False


def test_nan_response_stops_the_run() -> None:
    rig = coupled(disturbance=SINE)
    rig.structure_parameters = {"m": np.nan}
    res = simulate(rig, None)
    assert not res.stable and len(res.data) == 1


def test_slave_failure_is_a_simulation_error() -> None:
    rig = coupled(disturbance=SINE)
    rig.structure.fail_at = 0.01
    with pytest.raises(SimulationError, match="fmi2DoStep"):
        simulate(rig, None)


def test_rig_restarts_for_a_second_run() -> None:
    rig = coupled(disturbance=SINE)
    first = simulate(rig, damping_controller(H))
    second = simulate(rig, damping_controller(H))
    np.testing.assert_array_equal(first.data["acceleration"], second.data["acceleration"])


def test_index_l_per_1000_samples() -> None:
    y = np.arange(2500, dtype=float)
    L = performance_index(y, 20000.0)
    assert len(L) == 2
    assert L[0] == pytest.approx(np.sum(y[:1000] ** 2) / 20000.0)
    assert L[1] == pytest.approx(np.sum(y[1000:2000] ** 2) / 20000.0)


# --- divergence of any signal, growth, and the record handed to a sink ---------------------

WHITE = DisturbanceSpec(kind="white-noise")


class NanCommand:
    """A controller whose command turns NaN at its 11th step (t = 0.5 ms)."""

    sample_time = H

    def reset(self) -> None:
        self.k = 0

    def step(self, y: float) -> float:
        self.k += 1
        return float("nan") if self.k == 11 else 0.0


def test_a_nan_command_stops_the_run_and_is_named() -> None:
    res = simulate(coupled(disturbance=WHITE), NanCommand())
    assert not res.stable and len(res.data) == 11 and res.steps == 10
    assert "control (coil command) turned NaN/inf at t = 0.0005 s" in res.message
    assert np.isnan(res.data["control"].iloc[-1]) and np.isfinite(res.data["control"].iloc[-2])


def test_a_nan_actuator_force_stops_the_run_and_is_named() -> None:
    rig = coupled(disturbance=WHITE)
    rig.actuator_parameters = {"k0": np.nan}
    res = simulate(rig, None)
    assert not res.stable and len(res.data) == 1
    assert "actuator force turned NaN/inf at t = 0 s" in res.message


def test_sustained_growth_below_the_bound_is_unstable_and_keeps_the_whole_record() -> None:
    """Negative damping: L grows ~36x per 1000 samples, far from the bound of 1e250."""
    rig = coupled(disturbance=WHITE, divergence_bound=1e250)
    res = simulate(rig, damping_controller(H, gain=-1.0), duration=0.4)
    assert not res.stable and len(res.data) == 8000 and res.steps == 8000
    assert "sustained growth of L (3.57)" in res.message and "completed" in res.message
    assert res.summary()["stable"] is False
    assert simulate(coupled(disturbance=WHITE), damping_controller(H), duration=0.4).stable


def test_an_fmu_error_after_growth_is_a_divergence_with_its_record() -> None:
    rig = coupled(disturbance=WHITE, divergence_bound=1e250)
    rig.structure.fail_at = 0.26
    res = simulate(rig, damping_controller(H, gain=-1.0), duration=0.4)
    assert not res.stable and res.steps == len(res.data) - 1
    assert abs(res.steps * H - 0.26) <= H
    assert "fmi2DoStep" in res.message and "grew" in res.message and "at t = 0.26" in res.message


def test_streamed_record_is_the_in_memory_record(tmp_path) -> None:
    rig = coupled(disturbance=WHITE)
    kept = simulate(rig, damping_controller(H), duration=0.3, noise_std=0.1)
    sink = CsvSink(tmp_path / "t.csv")
    streamed = simulate(rig, damping_controller(H), duration=0.3, noise_std=0.1, sink=sink)
    assert streamed.data is None and sink.closed
    assert (tmp_path / "t.csv").read_text() == kept.data.to_csv(index=False)
    s_kept, s_streamed = kept.summary(), streamed.summary()
    for key in ("rms_acceleration", "rms_control", "L", "stable", "steps", "message"):
        assert s_streamed[key] == s_kept[key], key


@pytest.mark.parametrize("to_file", [False, True])
def test_growing_chunks_give_the_record_and_figures_of_fixed_ones(
    tmp_path, monkeypatch, to_file: bool
) -> None:
    """Chunks that double (4000, 8000, ...) against chunks of 4000: the same record and
    summary, bit for bit, in memory or streamed to a file."""
    from vco_cosim.cosim import master

    results = {}
    for grow in (0.0, float("inf")):
        monkeypatch.setattr(master, "GROW_BELOW_S", grow)
        sink = CsvSink(tmp_path / f"{grow}.csv") if to_file else None
        rig = coupled(disturbance=WHITE)
        r = simulate(rig, damping_controller(H), duration=1.1, noise_std=0.1, sink=sink)
        text = (tmp_path / f"{grow}.csv").read_text() if to_file else r.data.to_csv()
        timing = ("wall_time_s", "real_time_factor", "record_write_s")
        summary = {k: repr(v) for k, v in r.summary().items() if k not in timing}
        results[grow] = (text, summary)  # repr: the same bits, and NaN equals NaN
    assert results[0.0] == results[float("inf")]


def test_an_error_in_the_run_aborts_the_sink(tmp_path) -> None:
    rig = coupled(disturbance=SINE)
    rig.structure.fail_at = 0.01
    path = tmp_path / "t.parquet"
    with pytest.raises(SimulationError):
        simulate(rig, None, sink=ParquetSink(path))
    assert not path.exists()


def test_a_bad_argument_aborts_the_sink_too(tmp_path) -> None:
    path = tmp_path / "t.csv"
    with pytest.raises(ConfigError, match="does not divide"):
        simulate(coupled(disturbance=SINE), None, duration=0.05, step=3e-5, sink=CsvSink(path))
    assert not path.exists()


def test_chunks_grow_by_powers_of_two_while_quick() -> None:
    """A chunk under GROW_BELOW_S at least doubles the next, which grows on while it would
    still take less than GROW_BELOW_S at that pace, up to MAX_CHUNK; a slow one stays."""
    from vco_cosim.cosim.master import CHUNK, GROW_BELOW_S, MAX_CHUNK, _next_size

    assert _next_size(CHUNK, GROW_BELOW_S) == CHUNK
    assert _next_size(CHUNK, 0.6 * GROW_BELOW_S) == 2 * CHUNK
    assert _next_size(CHUNK, 0.2 * GROW_BELOW_S) == 4 * CHUNK  # 8 x 0.2 would pass it
    assert _next_size(CHUNK, 0.0) == MAX_CHUNK
    assert _next_size(MAX_CHUNK, 0.0) == MAX_CHUNK
