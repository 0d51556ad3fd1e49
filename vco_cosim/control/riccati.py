"""Continuous algebraic Riccati equations solved, and accepted, where they are well conditioned.

The actuator + VCO plant has entries near 1e11 (DESIGN.md, "Numerics: known traps"); an
unscaled scipy solve gets the small x0 gain of the LQR (4.16) wrong by 7e-4 relative
(python-control's lqr by 56 %), and a residual taken in those coordinates says little: its
entries mix terms of 1e-16 ... 1e5, so what one CPU's rounding leaves of them is another
CPU's failure.  Here every solve runs in coordinates chosen by the problem:

1. time tau = omega t (omega a power of two near the Hamiltonian's spectral radius),
   inputs v = s_u v~ with R~ = s_u R s_u of unit diagonal, states x = T z (T diagonal,
   powers of two: the state part of the balanced Hamiltonian);
2. the Hamiltonian's ordered Schur form there (scipy's solver, Newton-refined, if that fails);
3. T re-chosen so that P~ = T P T has unit diagonal (powers of two again), Newton-Kleinman
   steps there while they lower the backward error.

All scalings are powers of two, so mapping in and out is exact in floating point.  The
solution is accepted by its normwise backward error in the final coordinates (below), and
the closed-loop eigenvalues are certified stable beyond their own rounding error.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray
from scipy.linalg import lapack

from vco_cosim.errors import DesignError

Array = NDArray[np.float64]

#: Unit roundoff of IEEE-754 double precision.
UNIT_ROUNDOFF = float(np.finfo(float).eps) / 2.0

#: Largest accepted normwise backward error of a Riccati solution (:func:`backward_error`).
#: Derivation: the Schur method plus Newton refinement is backward stable, so in coordinates
#: where A, G, Q and P are of unit scale it leaves eta = O(n u) (u = 1.1e-16; measured
#: 1e-16 ... 4e-16 for every Riccati problem of the design kinds, including the (3.36)
#: problem of Table 3.4 whose unstructured condition number is ~1e10, for 1e-13 relative
#: perturbations of the inputs and under other OpenBLAS kernels).  eta is the relative
#: change of the data (A, G, Q) of which P is the exact solution, so 1e-12 accepts only P
#: that are exact for data within 1e-12 of the given ones -- nine decades finer than any
#: physical parameter is known -- with >= 2500x margin over what double precision gives.
BACKWARD_TOL = 1e-12

#: Safety factor on the first-order error bound of a computed eigenvalue (:func:`certified_poles`).
EIG_SAFETY = 100.0


@dataclass(frozen=True)
class CareSolution:
    """P solving A'P + PA - P B R^-1 B' P + Q = 0, the gain K = -R^-1 B' P, and checks.

    ``residual`` is the normwise backward error (:func:`backward_error`) in the well-conditioned
    coordinates; ``scaling`` the state scaling T of those coordinates (x = T z, t = tau/omega).
    """

    P: Array
    K: Array
    poles: NDArray[np.complex128]
    residual: float
    scaling: Array
    omega: float = 1.0


@dataclass(frozen=True)
class ScaledCare:
    """A CARE in scaled coordinates: tau = omega t, x = T z, u = S_u v (all powers of two)."""

    A: Array
    B: Array
    Q: Array
    R: Array
    omega: float
    t: Array
    s_u: Array

    def solution_to_original(self, p_s: Array) -> Array:
        """P = T^-1 P~ T^-1 (the cost is the same in tau, so P is not rescaled in time)."""
        ti = 1.0 / self.t
        p = ti[:, None] * p_s * ti[None, :]
        return 0.5 * (p + p.T)

    def rescaled(self, factor: Array) -> ScaledCare:
        """The same problem with T replaced by T diag(factor) (factor: powers of two)."""
        fi = 1.0 / factor
        return ScaledCare(
            fi[:, None] * self.A * factor[None, :],
            fi[:, None] * self.B,
            factor[:, None] * self.Q * factor[None, :],
            self.R,
            self.omega,
            self.t * factor,
            self.s_u,
        )


def pow2(x: Array | float) -> Array:
    """The power of two nearest to each (positive) x, so scaling by it is exact."""
    return np.exp2(np.round(np.log2(np.asarray(x, dtype=float))))


def scaled_care(A: Array, B: Array, Q: Array, R: Array) -> ScaledCare:
    """Time, input and state scaling of the CARE (module docstring, step 1)."""
    s_u = pow2(1.0 / np.sqrt(np.abs(np.diag(R))))
    b_u, r_u = B * s_u[None, :], s_u[:, None] * R * s_u[None, :]
    ham = _hamiltonian(A, b_u @ solve_r(r_u, b_u.T), Q)
    scale = _balancing_scale(ham)
    rho = float(np.max(np.abs(np.linalg.eigvals(ham / scale[:, None] * scale[None, :]))))
    omega = float(pow2(rho)) if rho > 0 else 1.0
    # tau = omega t: A/omega, B/omega, Q/omega, R/omega keep P; fold 1/omega of R into s_u
    s_t = pow2(np.sqrt(omega))
    s_u = s_u * s_t
    care = ScaledCare(
        A / omega,
        B * s_u[None, :] / omega,
        Q / omega,
        (s_u[:, None] * R * s_u[None, :]) / omega,
        omega,
        np.ones(A.shape[0]),
        s_u,
    )
    return care.rescaled(np.asarray(scale[: A.shape[0]], dtype=float))


def solve_scaled(
    care: ScaledCare, what: str, max_refine: int = 8
) -> tuple[ScaledCare, Array, float]:
    """Steps 2-3 of the module docstring: (final coordinates, P~ there, backward error);
    at most ``max_refine`` Newton-Kleinman steps in step 3 (0: the Schur solution as is)."""
    p_s = _initial_solution(care, what)
    d = np.diag(p_s)
    if not np.all(np.isfinite(d)):
        raise DesignError(f"{what}: Riccati solution is not finite")
    floor = np.max(np.abs(d)) * 1e-30 + 1e-300
    factor = pow2(1.0 / np.sqrt(np.maximum(np.abs(d), floor)))
    care = care.rescaled(factor)
    p_s = refine(care, factor[:, None] * p_s * factor[None, :], max_refine)
    return care, p_s, backward_error(care.A, care.B, care.Q, care.R, p_s)


def _initial_solution(care: ScaledCare, what: str) -> Array:
    """Symmetric P~ to rescale and refine: the stable invariant subspace of the (already
    balanced) Hamiltonian, accurate enough to rescale by its diagonal as it is; or, where that
    subspace is not found, scipy's solver (some 10x slower on small problems) refined."""
    p_s = hamiltonian_schur_solution(care)
    if p_s is not None:
        return 0.5 * (p_s + p_s.T)
    try:
        p_s = sla.solve_continuous_are(care.A, care.B, care.Q, care.R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"{what}: no stabilising solution ({exc})") from exc
    return refine(care, 0.5 * (p_s + p_s.T))


def hamiltonian_schur_solution(care: ScaledCare) -> Array | None:
    """P = U21 U11^-1 from the ordered real Schur form of H = [[A, -G], [-Q, -A']] (Laub's
    method), G = B R^-1 B'; None if H has not n stable eigenvalues or U11 is singular.
    Only a starting point: :func:`solve_scaled` refines and accepts it by its backward error."""
    n = care.A.shape[0]
    g = care.B @ solve_r(care.R, care.B.T)
    ham = _hamiltonian(care.A, g, care.Q)
    try:
        u, n_stable = _ordered_schur_vectors(ham)
        if n_stable != n:
            return None
        p_s = np.linalg.solve(u[:n, :n].T, u[n:, :n].T).T
    except (np.linalg.LinAlgError, ValueError):
        return None
    return p_s if np.all(np.isfinite(p_s)) else None


def _balancing_scale(a: Array) -> Array:
    """The diagonal scaling of ``sla.matrix_balance(a, permute=False, separate=True)``
    (LAPACK dgebal, called directly: the same numbers without the wrapper's overhead)."""
    if not np.all(np.isfinite(a)):
        raise ValueError("array must not contain infs or NaNs")
    _, _, _, scale, info = lapack.dgebal(a, scale=1, permute=0)
    if info < 0:
        raise ValueError(f"dgebal: illegal argument {-info}")
    return np.asarray(scale, dtype=float)


@cache
def _gees_lwork(n: int) -> int:
    """dgees's optimal workspace for order n (asked once, as ``sla.schur`` asks each call)."""
    result = lapack.dgees(lambda x, y: None, np.eye(n), lwork=-1)
    return int(result[-2][0])


def _left_half_plane(re: float, im: float) -> bool:
    return re < 0.0


def _ordered_schur_vectors(a: Array) -> tuple[Array, int]:
    """(U, number of stable eigenvalues) of the real Schur form ordered with the stable
    eigenvalues first: ``sla.schur(a, sort="lhp")``'s U and count (LAPACK dgees, called
    directly); LinAlgError where it fails, as there."""
    if not np.all(np.isfinite(a)):
        raise ValueError("array must not contain infs or NaNs")
    n = a.shape[0]
    _, n_stable, _, _, u, _, info = lapack.dgees(
        _left_half_plane, a, lwork=_gees_lwork(n), sort_t=1
    )
    if info != 0:
        raise np.linalg.LinAlgError(f"ordered Schur form not found (dgees info {info})")
    return u, int(n_stable)


def solve_r(r: Array, x: Array) -> Array:
    """R^-1 X; for one input (R 1 x 1) X times 1/R, what LAPACK's dgesv computes there
    (OpenBLAS's triangular solve multiplies by the inverted pivot), without its overhead."""
    if r.shape == (1, 1) and r[0, 0] != 0.0 and np.isfinite(r[0, 0]):
        return x * (1.0 / r[0, 0])
    return np.linalg.solve(r, x)


def _hamiltonian(a: Array, g: Array, q: Array) -> Array:
    """H = [[A, -G], [-Q, -A']] (what np.block builds, without its overhead)."""
    n = a.shape[0]
    ham = np.empty((2 * n, 2 * n))
    ham[:n, :n], ham[:n, n:] = a, -g
    ham[n:, :n], ham[n:, n:] = -q, -a.T
    return ham


def solve_care_scaled(
    A: Array, B: Array, Q: Array, R: Array, what: str = "Riccati equation", max_refine: int = 8
) -> CareSolution:
    """Solve the CARE in well-conditioned coordinates, accept it by its backward error there,
    map it back and certify the closed-loop eigenvalues (stable beyond rounding).

    ``max_refine``: Newton-Kleinman steps at most after the Schur solution (0: none, the
    acceptance test and the certificate unchanged; for callers that need P to within
    :data:`BACKWARD_TOL`, not to the last bit, and retry with refinement on a DesignError)."""
    care, p_s, eta = solve_scaled(scaled_care(A, B, Q, R), what, max_refine)
    if not eta < BACKWARD_TOL:
        raise DesignError(f"{what}: backward error {eta:.3g} exceeds {BACKWARD_TOL:g}")
    p = care.solution_to_original(p_s)
    k = -solve_r(R, B.T @ p)
    a_cl = care.A - care.B @ solve_r(care.R, care.B.T @ p_s)
    poles = certified_poles(a_cl, what, care.omega)
    return CareSolution(p, k, poles, eta, care.t, care.omega)


def refine(care: ScaledCare, p: Array, max_steps: int = 8) -> Array:
    """Newton-Kleinman steps while they lower the backward error (usually one or two)."""
    if max_steps < 1:
        return p
    res = backward_error(care.A, care.B, care.Q, care.R, p)
    for _ in range(max_steps):
        p_new = _newton_step(care.A, care.B, care.Q, care.R, p)
        res_new = backward_error(care.A, care.B, care.Q, care.R, p_new)
        if not res_new < res:
            break
        p, res = p_new, res_new
        if res < UNIT_ROUNDOFF:
            break
    return p


def _newton_step(a: Array, b: Array, q: Array, r: Array, p: Array) -> Array:
    """One Newton-Kleinman step: solve (A + B K)' P+ + P+ (A + B K) + Q + K' R K = 0."""
    k = -solve_r(r, b.T @ p)
    a_cl = a + b @ k
    try:
        p_new = sla.solve_continuous_lyapunov(a_cl.T, -(q + k.T @ r @ k))
    except (np.linalg.LinAlgError, ValueError):
        return p
    return 0.5 * (p_new + p_new.T)


def backward_error(A: Array, B: Array, Q: Array, R: Array, P: Array) -> float:
    """Normwise backward error of P: ||A'P + PA - P G P + Q||_F / (2 ||A|| ||P|| + ||G|| ||P||^2
    + ||Q||) with G = B R^-1 B' (Frobenius norms).

    If it is eta, P solves exactly the CARE with data perturbed by about eta relative (the
    residual is what perturbations of A, G, Q of relative size eta can produce: Ghavimi and
    Laub, IEEE TAC 40(7), 1995).  Meaningful only in coordinates where the four terms are
    of comparable size, which is why it is evaluated after :func:`scaled_care`.
    """
    g = B @ solve_r(R, B.T)
    pa = P @ A
    res = pa + pa.T - P @ g @ P + Q
    n_p = np.linalg.norm(P)
    size = 2.0 * np.linalg.norm(A) * n_p + np.linalg.norm(g) * n_p**2 + np.linalg.norm(Q)
    return float(np.linalg.norm(res) / max(size, 1e-300))


def riccati_residual(A: Array, B: Array, Q: Array, R: Array, P: Array) -> float:
    """Backward error of P for the CARE given in any coordinates: taken after the same
    scaling as :func:`solve_care_scaled` (P mapped there), so it can be compared with
    :data:`BACKWARD_TOL`."""
    care = scaled_care(A, B, Q, R)
    p_s = care.t[:, None] * P * care.t[None, :]
    d = np.diag(p_s)
    factor = pow2(1.0 / np.sqrt(np.maximum(np.abs(d), np.max(np.abs(d)) * 1e-30 + 1e-300)))
    care = care.rescaled(factor)
    p_s = factor[:, None] * p_s * factor[None, :]
    return backward_error(care.A, care.B, care.Q, care.R, p_s)


def certified_poles(a: Array, what: str, omega: float = 1.0) -> NDArray[np.complex128]:
    """Eigenvalues of a (well-scaled) closed loop, each certified stable beyond rounding,
    returned (and reported) times ``omega`` (the time scale a was divided by).

    Rounding perturbs each entry of the closed-loop matrix relatively (forming it takes a few
    flops per entry; another BLAS sums in another order), so each eigenvalue moves, to first
    order, by at most n u kappa_i with the componentwise condition kappa_i = |y_i|' |a| |x_i| /
    |y_i' x_i| (Geurts 1982; left/right eigenvectors y_i, x_i).  Unlike the normwise bound
    kappa ||a||, this one is not blown up by the 7 decades between the fastest and slowest
    poles of the VCO loops.  Certified: Re(lambda_i) + EIG_SAFETY n u kappa_i < 0.
    """
    n = a.shape[0]
    ev, kappa = _eig_condition(np.asarray(a, dtype=float))
    bound = EIG_SAFETY * n * UNIT_ROUNDOFF * kappa
    if not np.all(np.isfinite(ev)) or not np.all(ev.real + bound < 0):
        worst = int(np.argmax(ev.real + bound))
        raise DesignError(
            f"{what}: closed loop not certified stable (eigenvalue {ev[worst] * omega:.4g}, "
            f"rounding could move it by {bound[worst] * omega:.3g})"
        )
    ev = ev * omega
    return ev[np.lexsort((ev.imag, ev.real))]


def _eig_condition(a: Array) -> tuple[NDArray[np.complex128], Array]:
    """Eigenvalues and the componentwise conditions kappa_i = |y_i|' |a| |x_i| / |y_i^H x_i|
    of :func:`certified_poles`, in real arithmetic on dgeev's columns (a pair j, j+1 is
    re +- i im; y^H x = sum (a c + b d) + i (a d - b c)), without forming the complex vectors
    of :func:`eig_left_right`: what they give up to the rounding of those sums (numpy's
    complex product may be fused), a relative ~n u of kappa, which the certificate's
    EIG_SAFETY covers many times over (tests/control/test_riccati_lean.py)."""
    wr, wi, vl, vr = _dgeev(a)
    ml, mr, dots = np.abs(vl), np.abs(vr), np.abs(np.sum(vl * vr, axis=0))
    if np.any(wi):
        j = np.flatnonzero(wi > 0)
        pair = [j, j + 1]
        vl_re, vl_im, vr_re, vr_im = vl[:, j], vl[:, j + 1], vr[:, j], vr[:, j + 1]
        ml[:, pair] = np.abs(vl_re + 1j * vl_im)[:, None, :]
        mr[:, pair] = np.abs(vr_re + 1j * vr_im)[:, None, :]
        re = np.sum(vl_re * vr_re + vl_im * vr_im, axis=0)
        im = np.sum(vl_re * vr_im - vl_im * vr_re, axis=0)
        dots[pair] = np.abs(re + 1j * im)
    kappa = np.einsum("ki,kl,li->i", ml, np.abs(a), mr) / np.maximum(dots, 1e-300)
    return wr + 1j * wi, kappa


def _dgeev(a: Array) -> tuple[Array, Array, Array, Array]:
    """LAPACK dgeev of a finite real matrix: (wr, wi, vl, vr), its real and imaginary
    eigenvalue parts and left, right eigenvector columns (as dgeev packs them)."""
    if not np.all(np.isfinite(a)):
        raise ValueError("array must not contain infs or NaNs")
    wr, wi, vl, vr, info = lapack.dgeev(
        a, compute_vl=1, compute_vr=1, lwork=_geev_lwork(a.shape[0])
    )
    if info != 0:
        raise np.linalg.LinAlgError(f"eigenvalues not found (dgeev info {info})")
    return wr, wi, vl, vr


@cache
def _geev_lwork(n: int) -> int:
    """dgeev's optimal workspace for order n with both eigenvector sets (asked once)."""
    work, info = lapack.dgeev_lwork(n, compute_vl=1, compute_vr=1)
    return max(int(work), 4 * n, 1)


def eig_left_right(a: Array) -> tuple[NDArray[np.complex128], Array, Array]:
    """(eigenvalues, left, right eigenvectors) of a real matrix: ``sla.eig(a, left=True,
    right=True)`` (LAPACK dgeev, called directly; its columns paired into complex
    vectors as scipy pairs them, real vectors where every eigenvalue is real)."""
    a = np.asarray(a, dtype=float)
    wr, wi, vl, vr = _dgeev(a)
    ev = wr + 1j * wi
    if not np.any(wi):
        return ev, vl, vr
    return ev, _paired(wi, vl), _paired(wi, vr)


def _paired(wi: Array, v: Array) -> NDArray[np.complex128]:
    """dgeev's real eigenvector columns as complex vectors: a pair (re, im) in columns
    j, j+1 where wi_j > 0 gives v_j = re + i im, v_j+1 = re - i im."""
    out = v.astype(complex)
    first = np.flatnonzero(wi > 0)
    out[:, first] = v[:, first] + 1j * v[:, first + 1]
    out[:, first + 1] = np.conj(out[:, first])
    return out


# --------------------------------------------------------------------------- one input, lean


def siso_gain_unrefined(A: Array, b: Array, q: Array, r: float, what: str) -> Array:
    """K of ``solve_care_scaled(A, b, diag(q), [[r]], what, max_refine=0)``, the same
    numbers (the same roundings in the same order: every scaling is a power of two, so the
    scaled data are built at once; the same LAPACK calls on the same matrices), for one
    input (b n x 1), diagonal Q and r > 0, with the wrappers' overhead left out; DesignError
    where that raises one, or where a matrix is not finite (there: ValueError)."""
    n = A.shape[0]
    s_u = pow2(1.0 / np.sqrt(np.abs(np.array([r]))))
    b_u = b * s_u
    inv_u = 1.0 / (r * s_u[0] * s_u[0])
    ham = _siso_hamiltonian(A, b_u[:, 0], inv_u, q)
    if not np.isfinite(ham).all():
        raise DesignError(f"{what}: Hamiltonian not finite")
    scale = lapack.dgebal(ham, scale=1, permute=0)[3]
    rho = float(np.max(np.abs(np.linalg.eigvals(ham / scale[:, None] * scale[None, :]))))
    omega = float(pow2(rho)) if rho > 0 else 1.0
    s_t = float(pow2(np.sqrt(omega)))
    t = np.asarray(scale[:n], dtype=float)
    p_s, factor = _siso_schur(A, b, q, r, omega, s_u[0] * s_t, t, what)
    return _siso_accept(A, b, q, r, omega, s_u[0] * s_t, t * factor, p_s, what)


def _siso_hamiltonian(a: Array, b: Array, inv_r: float, q: Array) -> Array:
    """H = [[A, -G], [-diag(q), -A']], G = b (b / r)' (the one-input ``_hamiltonian``)."""
    n = a.shape[0]
    ham = np.zeros((2 * n, 2 * n))
    ham[:n, :n], ham[:n, n:] = a, -np.outer(b, b * inv_r)
    ham[n:, n:] = -a.T
    ham[range(n, 2 * n), range(n)] = -q
    return ham


def _scaled_parts(
    A: Array, b: Array, q: Array, r: float, omega: float, s_u: float, t: Array
) -> tuple[Array, Array, Array, float]:
    """(A~, b~, diag Q~, R~) of the CARE with tau = omega t, u = s_u v, x = T z (powers of
    two: the numbers of ``scaled_care`` and ``ScaledCare.rescaled``)."""
    ti = 1.0 / t
    a_s = ti[:, None] * (A / omega) * t[None, :]
    b_s = ti * (b[:, 0] * s_u / omega)
    return a_s, b_s, t * (q / omega) * t, (s_u * r * s_u) / omega


def _siso_schur(
    A: Array, b: Array, q: Array, r: float, omega: float, s_u: float, t: Array, what: str
) -> tuple[Array, Array]:
    """``solve_scaled``'s Schur solution (symmetrised) and its diagonal rescaling factor."""
    n = A.shape[0]
    a_s, b_s, q_s, r_s = _scaled_parts(A, b, q, r, omega, s_u, t)
    ham = _siso_hamiltonian(a_s, b_s, 1.0 / r_s, q_s)
    _, n_stable, _, _, u, _, info = lapack.dgees(
        _left_half_plane, ham, lwork=_gees_lwork(2 * n), sort_t=1
    )
    p_s = None
    if info == 0 and n_stable == n:
        try:
            p_s = np.linalg.solve(u[:n, :n].T, u[n:, :n].T).T
        except np.linalg.LinAlgError:
            p_s = None
    if p_s is None or not np.isfinite(p_s).all():
        raise DesignError(f"{what}: no Schur solution (unrefined path)")
    p_s = 0.5 * (p_s + p_s.T)
    d = np.diag(p_s)
    floor = np.max(np.abs(d)) * 1e-30 + 1e-300
    factor = pow2(1.0 / np.sqrt(np.maximum(np.abs(d), floor)))
    return factor[:, None] * p_s * factor[None, :], factor


def _siso_accept(
    A: Array, b: Array, q: Array, r: float, omega: float, s_u: float, t: Array,
    p_s: Array, what: str,
) -> Array:  # fmt: skip
    """``solve_care_scaled``'s acceptance: backward error, K, the certified closed loop."""
    a_s, b_s, q_s, r_s = _scaled_parts(A, b, q, r, omega, s_u, t)
    bc = b_s[:, None]
    eta = backward_error(a_s, bc, np.diag(q_s), np.array([[r_s]]), p_s)
    if not eta < BACKWARD_TOL:
        raise DesignError(f"{what}: backward error {eta:.3g} exceeds {BACKWARD_TOL:g}")
    ti = 1.0 / t
    p = ti[:, None] * p_s * ti[None, :]
    p = 0.5 * (p + p.T)
    k = -((b.T @ p) * (1.0 / r))
    a_cl = a_s - bc @ ((bc.T @ p_s) * (1.0 / r_s))
    certified_poles(a_cl, what, omega)
    return k
