"""riccati.py's direct LAPACK calls give what scipy.linalg's wrappers of the same routines
give (the same routine on the same input in the same process: equal to the bit)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from design_matrices import random_design_matrices

from vco_cosim.control import riccati


def _matrices() -> list[np.ndarray]:
    return random_design_matrices(seed=12, per_size=6)


@pytest.mark.parametrize("a", _matrices())
def test_eig_left_right_is_scipys_eig(a: np.ndarray) -> None:
    ours = riccati.eig_left_right(a)
    for mine, theirs in zip(ours, sla.eig(a, left=True, right=True), strict=True):
        assert mine.dtype == theirs.dtype
        np.testing.assert_array_equal(mine, theirs)


@pytest.mark.parametrize("a", _matrices())
def test_schur_and_balance_are_scipys(a: np.ndarray) -> None:
    _, u, n_stable = sla.schur(a, sort="lhp")
    u_ours, n_ours = riccati._ordered_schur_vectors(a)
    np.testing.assert_array_equal(u_ours, u)
    assert n_ours == n_stable
    _, (scale, _) = sla.matrix_balance(a, permute=False, separate=True)
    np.testing.assert_array_equal(riccati._balancing_scale(a), scale)


def test_complex_pair_vectors_are_conjugate_eigenvectors() -> None:
    a = np.array([[0.0, 1.0], [-4.0, -0.4]])  # eigenvalues -0.2 +- 1.99i
    ev, vl, vr = riccati.eig_left_right(a)
    assert ev[0].imag > 0 and ev[1] == np.conj(ev[0])
    np.testing.assert_allclose(a @ vr, vr * ev, atol=1e-13)  # backward stable: ~n u ||a|| = 2e-15
    np.testing.assert_allclose(
        vl.conj().T @ a, ev[:, None] * vl.conj().T, atol=1e-13
    )  # backward stable: ~n u ||a|| = 2e-15


def test_non_finite_input_is_refused_as_by_scipy() -> None:
    with pytest.raises(ValueError):
        riccati.eig_left_right(np.array([[np.nan]]))
    with pytest.raises(ValueError):
        riccati._ordered_schur_vectors(np.array([[np.inf]]))


def test_one_input_solve_is_lapacks_to_one_rounding() -> None:
    """X / R for R 1 x 1: dgesv's result up to the rounding of one division (1 ulp)."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        r = np.array([[np.exp(rng.uniform(-30, 30))]])
        x = rng.standard_normal((1, 6)) * np.exp(rng.uniform(-30, 30))
        np.testing.assert_allclose(riccati.solve_r(r, x), np.linalg.solve(r, x), rtol=4e-16)


def test_solve_r_leaves_singular_and_larger_r_to_lapack() -> None:
    with pytest.raises(np.linalg.LinAlgError):
        riccati.solve_r(np.zeros((1, 1)), np.ones((1, 2)))
    r = np.array([[2.0, 1.0], [1.0, 3.0]])
    x = np.arange(6.0).reshape(2, 3)
    np.testing.assert_array_equal(riccati.solve_r(r, x), np.linalg.solve(r, x))
