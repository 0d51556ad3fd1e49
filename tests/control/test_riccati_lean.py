"""riccati.py's lean paths give the numbers of the general ones: the one-input gain to the
bit (the same roundings in the same order), the real-arithmetic conditions to rounding."""

from __future__ import annotations

import numpy as np
import pytest
from design_matrices import random_design_matrices

from vco_cosim.control import riccati
from vco_cosim.control.lqr import lqr_gain
from vco_cosim.errors import DesignError
from vco_cosim.vco.model import design_plant


def _matrices() -> list[np.ndarray]:
    return random_design_matrices(seed=21, per_size=8)


def _complex_condition(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """kappa_i = |y_i|' |a| |x_i| / |y_i^H x_i| from the complex eigenvectors."""
    ev, vl, vr = riccati.eig_left_right(a)
    dots = np.abs(np.sum(np.conj(vl) * vr, axis=0))
    kappa = np.einsum("ki,kl,li->i", np.abs(vl), np.abs(a), np.abs(vr))
    return ev, kappa / np.maximum(dots, 1e-300)


@pytest.mark.parametrize("a", _matrices())
def test_real_arithmetic_conditions_are_the_complex_vectors_to_rounding(a: np.ndarray) -> None:
    """Equal eigenvalues; kappa to the rounding of its sums. dgeev's vectors have unit norm,
    so each way the dot y^H x (n complex products summed) is within gamma = (n + 2) u of
    the exact one (|y|' |x| <= 1), and the numerator's n^2 non-negative terms within a
    relative (2n + 2) u: |d kappa| / kappa <= 2 (2n + 2) u + 2 gamma / |y^H x|, here with 10x."""
    ev, kappa = riccati._eig_condition(a)
    ev_ref, kappa_ref = _complex_condition(a)
    np.testing.assert_array_equal(ev, ev_ref)
    n, u = a.shape[0], riccati.UNIT_ROUNDOFF
    dots = np.abs(np.sum(np.conj(riccati.eig_left_right(a)[1]) * riccati.eig_left_right(a)[2], 0))
    rel = 2 * (2 * n + 2) * u + 2 * (n + 2) * u / dots
    assert np.all(np.abs(kappa - kappa_ref) <= 10 * rel * kappa_ref)


def test_some_matrices_have_complex_pairs() -> None:
    assert sum(bool(np.any(np.linalg.eigvals(a).imag)) for a in _matrices()) >= 10


def _weights(count: int) -> np.ndarray:
    """Q diagonals and R over five decades (some not accepted unrefined)."""
    rng = np.random.default_rng(5)
    return np.abs(1.0 + rng.standard_normal((count, 5))) * 10.0 ** rng.uniform(-3, 2, (count, 5))


def _gain_or_none(fn, *args) -> np.ndarray | None:
    try:
        return fn(*args)
    except DesignError:
        return None


def test_unrefined_siso_gain_is_solve_care_scaleds() -> None:
    plant = design_plant()
    accepted = 0
    for psi in _weights(150):
        q, r = psi[:4], float(psi[4])
        ref = _gain_or_none(lambda q=q, r=r: lqr_gain(plant, q, r, max_refine=0).K)
        got = _gain_or_none(riccati.siso_gain_unrefined, plant.A, plant.B2, q, r, "LQR (4.17)")
        assert (ref is None) == (got is None)
        if ref is not None:
            np.testing.assert_array_equal(got, ref)
            accepted += 1
    assert accepted >= 100
