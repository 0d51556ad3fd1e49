"""The Hamiltonian Schur start of the scaled CARE solve (control/riccati.py)."""

from __future__ import annotations

import numpy as np

from vco_cosim.control.riccati import (
    BACKWARD_TOL,
    hamiltonian_schur_solution,
    scaled_care,
    solve_care_scaled,
)

# double integrator, Q = I, R = 1: P = [[sqrt 3, 1], [1, sqrt 3]] in closed form
A = np.array([[0.0, 1.0], [0.0, 0.0]])
B = np.array([[0.0], [1.0]])
P_EXACT = np.array([[np.sqrt(3.0), 1.0], [1.0, np.sqrt(3.0)]])


def test_schur_start_solves_the_scaled_problem():
    care = scaled_care(A, B, np.eye(2), np.eye(1))
    p_s = hamiltonian_schur_solution(care)
    assert p_s is not None
    np.testing.assert_allclose(care.solution_to_original(p_s), P_EXACT, rtol=1e-12)


def test_accepted_solution_is_the_closed_form():
    sol = solve_care_scaled(A, B, np.eye(2), np.eye(1))
    np.testing.assert_allclose(sol.P, P_EXACT, rtol=1e-13)
    np.testing.assert_allclose(sol.K, [[-1.0, -np.sqrt(3.0)]], rtol=1e-13)
    assert sol.residual < BACKWARD_TOL


def test_no_stable_subspace_gives_no_start():
    zero = np.zeros((1, 1))
    care = scaled_care(zero, zero, zero, np.eye(1))
    assert hamiltonian_schur_solution(care) is None


def test_unrefined_solution_passes_the_same_test_and_is_the_closed_form():
    """max_refine=0: the Schur solution as it is, accepted by the same backward-error test
    (the closed form to the accuracy of a backward-stable solve, O(n u) times ~10)."""
    sol = solve_care_scaled(A, B, np.eye(2), np.eye(1), max_refine=0)
    assert sol.residual < BACKWARD_TOL
    np.testing.assert_allclose(sol.P, P_EXACT, rtol=1e-12)
    np.testing.assert_allclose(sol.K, [[-1.0, -np.sqrt(3.0)]], rtol=1e-12)


def test_hamiltonian_is_the_block_matrix():
    from vco_cosim.control.riccati import _hamiltonian

    rng = np.random.default_rng(3)
    a, g, q = (rng.standard_normal((3, 3)) for _ in range(3))
    np.testing.assert_array_equal(_hamiltonian(a, g, q), np.block([[a, -g], [-q, -a.T]]))
