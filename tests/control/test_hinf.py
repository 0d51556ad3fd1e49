"""H-infinity Controller#3.1 ("hinf") and #3.2 ("hinf-robust") on an independent SDOF rig.

Thesis Table 3.2 (SDOF of Table 3.1, 146 Hz peak): #3.1 -31.3 dB, #3.2 -31.6 dB at
ErK = ErC = 0; at ErK = +50 %, ErC = -50 % #3.1 unstable, #3.2 -31.3 dB.

Ours (exact 20 kHz sampled-data loop of rig_model): #3.1 -31.3 dB at (0, 0), stable but
marginal at (50, -50) (unstable from ErC = -66 %); #3.2 -30.9 dB at (0, 0), -31.4 dB at
(50, -50), <= -30.4 dB at all four corners.
"""

from __future__ import annotations

import numpy as np
import pytest
import rig_model as rm

from vco_cosim.control.hinf import design_hinf, design_hinf_robust, hinf_plant
from vco_cosim.control.lmi import GeneralizedPlant, StateSpace
from vco_cosim.errors import DesignError
from vco_cosim.vco import ActuatorParams, VCOParams
from vco_cosim.vco.model import design_plant

TS = 5e-5
M1, K1 = 1.2, 1.0e6  # Table 3.1
K0, C0 = rm.K0, rm.C0  # Table 2.1
CORNERS = [(0.5, 0.5), (0.5, -0.5), (-0.5, 0.5), (-0.5, -0.5)]
BAND = (100.0, 200.0)


def sdof_rig(erk: float = 0.0, erc: float = 0.0) -> rm.Rig:
    """Table 3.1 SDOF with the Table 2.1 actuator (k0 (1 + erk), c0 (1 + erc))."""
    return rm.rco(erk, erc)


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
    assert sweep <= c.meta["gamma_requested"] * (1 + 1e-6)
    # rebuild the closed loop from the stored continuous controller and the design plant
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


@pytest.mark.parametrize("name", ["c31", "c32"])
def test_synthesis_bound_attained(name, request) -> None:
    """SB10AD's central controller at 1.1 gamma_opt attains its gamma (verified norm)."""
    m = request.getfixturevalue(name).meta
    assert m["gamma_attained"]
    assert m["hinf_norm"] <= m["gamma_requested"] * (1 + 1e-6)
    assert m["gamma_requested"] == pytest.approx(1.1 * m["gamma_opt_estimate"], rel=1e-9)
    assert m["hinf_norm"] >= m["gamma_opt_estimate"] * (1 - 1e-3)


@pytest.mark.parametrize(("erk", "erc"), [(0.0, 0.0), *CORNERS])
def test_c32_stable_with_actuator_errors(c32, erk, erc) -> None:
    assert radius(c32, erk, erc) < 1.0
    assert reduction(c32, erk, erc) <= -25.0


@pytest.mark.parametrize(("erk", "erc", "thesis"), [(0.0, 0.0, -31.6), (0.5, -0.5, -31.3)])
def test_c32_reduction_close_to_table_3_2(c32, erk, erc, thesis) -> None:
    assert reduction(c32, erk, erc) == pytest.approx(thesis, abs=3.0)


def test_c32_keeps_a_wide_rig_margin(c32) -> None:
    """Beyond the +-50 % box on the SDOF rig: stable out to ErC = -90 % and ErK = +150 %."""
    for erk, erc in [(0.5, -0.9), (-0.5, -0.9), (1.5, 0.0), (1.5, -0.5)]:
        assert radius(c32, erk, erc) < 1.0


def _family_max_real(c, scale: float, n: int = 11) -> float:
    """Largest closed-loop pole real part of the continuous design plant (2.8) with the actuator
    k0 (1 + scale dk), c0 (1 + scale dc) over an n x n grid of (dk, dc) in [-1, 1]^2 (own LFT)."""
    k = c.meta["continuous"]
    kk = StateSpace(*(np.array(k[m]) for m in "ABCD"))
    worst = -np.inf
    for dk in np.linspace(-1.0, 1.0, n):
        for dc in np.linspace(-1.0, 1.0, n):
            act = ActuatorParams(k0=K0 * (1 + scale * dk), c0=C0 * (1 + scale * dc))
            p = design_plant(act, VCOParams())
            z = np.zeros((1, 1))
            g = GeneralizedPlant(
                p.A,
                p.B1,
                p.B2,
                np.zeros((1, 4)),
                z,
                z,
                p.Cy,
                np.array([[p.Dw]]),
                np.array([[p.Du]]),
            )
            worst = max(worst, float(np.max(g.closed_loop(kk).poles.real)))
    return worst


def test_c32_real_parametric_certificate(c32) -> None:
    """Fig. 3.2 with real (Delta_c, Delta_k) in [-1, 1]^2 (k_e = c_e = 50 %): the exact rank-one
    real-mu margin exceeds 1, and a brute-force grid of perturbed design plants agrees."""
    rob = c32.meta["robustness"]
    assert rob["real_margin"] > 1.1
    assert rob["complex_peak"] >= rob["small_gain"]
    assert _family_max_real(c32, 0.5) < 0.0
    # the margin is tight: the brute-force family turns unstable just beyond it (+-58 %)
    edge = 0.5 * rob["real_margin"]
    assert _family_max_real(c32, 0.97 * edge, n=21) < 0.0 < _family_max_real(c32, 1.03 * edge, n=21)


def test_c31_not_robust_on_the_design_plant_family(c31) -> None:
    """The nominal design has no margin for actuator errors even on its own design plant."""
    assert _family_max_real(c31, 0.0, n=1) < 0.0
    assert _family_max_real(c31, 0.5) > 0.0


@pytest.mark.xfail(
    strict=True,
    reason="unstructured small gain (complex Delta, ||.|| < 1/sqrt(2)) is out of reach: "
    "|W(j w_a)| ~ 11 at the actuator resonance even for K = 0; certified by the real margin",
)
def test_c32_small_gain_certificate(c32) -> None:
    assert c32.meta["robustness"]["small_gain"] < 1.0 / np.sqrt(2.0)


def test_uncertainty_weights_match_3_5_to_3_8() -> None:
    """The realised W1, W2 (driven by y_a) equal (3.5)-(3.8) at k_e = c_e = 50 %."""
    act, vco = ActuatorParams(), VCOParams()
    w = {"q_v": 1.0, "R": 1.0, "sigma": 1.0, "Q": 0.0}
    g = hinf_plant(act, vco, w, 0.5)
    m0, k0, c0, mv, kv = act.m0, act.k0, act.c0, vco.mv, vco.kv
    ke, ce = 0.5 * k0, 0.5 * c0
    den = [m0 * mv, (m0 + mv) * c0, (m0 + mv) * k0 + m0 * kv, c0 * kv, k0 * kv]
    w1 = [(m0 + mv) * ce, 0.0, kv * ce, 0.0]
    w2 = [(m0 + mv) * ke, 0.0, kv * ke]
    aw, bw = g.A[4:8, 4:8], design_plant(act, vco).B2  # W block driven by y_a via B_va2
    for f in (1.0, 20.9, 146.0, 1.0e3, 4.0e4):
        s = 2j * np.pi * f
        h = g.Cz[2:4, 4:8] @ np.linalg.solve(s * np.eye(4) - aw, bw)
        ref = np.array([np.polyval(w1, s), np.polyval(w2, s)]) / np.polyval(den, s)
        np.testing.assert_allclose(h[:, 0], ref, rtol=1e-7)


@pytest.mark.xfail(
    strict=True,
    reason="#3.1 stays (marginally) stable at (50, -50) on the SDOF rig; no weight family "
    "at -31.3 +- 1 dB nominal fails there (see the aggressive-design test)",
)
def test_c31_fails_at_stiff_underdamped_actuator(c31) -> None:
    nominal = reduction(c31)
    assert radius(c31, 0.5, -0.5) >= 1.0 or reduction(c31, 0.5, -0.5) >= nominal + 10.0


@pytest.mark.parametrize(
    "weights",
    [{"sigma": 1.0}, {"q_v": 1e-6, "Q": 3e-5, "sigma": 0.3}],
    ids=["ours-sigma-1", "thesis-z-structure"],
)
def test_c31_fragility_needs_a_more_aggressive_design(weights) -> None:
    """The thesis's failure mode exists, but only beyond its nominal -31.3 dB: ours with
    sigma = 1 (-36.6 dB) and the thesis's z = [R u; Q y_a] at Q/R = 3e-5 (-36.0 dB) are
    unstable at (50, -50), through the stiffened, under-damped actuator mode near 26 Hz."""
    c = design_hinf(weights, TS, ActuatorParams(), VCOParams())
    assert reduction(c) < -35.0
    assert radius(c, 0.5, -0.5) > 1.0
    assert radius(c) < 1.0


def test_c31_margin_is_thin_near_the_50_percent_corners(c31) -> None:
    """#3.1 is destabilised just beyond the box: ErC -66 % at ErK +50 %, -52 % at ErK -50 %,
    ErK +70 % at ErC -50 %, where #3.2 is not."""
    for erk, erc in [(0.5, -0.7), (-0.5, -0.55), (0.7, -0.5)]:
        assert radius(c31, erk, erc) > 1.0
    assert 1.0 - radius(c31, -0.5, -0.5) < 1e-5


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
        (design_hinf_robust, "M_u", 0.5),
        (design_hinf_robust, "f_u", 0.0),
    ],
)
def test_bad_weights_raise_design_error_naming_parameter(fn, key, value) -> None:
    with pytest.raises(DesignError, match=key):
        fn({key: value}, TS, ActuatorParams(), VCOParams())


def test_unknown_parameter_rejected() -> None:
    with pytest.raises(DesignError, match="gamma"):
        design_hinf({"gamma": 1.0}, TS, ActuatorParams(), VCOParams())
