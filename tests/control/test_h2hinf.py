"""Mixed H2/H-infinity controller (2.21)-(2.38): norms in original units, LMI bound, loops.

Checks, independent of the synthesis: closed-loop poles of the LFT rebuilt from the stored
continuous controller, ||T_z2w||_2 by Gramian and by a frequency integral, ||T_zinf w||_inf
by a dense sweep; the discrete (ZOH, 20 kHz) loop on the SDOF of Table 3.1 and on the plate
models plate1..plate4 (exact sampled-data FRF of the linearised FMUs, the `frf` command's
path). Thesis Table 2.4 (measured): #1 -16.1/-12.6 dB (114/257 Hz), #2 -10.9/-9.6 (105/225),
#3 -11.2/-17.2 (97/215), #4 -21.2 (224).
"""

from __future__ import annotations

import numpy as np
import pytest
import rig_model as rm

from vco_cosim.control.h2hinf import (
    MAX_POLE_FACTOR,
    design_h2hinf,
    extend_damper,
    h2hinf_plant,
    mixed_h2hinf,
)
from vco_cosim.control.lmi import GeneralizedPlant, StateSpace, h2_norm
from vco_cosim.control.synthesis import mixed_synthesis
from vco_cosim.errors import DesignError
from vco_cosim.vco import ActuatorParams, VCOParams

ACT, VCO = ActuatorParams(), VCOParams()
TS = 5e-5
BAND = (100.0, 200.0)

#: Exact sampled-data reductions [dB] at the open-loop peaks in 50-1000 Hz (gamma = 0.97,
#: the analytic centre of the LMI's near-optimal set with its damper carried down to 25 Hz).
PLATE_TABLE = {
    "plate1": [(115.8, -20.08), (257.4, -14.92), (486.0, -4.46), (707.6, 0.08), (853.5, -7.35)],
    "plate2": [(105.7, -18.72), (227.6, -17.45), (402.9, -0.65)],
    "plate3": [(96.7, -17.35), (210.3, -18.75)],
    "plate4": [(224.0, -12.27), (616.4, -8.65), (717.8, -6.48)],
}


def mats(c):
    return c.A, c.B, c.C, c.D


@pytest.fixture(scope="module")
def ctrl():
    return design_h2hinf({}, TS, ACT, VCO)


@pytest.fixture(scope="module")
def loose():
    return mixed_h2hinf(ACT, VCO, 0.5, 1.0, 0.5)


def _k(ctrl) -> StateSpace:
    k = ctrl.meta["continuous"]
    return StateSpace(*(np.array(k[m], dtype=float) for m in "ABCD"))


def _open_loop_h2() -> float:
    g = h2hinf_plant(ACT, VCO, 0.5, 1.0)
    return h2_norm(StateSpace(g.A, g.Bw, g.Cz[:1], g.Dzw[:1]))


def _lft(g, kk: StateSpace, w: np.ndarray, row: int) -> np.ndarray:
    """T_{z_row w}(j w) from the FRFs of G and K (no closed-loop realisation)."""
    n, nk = g.n, kk.A.shape[0]
    out = np.empty(w.size, complex)
    for i, wi in enumerate(w):
        r = np.linalg.inv(1j * wi * np.eye(n) - g.A)
        kv = (kk.C @ np.linalg.solve(1j * wi * np.eye(nk) - kk.A, kk.B) + kk.D)[0, 0]
        g11 = (g.Cz[row] @ r @ g.Bw)[0] + g.Dzw[row, 0]
        g12 = (g.Cz[row] @ r @ g.Bu)[0] + g.Dzu[row, 0]
        g21 = (g.Cy @ r @ g.Bw + g.Dyw)[0, 0]
        g22 = (g.Cy @ r @ g.Bu + g.Dyu)[0, 0]
        out[i] = g11 + g12 * kv / (1 - g22 * kv) * g21
    return out


def test_default_gamma_weights_and_meta(ctrl) -> None:
    m = ctrl.meta
    assert (m["W2"], m["W_inf"], m["gamma"], m["gamma_requested"]) == (0.5, 1.0, 0.97, 0.97)
    assert m["gamma_achieved"] == m["hinf_norm"] < m["gamma"]
    assert m["gamma_achieved"] > 0.99 * m["gamma"]  # the constraint is active
    wv = np.sqrt((VCO.kv + ACT.k0) / VCO.mv)
    assert m["controller_fastest_pole_rad_s"] < MAX_POLE_FACTOR * wv
    assert m["f_leak_hz"] == 25.0 and len(m["damper_corners_moved_hz"]) == 1
    assert 100.0 < m["damper_corners_moved_hz"][0] < 1000.0  # the centre's corner, in band
    assert ctrl.sample_time == TS and ctrl.kind == "h2hinf"


def test_closed_loop_poles_rebuilt_in_original_coordinates(ctrl) -> None:
    g = h2hinf_plant(ACT, VCO, 0.5, 1.0)
    cl = g.closed_loop(_k(ctrl))
    poles = np.sort_complex(cl.poles)
    assert np.max(poles.real) < 0
    stored = np.array([complex(re, im) for re, im in ctrl.meta["closed_loop_poles"]])
    np.testing.assert_allclose(np.sort_complex(stored), poles, rtol=1e-9)
    # the open-loop VCO mode (42 kHz, zeta = c0 / (2 sqrt(kv mv)) = 0.224) is damped: every
    # closed-loop pole above 1 kHz has zeta > 0.4; below the band: the actuator mode (20.9 Hz,
    # with the controller's pair next to it) and the damper's corner near f_leak = 25 Hz
    fast = poles[np.abs(poles) > 2 * np.pi * 1e3]
    assert fast.size >= 3 and np.all(-fast.real / np.abs(fast) > 0.4)
    slow = poles[np.abs(poles) < 2 * np.pi * 50.0]
    actuator = slow[np.abs(slow.imag) > 0]
    assert actuator.size == 4
    assert np.allclose(np.abs(actuator) / (2 * np.pi), 20.9, atol=0.1)
    corner = slow[slow.imag == 0]
    assert corner.size == 1 and 20.0 < abs(corner[0]) / (2 * np.pi) < 30.0


def test_h2_norm_below_lmi_bound_and_open_loop(ctrl) -> None:
    m = ctrl.meta
    assert m["h2_norm"] <= m["h2_bound_lmi"]
    assert m["h2_norm"] < 0.2 * _open_loop_h2()


def test_h2_gramian_matches_frequency_integral(ctrl) -> None:
    """||T_z2w||_2^2 = (1/pi) int_0^inf |T(jw)|^2 dw, trapezoid on a log grid."""
    g = h2hinf_plant(ACT, VCO, 0.5, 1.0)
    w = np.geomspace(1e-1, 1e10, 60001)
    vals = np.abs(_lft(g, _k(ctrl), w, 0)) ** 2
    h2 = float(np.sqrt(np.trapezoid(vals, w) / np.pi))
    assert h2 == pytest.approx(ctrl.meta["h2_norm"], rel=2e-3)


def test_hinf_norm_matches_dense_sweep(ctrl) -> None:
    g = h2hinf_plant(ACT, VCO, 0.5, 1.0)
    w = 2 * np.pi * np.geomspace(1.0, 1e7, 40001)
    mag = np.abs(_lft(g, _k(ctrl), w, 1))
    assert mag.max() <= ctrl.meta["hinf_norm"] * (1 + 1e-9)
    assert mag.max() == pytest.approx(ctrl.meta["hinf_norm"], rel=1e-4)
    assert w[np.argmax(mag)] / (2 * np.pi) == pytest.approx(ctrl.meta["hinf_peak_hz"], rel=2e-3)


def test_tighter_gamma_costs_h2(ctrl, loose) -> None:
    assert loose.hinf < 0.5
    assert loose.h2 > ctrl.meta["h2_norm"]


def test_discrete_block_on_the_sdof_rig(ctrl) -> None:
    """Sampled loop stable; reduction at the 146 Hz peak (no thesis figure for this kind)."""
    assert rm.spectral_radius(rm.rco(), mats(ctrl), TS) < 1.0
    red = rm.peak_reduction_db(rm.rco(), mats(ctrl), TS, BAND)["at_open_peak"]
    assert red == pytest.approx(-13.21, abs=0.01)


def test_centre_is_invariant_to_what_exact_arithmetic_ignores() -> None:
    """W2 only scales the objective; W_inf acts through gamma / sqrt(W_inf) alone.  The old
    interior-point optimum moved by up to 8 % with W2 (it stopped at a point of a flat face);
    the centre of the scaled problem is the same controller."""
    base = mixed_h2hinf(ACT, VCO, 0.5, 1.0, 0.97)
    for w2, w_inf, gamma in [(2.0, 1.0, 0.97), (0.05, 1.0, 0.97), (0.5, 4.0, 1.94)]:
        other = mixed_h2hinf(ACT, VCO, w2, w_inf, gamma)
        w = 2 * np.pi * np.geomspace(10.0, 1e5, 30)
        k_ratio = other.K.freqresp(w)[:, 0, 0] / base.K.freqresp(w)[:, 0, 0]
        np.testing.assert_allclose(k_ratio, 1.0, rtol=1e-6)
        assert other.h2 == pytest.approx(base.h2 * np.sqrt(w2 / 0.5), rel=1e-6)


def test_damper_extension_moves_only_in_band_real_poles() -> None:
    """M(s) = (s + w_c)/(s + w_L) for the corner in band: K(j w) (s + w_L)/(s + w_c) is the
    centre's controller again, and at the VCO mode |M - 1| <= (w_c - w_L) / w."""
    k = StateSpace(np.diag([-2.5e4, -3.9e3]), np.ones((2, 1)), np.array([[1.0, 2.0]]), np.eye(1))
    k2, moved = extend_damper(k, 25.0, 1000.0)
    assert moved == (3.9e3,)
    w = np.geomspace(10.0, 1e6, 50)
    m = (1j * w + 3.9e3) / (1j * w + 2 * np.pi * 25.0)
    np.testing.assert_allclose(k2.freqresp(w)[:, 0, 0], k.freqresp(w)[:, 0, 0] * m, rtol=1e-12)
    assert extend_damper(k, 25.0, 100.0)[1] == ()  # no corner inside a band ending at 100 Hz


def test_sampled_design_plant_loop_is_reported(ctrl) -> None:
    """The ZOH-sampled VCO model (1/mv feedthrough delayed one sample) is not a test plant:
    its loop with the controller is unstable, as C found for the LQR (lqr.py)."""
    assert ctrl.meta["sampled_design_plant_radius"] > 1.0


def _plate_study(preset: str):
    from vco_cosim.analysis.frf import close_loop_sampled, frf_db
    from vco_cosim.analysis.linear_rig import lti_model
    from vco_cosim.analysis.peaks import peak_table
    from vco_cosim.analysis.study import _disturbance_hold, exact_frf, exact_grid
    from vco_cosim.cosim.config import RigConfig
    from vco_cosim.cosim.rig import build_rig
    from vco_cosim.cosim.runner import design_from_config

    doc = {
        "simulation": {"step": TS, "duration": 2.0},
        "structure": {"preset": preset},
        "disturbance": {"kind": "white-noise"},
        "controller": {"kind": "h2hinf"},
    }
    cfg = RigConfig.from_dict(doc, source=f"test/{preset}")
    with build_rig(cfg) as rig:
        c = design_from_config(cfg, rig)
        grid = exact_grid(cfg.band)
        h_open, h_closed, _ = exact_frf(rig, c, cfg, grid)
        model = lti_model(rig, cfg.duration)
        a_cl = close_loop_sampled(model, c, TS, disturbance_hold=_disturbance_hold(rig))[0]
    peaks = peak_table(grid, frf_db(h_open), frf_db(h_closed), fmin=50.0, fmax=1000.0)
    return peaks, float(np.max(np.abs(np.linalg.eigvals(a_cl))))


@pytest.fixture(scope="module")
def plates():
    return {p: _plate_study(p) for p in PLATE_TABLE}


@pytest.mark.parametrize("preset", list(PLATE_TABLE))
def test_plate_loop_stable_peak_table_and_no_amplification(plates, preset) -> None:
    peaks, radius = plates[preset]
    assert radius < 1.0
    got = [(float(r.peak_hz), float(r.reduction_db)) for r in peaks.itertuples()]
    assert len(got) == len(PLATE_TABLE[preset])
    for (f, red), (f_ref, red_ref) in zip(got, PLATE_TABLE[preset], strict=True):
        assert f == pytest.approx(f_ref, abs=0.2)
        assert red == pytest.approx(red_ref, abs=0.01)
    assert max(red for _, red in got) <= 1.0


@pytest.mark.parametrize(
    ("preset", "index"),
    [
        ("plate1", 0),
        ("plate1", 1),
        ("plate2", 0),
        ("plate2", 1),
        ("plate3", 0),
        ("plate3", 1),
        ("plate4", 0),
        ("plate4", 1),
    ],
)
def test_plate_first_two_peaks_reduced_by_6_db(plates, preset, index) -> None:
    """Project acceptance: the first two open-loop peaks in 50-1000 Hz reduced by >= 6 dB."""
    peaks, _ = plates[preset]
    assert float(peaks.reduction_db.iloc[index]) <= -6.0


@pytest.mark.parametrize(
    ("key", "value"), [("W2", 0.0), ("W_inf", -1.0), ("gamma", 0.0), ("gamma", -0.5)]
)
def test_bad_weights_raise_design_error_naming_parameter(key, value) -> None:
    with pytest.raises(DesignError, match=key):
        design_h2hinf({key: value}, TS, ACT, VCO)


@pytest.mark.parametrize("gamma", [1.1, 1.5])
def test_degenerate_gamma_is_refused(gamma) -> None:
    """From gamma ~ 1.1 the optimum cancels w through 1/mv (poles > 100 x the VCO mode)."""
    with pytest.raises(DesignError, match="parameter 'gamma'.*1/mv feedthrough"):
        design_h2hinf({"gamma": gamma}, TS, ACT, VCO)


def test_gamma_near_one_is_a_damper_not_a_degenerate_optimum() -> None:
    """The old interior-point optimum degenerated from gamma ~ 0.985; the centre at 0.99 is
    still a damper (fastest pole ~40 x the VCO mode), stable on the sampled rig."""
    c = design_h2hinf({"gamma": 0.99}, TS, ACT, VCO)
    wv = np.sqrt((VCO.kv + ACT.k0) / VCO.mv)
    assert c.meta["controller_fastest_pole_rad_s"] < MAX_POLE_FACTOR * wv
    assert rm.spectral_radius(rm.rco(), mats(c), TS) < 1.0
    red = rm.peak_reduction_db(rm.rco(), mats(c), TS, BAND)["at_open_peak"]
    assert red < -15.0


def test_f_leak_must_lie_below_the_band() -> None:
    with pytest.raises(DesignError, match="f_leak"):
        design_h2hinf({"f_leak": 60.0}, TS, ACT, VCO)


def test_infeasible_lmi_names_gamma() -> None:
    """An unstable mode that u cannot reach: no controller exists, the LMI is infeasible."""
    g = GeneralizedPlant(
        A=np.array([[1.0, 0.0], [0.0, -1.0]]),
        Bw=np.array([[1.0], [1.0]]),
        Bu=np.array([[0.0], [1.0]]),
        Cz=np.array([[1.0, 1.0], [0.0, 0.0]]),
        Dzw=np.zeros((2, 1)),
        Dzu=np.array([[0.0], [1.0]]),
        Cy=np.array([[1.0, 1.0]]),
        Dyw=np.zeros((1, 1)),
        Dyu=np.zeros((1, 1)),
    )
    with pytest.raises(DesignError, match="gamma = 0.5: the LMI is infeasible"):
        mixed_synthesis(g, [0], [1], 0.5)
