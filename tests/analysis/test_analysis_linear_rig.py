"""The linear rig model: coupled structure + actuator equals the monolithic rig FMU."""

from __future__ import annotations

import numpy as np
import pytest

from vco_cosim.analysis.frf import discrete_frf
from vco_cosim.analysis.linear_rig import linear_rig_model, lti_model
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.rig import build_rig


def _cfg(structure: dict, **actuator: float) -> RigConfig:
    return RigConfig.from_dict(
        {
            "simulation": {"step": 5e-5, "duration": 1.0},
            "structure": structure,
            "actuator": {"preset": "proof-mass", **actuator},
        },
        source="test",
    )


def _frf(model, freq):
    A, B, C, D = model
    return np.array(
        [C[0] @ np.linalg.solve(2j * np.pi * f * np.eye(len(A)) - A, B) + D[0] for f in freq]
    )


@pytest.mark.parametrize(
    ("structure", "rig"), [("rco", "rig_sdof"), ("structure5", "rig_chain2dof")]
)
def test_coupled_model_equals_monolithic_rig(structure, rig):
    with build_rig(_cfg({"preset": structure})) as coupled:
        lin_c = linear_rig_model(coupled)
    with build_rig(RigConfig.from_dict({"rig": {"preset": rig}}, source="t")) as mono:
        lin_m = linear_rig_model(mono)
    eig_c = np.sort_complex(np.linalg.eigvals(lin_c[0]))
    eig_m = np.sort_complex(np.linalg.eigvals(lin_m[0]))
    np.testing.assert_allclose(eig_c, eig_m, rtol=1e-9)
    freq = np.geomspace(5, 2000, 50)
    np.testing.assert_allclose(_frf(lin_c, freq), _frf(lin_m, freq), rtol=1e-8)


def test_sdof_model_matches_the_analytic_coupled_equations():
    m, k, c, m0, k0, c0 = 1.2, 1e6, 10.95, 0.2031, 3518.0, 1.186
    with build_rig(_cfg({"preset": "rco"})) as rig:
        lin = linear_rig_model(rig)
    # x1'' m = -k x1 - c v1 + F + w, F = k0 (x0 - x1) + c0 (v0 - v1) - u
    M = np.diag([m, m0])
    K = np.array([[k + k0, -k0], [-k0, k0]])
    Cd = np.array([[c + c0, -c0], [-c0, c0]])
    for f in (30.0, 145.3, 600.0):
        s = 2j * np.pi * f
        Z = s**2 * M + s * Cd + K
        x_w = np.linalg.solve(Z, [1.0, 0.0])
        x_u = np.linalg.solve(Z, [-1.0, 1.0])
        got = _frf(lin, [f])[0]
        np.testing.assert_allclose(got[1], s**2 * x_w[0], rtol=1e-7)
        np.testing.assert_allclose(got[0], s**2 * x_u[0], rtol=1e-7)


def test_actuator_errors_reach_the_physical_model_only():
    with build_rig(_cfg({"preset": "rco"})) as nominal:
        a0 = linear_rig_model(nominal)[0]
    with build_rig(_cfg({"preset": "rco"}, stiffness_error=0.5, damping_error=-0.5)) as rig:
        a1 = linear_rig_model(rig)[0]
        assert rig.actuator_nominal["k0"] == pytest.approx(3518.0)
    assert not np.allclose(a0, a1)


def test_time_varying_structures_have_no_lti_model():
    with build_rig(_cfg({"preset": "rco"})) as rig:
        assert lti_model(rig, 10.0) is not None
    for preset in ("s2", "tv2dof-t3.5"):
        with build_rig(_cfg({"preset": preset})) as rig:
            assert lti_model(rig, 20.0) is None, preset


def test_exact_frf_of_open_loop_peaks_at_the_coupled_resonance():
    with build_rig(_cfg({"preset": "rco"})) as rig:
        lin = linear_rig_model(rig)
    from vco_cosim.analysis.frf import close_loop_sampled

    A, B, C, D = close_loop_sampled(lin, None, 5e-5)
    f = np.linspace(140, 150, 2001)
    peak = f[np.argmax(np.abs(discrete_frf(A, B, C, D, 5e-5, f)))]
    wn = np.abs(np.linalg.eigvals(lin[0])).max() / (2 * np.pi)
    assert peak == pytest.approx(wn, rel=2e-3)
