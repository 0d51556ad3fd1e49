"""FRF estimates against exact sampled-data FRFs; the closed loop against a brute-force loop."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import scipy.signal
from analysis_models import FS, sdof, sdof_accelerance, sdof_with_actuator

from vco_cosim.analysis.frf import (
    close_loop_sampled,
    default_nperseg,
    discrete_frf,
    estimate_from_result,
    frf_db,
    h1_estimate,
    h1_expected,
    sweep_estimate,
    zoh_discretize,
)

TS = 1.0 / FS


def _open_loop_tf() -> tuple[tuple[np.ndarray, ...], np.ndarray, np.ndarray]:
    """Sampled-data open loop w -> a of the SDOF (zeta 0.4 %) and its transfer function."""
    ss = close_loop_sampled(sdof(), None, TS)
    num, den = scipy.signal.ss2tf(*ss)
    return ss, num[0], den


def _peak_db(f: np.ndarray, h: np.ndarray, lo: float = 130.0, hi: float = 160.0) -> float:
    """Peak height with a three-point parabola in dB (independent of analysis.peaks)."""
    sel = np.flatnonzero((f > lo) & (f < hi))
    mag = frf_db(h[sel])
    i = int(np.nanargmax(mag))
    a, b, c = mag[i - 1 : i + 2]
    return float(b - 0.125 * (a - c) ** 2 / (a - 2 * b + c))


def _exact_peak_db(ss: tuple[np.ndarray, ...]) -> float:
    f = np.linspace(140.0, 152.0, 24001)
    return float(frf_db(discrete_frf(*ss, TS, f)).max())


def test_default_segment_is_fine_enough() -> None:
    assert default_nperseg(FS) == 2**17
    assert FS / default_nperseg(FS) < 0.16


def test_short_record_warns_and_shrinks_segment() -> None:
    with pytest.warns(RuntimeWarning, match="shorter than the default"):
        assert default_nperseg(FS, 50_000) == 2**15


def test_expected_h1_bias_of_defaults_at_sharp_peak() -> None:
    """Bias of the default Hann H1 at the 146 Hz, zeta = 0.4 % peak (continuous FRF)."""
    f = np.linspace(144.0, 147.0, 301)
    exact = frf_db(sdof_accelerance(f)).max()
    biased = frf_db(h1_expected(sdof_accelerance, f, FS, default_nperseg(FS))).max()
    coarse = frf_db(h1_expected(sdof_accelerance, f, FS, 2**14)).max()
    assert -0.25 < biased - exact < 0.0  # measured: -0.19 dB
    assert coarse - exact < -4.0  # 1.2 Hz resolution loses more than 4 dB


def test_h1_noise_run_peak_within_half_db() -> None:
    ss, num, den = _open_loop_tf()
    x = np.random.default_rng(7).standard_normal(int(20 * FS))
    y = scipy.signal.lfilter(num, den, x)
    f, h, coh = h1_estimate(x, y, FS)
    assert abs(_peak_db(f, h) - _exact_peak_db(ss)) < 0.5
    band = (f > 50) & (f < 1000)
    exact = discrete_frf(*ss, TS, f[band])
    off_peak = np.abs(f[band] - 146) > 25  # leakage error falls off away from the peak
    assert np.max(np.abs(frf_db(h[band]) - frf_db(exact))[off_peak]) < 0.05
    assert np.min(coh[band][off_peak]) > 0.99


def test_h1_bias_model_predicts_coarse_estimate() -> None:
    """With a 1.2 Hz resolution the measured peak loss matches h1_expected."""
    ss, num, den = _open_loop_tf()
    x = np.random.default_rng(3).standard_normal(int(20 * FS))
    y = scipy.signal.lfilter(num, den, x)
    f, h, _ = h1_estimate(x, y, FS, nperseg=2**14)
    fine = np.linspace(140.0, 152.0, 1201)
    predicted = frf_db(h1_expected(lambda q: discrete_frf(*ss, TS, q), fine, FS, 2**14)).max()
    assert predicted < _exact_peak_db(ss) - 4.0
    assert abs(_peak_db(f, h) - predicted) < 0.5


def test_sweep_estimate_is_exact_for_transient_complete_record() -> None:
    ss, num, den = _open_loop_tf()
    t = np.arange(int(4 * FS)) / FS
    x = scipy.signal.chirp(t, 1.0, 4.0, 1000.0, method="linear")
    x = np.concatenate([x, np.zeros(int(2 * FS))])
    y = scipy.signal.lfilter(num, den, x)
    f, h, coh = sweep_estimate(x, y, FS)
    band = (f > 20) & (f < 950)
    err = np.abs(frf_db(h[band]) - frf_db(discrete_frf(*ss, TS, f[band])))
    assert np.max(err) < 0.01
    assert abs(_peak_db(f, h) - _exact_peak_db(ss)) < 0.05
    assert np.isnan(h[f > 1500]).all()
    assert np.median(coh[band]) > 0.95


def test_estimates_reject_bad_records() -> None:
    with pytest.raises(ValueError, match="differ in length"):
        h1_estimate(np.zeros(10), np.zeros(11), FS)
    with pytest.raises(ValueError, match="NaN"):
        sweep_estimate(np.array([1.0, np.nan, 0, 0]), np.zeros(4), FS)


def test_discrete_frf_of_first_order_lag_and_mimo_shape() -> None:
    a, b, c, d = 0.5, 1.0, 1.0, 0.0
    f = np.array([0.0, FS / 4, FS / 2])
    z = np.exp(2j * np.pi * f * TS)
    assert np.allclose(discrete_frf(a, b, c, d, TS, f), 1.0 / (z - 0.5))
    ad, bd = zoh_discretize(*sdof()[:2], TS)
    h = discrete_frf(ad, bd, sdof()[2], sdof()[3], TS, f)
    assert h.shape == (3, 3, 2)


def test_open_loop_sampled_is_zoh_plant_with_delayed_feedthrough() -> None:
    """u = 0: H(z) = C1 (zI - Phi)^-1 Gamma_w + D1w z^-1; in band |H| ~ continuous |H|."""
    a, b, c, d = sdof()
    f = np.geomspace(10.0, 2000.0, 200)
    h = discrete_frf(*close_loop_sampled((a, b, c, d), None, TS), TS, f)
    phi, gam = zoh_discretize(a, b, TS)
    z = np.exp(2j * np.pi * f * TS)
    formula = discrete_frf(phi, gam[:, 1:], c[:1], 0.0, TS, f) + d[0, 1] / z
    assert np.allclose(h, formula, rtol=1e-9)
    band = f >= 50.0  # below, the staircase's feedthrough step distorts the small net a
    assert np.max(np.abs(frf_db(h) - frf_db(sdof_accelerance(f)))[band]) < 0.02


# --------------------------------------------------------------- brute-force closed loop


def _rk4(a, b, x: np.ndarray, v: np.ndarray, dv: np.ndarray, h: float, n: int) -> np.ndarray:
    """Integrate x' = A x + B (v + dv s) over n*h (classical RK4); columns = runs."""
    for j in range(n):
        v0, vm, v1 = (b @ (v + dv * (j + c) * h) for c in (0.0, 0.5, 1.0))
        k1 = a @ x + v0
        k2 = a @ (x + 0.5 * h * k1) + vm
        k3 = a @ (x + 0.5 * h * k2) + vm
        k4 = a @ (x + h * k3) + v1
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _brute_force_gain(plant, ctrl, f_hz: np.ndarray, seconds: float, hold: str = "zoh"):
    """Loop of the master's step order, driven by w_k = sin(2 pi f t_k), all f at once.

    u is held over each step; w is held ("zoh") or ramps to w_{k+1} ("foh", the FMU then
    ends the step with the input at w_{k+1}, which the next output read sees).
    """
    a, b, c, d = plant
    ad, bd, cd, dd = ctrl
    steps = int(seconds * FS)
    w = np.sin(2 * np.pi * np.outer(np.arange(steps + 1) * TS, f_hz))
    x = np.zeros((a.shape[0], f_hz.size))
    xi = np.zeros((ad.shape[0], f_hz.size))
    v_end = np.zeros((2, f_hz.size))  # input value at the end of the previous step
    y = np.empty((steps, f_hz.size))
    for k in range(steps):
        y[k] = c[0] @ x + d[0] @ v_end  # a at t_k
        u = cd @ xi + dd @ y[k : k + 1]
        xi = ad @ xi + bd @ y[k : k + 1]
        v = np.vstack([u, w[k : k + 1]])
        slope = np.zeros_like(v)
        if hold == "foh":
            slope[1] = (w[k + 1] - w[k]) / TS
        x = _rk4(a, b, x, v, slope, TS / 4, 4)
        v_end = v + slope * TS
    t = np.arange(steps) * TS
    tail = t > seconds / 2
    gains = []
    for j, fj in enumerate(f_hz):
        reg = np.column_stack([np.sin(2 * np.pi * fj * t[tail]), np.cos(2 * np.pi * fj * t[tail])])
        s, co = np.linalg.lstsq(reg, y[tail, j], rcond=None)[0]
        gains.append(s + 1j * co)  # y = Im(G e^{jwt}) = Re G sin + Im G cos
    return np.array(gains)


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_closed_loop_sampled_matches_brute_force_loop(hold: str) -> None:
    plant = sdof_with_actuator(zeta=0.004)
    lam = 1.0 - 2 * np.pi * 5.0 * TS  # leaky integrator: xi ~ velocity of the host
    ctrl = (np.array([[lam]]), np.array([[TS]]), np.array([[200.0]]), np.array([[0.002]]))
    f = np.array([146.0, 640.0, 3000.0])
    exact = discrete_frf(*close_loop_sampled(plant, ctrl, TS, disturbance_hold=hold), TS, f)
    brute = _brute_force_gain(plant, ctrl, f, seconds=0.6, hold=hold)
    assert np.allclose(brute, exact, rtol=1e-6)  # measured 6e-8
    # the loop really acts: closed loop differs from the open loop at the peak
    open_ = discrete_frf(*close_loop_sampled(plant, None, TS, disturbance_hold=hold), TS, f[:1])
    assert abs(exact[0]) < 0.2 * abs(open_[0])


def test_hold_choice_matters_where_feedthrough_dominates() -> None:
    """At 3 kHz the held and the ramped disturbance give clearly different responses."""
    plant = sdof_with_actuator()
    f = np.array([3000.0])
    zoh = discrete_frf(*close_loop_sampled(plant, None, TS), TS, f)
    foh = discrete_frf(*close_loop_sampled(plant, None, TS, disturbance_hold="foh"), TS, f)
    assert abs(zoh[0] - foh[0]) > 0.1 * abs(foh[0])


def test_close_loop_sampled_shapes_and_errors() -> None:
    plant = sdof_with_actuator()
    ctrl = (np.eye(1), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)))
    a, b, c, d = close_loop_sampled(plant, ctrl, TS, all_outputs=True)
    assert a.shape == (7, 7) and b.shape == (7, 1) and c.shape == (3, 7) and d.shape == (3, 1)
    with pytest.raises(ValueError, match="at least two"):
        close_loop_sampled((plant[0], plant[1][:, :1], plant[2], plant[3][:, :1]), ctrl, TS)
    with pytest.raises(ValueError, match="disturbance_hold"):
        close_loop_sampled(plant, ctrl, TS, disturbance_hold="cubic")  # type: ignore[arg-type]
    a, b, c, d = close_loop_sampled(plant, ctrl, TS, disturbance_hold="foh")
    assert a.shape == (6, 6) and d.shape == (1, 1) and d[0, 0] != 0.0
    with pytest.raises(ValueError, match="SISO"):
        close_loop_sampled(plant, (np.eye(1), np.ones((1, 2)), np.ones((1, 1)), 0.0), TS)


def test_estimate_from_result_table() -> None:
    ss, num, den = _open_loop_tf()
    t = np.arange(int(3 * FS)) / FS
    x = scipy.signal.chirp(t, 1.0, 2.0, 1000.0, phi=-90.0) * (t < 2.0)
    df = pd.DataFrame(
        {"time": t, "disturbance": x, "acceleration": scipy.signal.lfilter(num, den, x)}
    )
    f, h, _ = estimate_from_result(df, method="sweep")
    f2, h2, _ = sweep_estimate(x, df["acceleration"], FS)
    assert np.allclose(f, f2, rtol=1e-9) and np.allclose(h, h2, equal_nan=True)
    with pytest.raises(KeyError, match="acceleration"):
        estimate_from_result(df.drop(columns="acceleration"))
    with pytest.raises(ValueError, match="method"):
        estimate_from_result(df, method="h2")  # type: ignore[arg-type]
