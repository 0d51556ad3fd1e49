"""Mixed H2/H-infinity controller (2.21)-(2.38): norms in original units, LMI bound, rig check."""

from __future__ import annotations

import numpy as np
import pytest
import rig_model as rm
from test_hinf import BAND, TS, mats, sdof_rig

from vco_cosim.control.h2hinf import design_h2hinf, h2hinf_plant, mixed_h2hinf
from vco_cosim.control.lmi import StateSpace, h2_norm
from vco_cosim.errors import DesignError
from vco_cosim.vco import ActuatorParams, VCOParams

ACT, VCO = ActuatorParams(), VCOParams()


@pytest.fixture(scope="module")
def ctrl():
    return design_h2hinf({}, TS, ACT, VCO)


@pytest.fixture(scope="module")
def loose():
    return mixed_h2hinf(ACT, VCO, 0.5, 1.0, 0.5)


def _open_loop_h2() -> float:
    g = h2hinf_plant(ACT, VCO, 0.5, 1.0)
    return h2_norm(StateSpace(g.A, g.Bw, g.Cz[:1], g.Dzw[:1]))


def _h2_by_frequency(ctrl) -> float:
    """||T_z2w||_2^2 = (1/pi) int_0^inf |T(jw)|^2 dw by trapezoid on a log grid (LFT of FRFs)."""
    k = ctrl.meta["continuous"]
    kk = StateSpace(*(np.array(k[m]) for m in "ABCD"))
    g = h2hinf_plant(ACT, VCO, 0.5, 1.0)
    w = np.geomspace(1e-1, 1e10, 60001)
    n = g.n
    vals = np.empty(w.size)
    for i, wi in enumerate(w):
        r = np.linalg.inv(1j * wi * np.eye(n) - g.A)
        kv = (kk.C @ np.linalg.solve(1j * wi * np.eye(kk.A.shape[0]) - kk.A, kk.B) + kk.D)[0, 0]
        g11, g12 = (g.Cz[0] @ r @ g.Bw)[0], (g.Cz[0] @ r @ g.Bu)[0]
        g21 = (g.Cy @ r @ g.Bw + g.Dyw)[0, 0]
        g22 = (g.Cy @ r @ g.Bu + g.Dyu)[0, 0]
        vals[i] = abs(g11 + g12 * kv / (1 - g22 * kv) * g21) ** 2
    return float(np.sqrt(np.trapezoid(vals, w) / np.pi))


def test_hinf_constraint_met_in_original_coordinates(ctrl) -> None:
    m = ctrl.meta
    assert m["gamma"] == 0.95
    assert m["hinf_norm"] < m["gamma"]
    assert all(re < 0 for re, _ in m["closed_loop_poles"])


def test_h2_norm_below_lmi_bound_and_open_loop(ctrl) -> None:
    m = ctrl.meta
    assert m["h2_norm"] <= m["h2_bound_lmi"]
    assert m["h2_norm"] < 0.5 * _open_loop_h2()


def test_h2_gramian_matches_frequency_integral(ctrl) -> None:
    assert _h2_by_frequency(ctrl) == pytest.approx(ctrl.meta["h2_norm"], rel=2e-3)


def test_tighter_gamma_costs_h2(ctrl, loose) -> None:
    assert loose.hinf < 0.5
    assert loose.h2 > ctrl.meta["h2_norm"]


def test_discrete_block_on_the_sdof_rig(ctrl) -> None:
    """Sampled loop stable; reported reduction at the 146 Hz peak (no thesis figure)."""
    assert ctrl.sample_time == TS and ctrl.kind == "h2hinf"
    assert rm.spectral_radius(sdof_rig(), mats(ctrl), TS) < 1.0
    red = rm.peak_reduction_db(sdof_rig(), mats(ctrl), TS, BAND)["at_open_peak"]
    assert red < -6.0


def test_sampled_design_plant_loop_is_reported(ctrl) -> None:
    """The ZOH-sampled VCO model (1/mv feedthrough delayed one sample) is not a test plant:
    its loop with the controller is unstable, as C found for the LQR (lqr.py)."""
    assert ctrl.meta["sampled_design_plant_radius"] > 1.0


@pytest.mark.parametrize(("key", "value"), [("W2", 0.0), ("W_inf", -1.0), ("gamma", 0.0)])
def test_bad_weights_raise_design_error_naming_parameter(key, value) -> None:
    with pytest.raises(DesignError, match=key):
        design_h2hinf({key: value}, TS, ACT, VCO)
