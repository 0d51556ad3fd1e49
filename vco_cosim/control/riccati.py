"""Continuous algebraic Riccati equations solved in scaled coordinates, checked in original ones.

The actuator + VCO plant has entries near 1e11 (DESIGN.md, "Numerics: known traps"); an
unscaled scipy solve gets the small x0 gain of the LQR (4.16) wrong by 7e-4 relative
(python-control's lqr by 56 %). A diagonal similarity x = T z (powers of two from balancing
the Hamiltonian, so exact in floating point) brings the problem near unit scale before
scipy.linalg.solve_continuous_are, Newton-Kleinman steps refine it (gains then agree
with a 50-digit reference to ~1e-10), and the solution is mapped back and verified in
original coordinates (entrywise residual, closed-loop eigenvalues against the scaled ones).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from vco_cosim.errors import DesignError

#: Largest accepted entrywise relative residual (:func:`riccati_residual`); unscaled solves
#: of the VCO problems give 2e-6 ... 4e-3, the scaled ones <= 4e-10.
RESIDUAL_TOL = 1e-8
#: Largest accepted relative mismatch of closed-loop eigenvalues (original vs scaled).
EIG_TOL = 1e-7


@dataclass(frozen=True)
class CareSolution:
    """P solving A'P + PA - P B R^-1 B' P + Q = 0, the gain K = -R^-1 B' P, and checks."""

    P: NDArray[np.float64]
    K: NDArray[np.float64]
    poles: NDArray[np.complex128]
    residual: float
    scaling: NDArray[np.float64]


def state_scaling(
    A: NDArray[np.float64], B: NDArray[np.float64], Q: NDArray[np.float64], R: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Diagonal T (as a vector, powers of two): the state part of the balancing of the
    Hamiltonian [[A, -B R^-1 B'], [-Q, -A']], so T^-1 A T, T^-1 B and T Q T are comparable."""
    n = A.shape[0]
    ham = np.block([[A, -B @ np.linalg.solve(R, B.T)], [-Q, -A.T]])
    _, (scale, _) = sla.matrix_balance(ham, permute=False, separate=True)
    return np.asarray(scale[:n], dtype=float)


def solve_care_scaled(
    A: NDArray[np.float64],
    B: NDArray[np.float64],
    Q: NDArray[np.float64],
    R: NDArray[np.float64],
    what: str = "Riccati equation",
) -> CareSolution:
    """Solve the CARE in scaled coordinates; verify the residual and closed-loop eigenvalues."""
    t = state_scaling(A, B, Q, R)
    ti = 1.0 / t
    a_s = ti[:, None] * A * t[None, :]
    b_s = ti[:, None] * B
    q_s = t[:, None] * Q * t[None, :]
    try:
        p_s = sla.solve_continuous_are(a_s, b_s, q_s, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"{what}: no stabilising solution ({exc})") from exc
    p_s = _refine(a_s, b_s, q_s, R, 0.5 * (p_s + p_s.T))
    p = ti[:, None] * p_s * ti[None, :]
    p = 0.5 * (p + p.T)
    k = -np.linalg.solve(R, B.T @ p)
    res = riccati_residual(A, B, Q, R, p)
    poles = _check_poles(A + B @ k, a_s - b_s @ np.linalg.solve(R, b_s.T @ p_s), what)
    if not res < RESIDUAL_TOL:
        raise DesignError(f"{what}: relative residual {res:.3g} exceeds {RESIDUAL_TOL:g}")
    return CareSolution(p, k, poles, res, t)


def _refine(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    q: NDArray[np.float64],
    r: NDArray[np.float64],
    p: NDArray[np.float64],
    max_steps: int = 8,
) -> NDArray[np.float64]:
    """Newton-Kleinman steps while they lower the residual (usually one suffices)."""
    res = riccati_residual(a, b, q, r, p)
    for _ in range(max_steps):
        p_new = _newton_step(a, b, q, r, p)
        res_new = riccati_residual(a, b, q, r, p_new)
        if not res_new < res:
            break
        p, res = p_new, res_new
        if res < 1e-14:
            break
    return p


def _newton_step(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    q: NDArray[np.float64],
    r: NDArray[np.float64],
    p: NDArray[np.float64],
) -> NDArray[np.float64]:
    """One Newton-Kleinman step: solve (A + B K)' P+ + P+ (A + B K) + Q + K' R K = 0."""
    k = -np.linalg.solve(r, b.T @ p)
    a_cl = a + b @ k
    try:
        p_new = sla.solve_continuous_lyapunov(a_cl.T, -(q + k.T @ r @ k))
    except (np.linalg.LinAlgError, ValueError):
        return p
    return 0.5 * (p_new + p_new.T)


def riccati_residual(
    A: NDArray[np.float64],
    B: NDArray[np.float64],
    Q: NDArray[np.float64],
    R: NDArray[np.float64],
    P: NDArray[np.float64],
) -> float:
    """Entrywise residual of A'P + PA - P B R^-1 B' P + Q relative to its terms' magnitudes.

    Entry (i, j) is divided by s_ij = (|P||A| + |A'||P| + |P B| |R^-1| |B' P| + |Q|)_ij, the
    size of what rounding can touch there, so small but gain-relevant entries of P count too.
    s_ij is floored at 1e-10 sqrt(m_i m_j) (m_i = max_k s_ik): an entry whose every term is
    ten decades below its row and column carries no information at double precision.
    """
    pa = P @ A
    pb = P @ B
    quad = pb @ np.linalg.solve(R, pb.T)
    res = pa + pa.T - quad + Q
    abs_pa = np.abs(P) @ np.abs(A)
    size = abs_pa + abs_pa.T + np.abs(pb) @ np.abs(np.linalg.inv(R)) @ np.abs(pb.T) + np.abs(Q)
    m = size.max(axis=1)
    size = np.maximum(np.maximum(size, 1e-10 * np.sqrt(np.outer(m, m))), 1e-300)
    return float(np.max(np.abs(res) / size))


def _check_poles(
    a_cl: NDArray[np.float64], a_cl_scaled: NDArray[np.float64], what: str
) -> NDArray[np.complex128]:
    """Closed-loop eigenvalues in original coordinates; must match the scaled ones and be stable."""
    ev = _sorted_eigs(a_cl)
    ev_s = _sorted_eigs(a_cl_scaled)
    mismatch = np.max(np.abs(ev - ev_s) / np.abs(ev_s))
    if not mismatch < EIG_TOL:
        raise DesignError(f"{what}: closed-loop eigenvalues disagree by {mismatch:.3g} (relative)")
    if not np.all(ev.real < 0):
        raise DesignError(f"{what}: closed loop not stable (max Re = {ev.real.max():.4g})")
    return ev


def _sorted_eigs(a: NDArray[np.float64]) -> NDArray[np.complex128]:
    ev = np.linalg.eigvals(a)
    return ev[np.lexsort((ev.imag, ev.real))]
