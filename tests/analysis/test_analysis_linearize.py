"""Linearisation by central differences (Python model) and of the project's ME FMUs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from analysis_models import C0, FS, K0, M0, sdof, sdof_with_actuator

from vco_cosim.analysis.frf import close_loop_sampled, discrete_frf, linearize_fmu
from vco_cosim.analysis.linearize import central_difference, state_names
from vco_cosim.errors import FmuError


def test_central_difference_of_nonlinear_model() -> None:
    """Duffing oscillator at x0 = (0.01, 0.2): analytic Jacobians, badly scaled states."""

    def model(x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xd = [x[1], -1e6 * x[0] - 3e9 * x[0] ** 3 - 10 * x[1] + u[0] / 1.2]
        return np.array(xd), np.array([xd[1], np.sin(x[0]) * u[0]])

    x0, u0 = np.array([0.01, 0.2]), np.array([2.0])
    a, b, c, d = central_difference(model, x0, u0, x_scale=[1e-5, 1e-2])
    dfdx = -1e6 - 9e9 * x0[0] ** 2
    assert np.allclose(a, [[0, 1], [dfdx, -10]], rtol=1e-7)
    assert np.allclose(b, [[0], [1 / 1.2]], rtol=1e-7)
    assert np.allclose(c, [[dfdx, -10], [np.cos(x0[0]) * u0[0], 0]], rtol=1e-7)
    assert np.allclose(d, [[1 / 1.2], [np.sin(x0[0])]], rtol=1e-7)


def _fmu(fmus: Path, name: str) -> Path:
    path = fmus / f"{name}.fmu"
    if not path.exists():
        pytest.skip(f"{path} not built yet")
    return path


@pytest.mark.parametrize("directional", [False, True])
def test_sdof_fmu_matches_analytic_state_space(fmus: Path, directional: bool) -> None:
    path = _fmu(fmus, "sdof")
    m, k, c = 1.5, 2.0e6, 30.0
    a, b, cm, d = linearize_fmu(
        path,
        ["F_actuator", "F_disturbance"],
        ["a", "x", "v"],
        parameters={"m": m, "k": k, "c": c},
        directional=directional,
    )
    assert state_names(path) == ["x", "v"]
    zeta = c / (2 * np.sqrt(k * m))
    ref = sdof(m=m, k=k, zeta=zeta)
    for got, want in zip((a, b, cm, d), ref, strict=True):
        assert np.allclose(got, want, rtol=1e-6, atol=1e-12)


def test_actuator_fmu_matches_fig23_convention(fmus: Path) -> None:
    path = _fmu(fmus, "actuator")
    a, b, c, d = linearize_fmu(path, ["u", "x_host", "v_host"], ["F"], directional=False)
    assert np.allclose(a, [[0, 1], [-K0 / M0, -C0 / M0]], rtol=1e-6)
    assert np.allclose(b, [[0, 0, 0], [1 / M0, K0 / M0, C0 / M0]], rtol=1e-6)
    assert np.allclose(c, [[K0, C0]], rtol=1e-6)
    assert np.allclose(d, [[-1, -K0, -C0]], rtol=1e-6)


def test_rig_fmu_sampled_frf_matches_analytic_rig(fmus: Path) -> None:
    """rig_sdof (Table 3.1 SDOF + actuator): same sampled-data open-loop FRF as the model."""
    path = _fmu(fmus, "rig_sdof")
    rig = linearize_fmu(path, ["u", "F_disturbance"], ["a", "x", "v"])
    zeta = 10.95 / (2 * np.sqrt(1.0e6 * 1.2))
    f = np.linspace(50.0, 1000.0, 400)
    got = discrete_frf(*close_loop_sampled(rig, None, 1 / FS), 1 / FS, f)
    want = discrete_frf(*close_loop_sampled(sdof_with_actuator(zeta), None, 1 / FS), 1 / FS, f)
    assert np.allclose(got, want, rtol=1e-6)


def test_missing_variable_is_named(fmus: Path) -> None:
    path = _fmu(fmus, "sdof")
    with pytest.raises(FmuError, match="F_nope"):
        linearize_fmu(path, ["F_nope"], ["a"])
    with pytest.raises(FmuError, match="parameter override"):
        linearize_fmu(path, ["F_actuator"], ["a"], parameters={"mass": 1.0})
