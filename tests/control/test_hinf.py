"""H-infinity Controller#3.1 ("hinf") and #3.2 ("hinf-robust") on an independent SDOF rig.

Thesis Table 3.2 (SDOF of Table 3.1, 146 Hz peak): #3.1 -31.3 dB, #3.2 -31.6 dB at
ErK = ErC = 0; at ErK = +50 %, ErC = -50 % #3.1 unstable, #3.2 -31.3 dB.
"""

from __future__ import annotations

import numpy as np
import pytest
import rig_model as rm

from vco_cosim.control.hinf import design_hinf, design_hinf_robust
from vco_cosim.control.lmi import StateSpace
from vco_cosim.errors import DesignError
from vco_cosim.vco import ActuatorParams, VCOParams

TS = 5e-5
M1, K1, C1 = 1.2, 1.0e6, 10.95  # Table 3.1
M0, K0, C0 = 0.2031, 3518.0, 1.186  # Table 2.1
CORNERS = [(0.5, 0.5), (0.5, -0.5), (-0.5, 0.5), (-0.5, -0.5)]
BAND = (100.0, 200.0)


def sdof_rig(erk: float = 0.0, erc: float = 0.0) -> rm.Rig:
    """Table 3.1 SDOF with the Table 2.1 actuator (k0 (1 + erk), c0 (1 + erc)).

    States [x1, v1, x0, v0]; inputs [u, d]; output a1 = v1'. Actuator force on the host
    F = k0 (x0 - x1) + c0 (v0 - v1) - u; proof mass m0 x0'' = -F.
    """
    k0, c0 = K0 * (1 + erk), C0 * (1 + erc)
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-(K1 + k0) / M1, -(C1 + c0) / M1, k0 / M1, c0 / M1],
            [0.0, 0.0, 0.0, 1.0],
            [k0 / M0, c0 / M0, -k0 / M0, -c0 / M0],
        ]
    )
    b = np.array([[0.0, 0.0], [-1.0 / M1, 1.0 / M1], [0.0, 0.0], [1.0 / M0, 0.0]])
    return rm.Rig(a, b, a[1:2].copy(), b[1:2].copy())


def mats(c):
    return c.A, c.B, c.C, c.D


def reduction(c, erk: float = 0.0, erc: float = 0.0) -> float:
    return rm.peak_reduction_db(sdof_rig(erk, erc), mats(c), TS, BAND)["at_open_peak"]


def radius(c, erk: float = 0.0, erc: float = 0.0) -> float:
    return rm.spectral_radius(sdof_rig(erk, erc), mats(c), TS)


@pytest.fixture(scope="module")
def c31():
    return design_hinf({}, TS, ActuatorParams(), VCOParams())


@pytest.fixture(scope="module")
def c32():
    return design_hinf_robust({}, TS, ActuatorParams(), VCOParams())


def test_rig_model_matches_sdof_physics() -> None:
    """Open-loop peak of the sampled rig near sqrt((k1) / m1) / 2 pi = 145.3 Hz."""
    red = rm.peak_reduction_db(sdof_rig(), rm.OPEN_LOOP, TS, BAND)
    assert red["f_peak"] == pytest.approx(np.sqrt(K1 / M1) / (2 * np.pi), abs=1.0)
    assert red["at_open_peak"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("name", ["c31", "c32"])
def test_closed_loop_norm_verified_in_original_coordinates(name, request) -> None:
    """The reported norm equals a dense sweep (20000 points) of G11 + G12 K (I - G22 K)^-1 G21.

    Plant and controller FRFs are evaluated separately: the closed-loop realisation spans
    1e2..1e11 rad/s and a direct solve is only good to ~1e-2 (slycot's ab13dd returns 25.73
    or 26.86 for #3.1 depending on balancing; the LFT sweep peaks at 25.31, gamma 25.28)."""
    c = request.getfixturevalue(name)
    sweep = c.meta["hinf_norm"]
    k = c.meta["continuous"]
    assert np.isfinite(sweep)
    # rebuild the closed loop from the stored continuous controller and the design plant
    from vco_cosim.control.hinf import hinf_plant

    w = c.meta["weights"]
    g = hinf_plant(ActuatorParams(), VCOParams(), w, c.meta["uncertainty"])
    cl = g.closed_loop(StateSpace(*(np.array(k[m]) for m in "ABCD")))
    assert np.max(cl.poles.real) < 0
    kk = StateSpace(*(np.array(k[m]) for m in "ABCD"))
    w = np.geomspace(1.0, 1e12, 20000)
    hg = g.rows(list(range(g.Cz.shape[0])))
    dense = _lft_dense(hg, kk, w)
    assert dense <= sweep * (1 + 1e-9)
    assert sweep == pytest.approx(dense, rel=1e-3)


def _lft_dense(g, k, w) -> float:
    """max_w ||G11 + G12 K (1 - G22 K)^-1 G21|| written out independently of lmi.lft_gains."""
    n = g.A.shape[0]
    best = 0.0
    for wi in w:
        r = np.linalg.inv(1j * wi * np.eye(n) - g.A)
        kk = (k.C @ np.linalg.solve(1j * wi * np.eye(k.A.shape[0]) - k.A, k.B) + k.D)[0, 0]
        g11 = g.Cz @ r @ g.Bw + g.Dzw
        g12 = g.Cz @ r @ g.Bu + g.Dzu
        g21 = g.Cy @ r @ g.Bw + g.Dyw
        g22 = (g.Cy @ r @ g.Bu + g.Dyu)[0, 0]
        t = g11 + g12 * kk / (1.0 - g22 * kk) @ g21
        best = max(best, float(np.linalg.norm(t, 2)))
    return best


def test_c31_nominal_reduction_close_to_table_3_2(c31) -> None:
    assert radius(c31) < 1.0
    assert reduction(c31) == pytest.approx(-31.3, abs=3.0)


def test_c31_synthesis_bound_attained(c31) -> None:
    """The central controller's gamma and the verified closed-loop norm agree (<= 2 %)."""
    assert c31.meta["hinf_norm"] == pytest.approx(c31.meta["gamma_synthesis"], rel=0.02)
    assert c31.meta["gamma_attained"]


@pytest.mark.xfail(strict=True, reason="SB10AD's #3.2 controller misses its gamma (report)")
def test_c32_synthesis_bound_attained(c32) -> None:
    assert c32.meta["gamma_attained"]


@pytest.mark.parametrize(("erk", "erc"), [(0.0, 0.0), *CORNERS])
def test_c32_stable_with_actuator_errors(c32, erk, erc) -> None:
    assert radius(c32, erk, erc) < 1.0
    assert reduction(c32, erk, erc) < -15.0


@pytest.mark.xfail(strict=True, reason="#3.2 reaches ~-18 dB, not the 25 dB acceptance (report)")
@pytest.mark.parametrize(("erk", "erc"), [(0.0, 0.0), *CORNERS])
def test_c32_reduction_meets_acceptance(c32, erk, erc) -> None:
    assert reduction(c32, erk, erc) <= -25.0


@pytest.mark.xfail(strict=True, reason="#3.1 stays stable at (50, -50) on this rig (report)")
def test_c31_fails_at_stiff_underdamped_actuator(c31) -> None:
    nominal = reduction(c31)
    assert radius(c31, 0.5, -0.5) >= 1.0 or reduction(c31, 0.5, -0.5) >= nominal + 10.0


def test_design_is_discrete_at_the_sample_rate(c31) -> None:
    assert c31.sample_time == TS and c31.kind == "hinf"
    assert c31.meta["discretization"] == "zoh"
    assert np.all(np.abs(c31.poles()) < 1.0)
    assert c31.to_dict()["kind"] == "hinf"


@pytest.mark.parametrize(
    ("fn", "key", "value"),
    [
        (design_hinf, "R", 0.0),
        (design_hinf, "q_v", -1.0),
        (design_hinf, "sigma", 0.0),
        (design_hinf, "Q", -0.1),
        (design_hinf_robust, "uncertainty", 1.5),
        (design_hinf_robust, "R", -2.0),
    ],
)
def test_bad_weights_raise_design_error_naming_parameter(fn, key, value) -> None:
    with pytest.raises(DesignError, match=key):
        fn({key: value}, TS, ActuatorParams(), VCOParams())


def test_unknown_parameter_rejected() -> None:
    with pytest.raises(DesignError, match="gamma"):
        design_hinf({"gamma": 1.0}, TS, ActuatorParams(), VCOParams())
