"""Mixed H2/H-infinity output-feedback synthesis by LMIs, made a function of its inputs.

The LMIs are the change-of-variables formulation with one common Lyapunov matrix (Scherer,
Gahinet, Chilali, "Multiobjective output-feedback control via LMI optimization", IEEE TAC
42(7), 1997).  With the closed-loop Lyapunov matrix P = [[X, N], [N', *]], P^-1 = [[Y, M],
[M', *]] and the controller variables

    A^ = N Ak M' + N Bk Cy Y + X Bu Ck M' + X (A + Bu Dk Cy) Y,
    B^ = N Bk + X Bu Dk,   C^ = Ck M' + Dk Cy Y,   D^ = Dk,

the bounded-real and the H2 Lyapunov inequalities of the closed loop are affine in
x = (X, Y, A^, B^, C^, D^, Q): every constraint reads F_i(x) = F_i0 + sum_k x_k F_ik > 0.
The plant must have Dyu = 0 (lmi.absorb_dyu restores it) and no direct feedthrough from w
into the H2 channel.

Why two stages.  The optimum of (2.38) on the design plant is flat: ||T_z2w||_2 is set by
the VCO mode, where the H-infinity constraint is active, and nothing in either channel sees
the controller far below it.  The optimal face of the LMI therefore holds controllers whose
in-band damping differs by 10 dB at the same bound (1e-9 relative), and an interior-point
solver stops somewhere on it, at a point that moves with the last bits of its arithmetic
(0.4 dB on the RCO for 1e-13 relative changes of m0, ..., kv; -11.25 dB here, -11.33 dB on
another CPU).  Stage 1 computes the optimal bound nu*^2 (a well-conditioned number); stage 2
returns the analytic centre of {x : F_i(x) > 0, tr Q <= (1 + CENTER_DELTA) nu*^2}, the unique
minimiser of the strictly convex barrier -sum log det F_i(x) - log((1 + delta) nu*^2 - tr Q),
found by damped Newton steps from the stage-1 point.  The centre depends on the data only
(not on the solver's path or on which conforming solver produced nu*), keeps every LMI
strictly satisfied (a well-conditioned N = I - X Y) and is computed to the last digits the
controller needs (Newton decrement^2 <= CENTER_TOL).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from numpy.typing import NDArray

from vco_cosim.control.lmi import GeneralizedPlant, StateSpace
from vco_cosim.errors import DesignError

Array = NDArray[np.float64]

#: Strictness margin of the stage-1 LMIs (F >= EPS I for the strict ones), in the scaled
#: plant's units (entries ~1).  Stage 2 must start strictly inside; at the optimum the
#: solver sits on the shifted boundary to within its feasibility tolerance (1e-8), so EPS =
#: 100 x that tolerance keeps the start point's smallest eigenvalue >= ~0.99 EPS.  It moves
#: nu* by ~1e-6 relative, i.e. the stage-2 set by 1e-3 of its slack (< 1e-4 dB on the RCO).
EPS = 1e-6
#: Bound on X and Y (scaled coordinates): keeps the LMI set bounded, so its centre exists.
BOUND = 1e4
#: Relative slack of the H2 bound in stage 2: tr Q <= (1 + delta) nu*^2, i.e. the bound
#: gives up at most delta / 2 = 0.05 %.  Derivation: delta must exceed the stage-1 solver's
#: relative accuracy of nu*^2 (gap tolerance 1e-8) by decades, so that accuracy moves the
#: set by <= 1e-5 of its extent (the perturbation tests: < 1e-5 dB); and the barrier must
#: be well conditioned: at delta = 1e-4 Newton needs ~120 steps, at 1e-3 ~40 (quadratic).
CENTER_DELTA = 1e-3
#: Accepted squared Newton decrement at the centre: for a self-concordant barrier the
#: distance to the true centre in its own local norm is then <= 1e-6 (lambda / (1 - lambda)),
#: far below anything the controller or its closed loop can show.
CENTER_TOL = 1e-12
#: Newton steps allowed before the centre is declared not found.
CENTER_MAX_STEPS = 200
#: Conic solvers tried for stage 1, in order.  SCS (first-order) does not reach this LMI:
#: ~10-25 s, "optimal_inaccurate", nu*^2 = 0.02-0.12 against 0.41, its point violating the
#: LMIs by 3-9 -- refused by the strict-feasibility check, never used.
SOLVERS: tuple[str, ...] = ("CLARABEL", "SCS")


@dataclass(frozen=True)
class _Layout:
    """Where X, Y (symmetric n), A^ (n x n), B^ (n x ny), C^ (nu x n), D^ (nu x ny, unless
    strictly proper) and Q (symmetric nz2) sit in the variable vector x."""

    n: int
    nu: int
    ny: int
    nz2: int
    proper: bool

    @property
    def parts(self) -> list[tuple[str, tuple[int, int], bool]]:
        n, nu, ny = self.n, self.nu, self.ny
        out = [("x", (n, n), True), ("y", (n, n), True), ("ah", (n, n), False)]
        out += [("bh", (n, ny), False), ("ch", (nu, n), False)]
        if self.proper:
            out.append(("dh", (nu, ny), False))
        return [*out, ("q", (self.nz2, self.nz2), True)]

    @property
    def size(self) -> int:
        return sum(s[0] * (s[0] + 1) // 2 if sym else s[0] * s[1] for _, s, sym in self.parts)

    def unpack(self, v: Array) -> dict[str, Array]:
        out, i = {}, 0
        for name, shape, sym in self.parts:
            if sym:
                m = shape[0]
                k = m * (m + 1) // 2
                mat = np.zeros(shape)
                mat[np.triu_indices(m)] = v[i : i + k]
                out[name] = mat + np.triu(mat, 1).T
            else:
                k = shape[0] * shape[1]
                out[name] = v[i : i + k].reshape(shape)
            i += k
        if not self.proper:
            out["dh"] = np.zeros((self.nu, self.ny))
        return out

    def pack(self, values: dict[str, Array]) -> Array:
        segs = []
        for name, _, sym in self.parts:
            m = np.asarray(values[name], dtype=float)
            segs.append(m[np.triu_indices(m.shape[0])] if sym else m.ravel())
        return np.concatenate(segs)


@dataclass(frozen=True)
class _Problem:
    """The LMIs F_i(x) = F_i0 + sum_k x_k F_ik > 0 of one synthesis, and its objective tr Q."""

    layout: _Layout
    f0: list[Array]
    fk: list[Array]  # per constraint: (m, s, s)
    margins: list[float]  # stage 1 asks F_i >= margin_i I
    objective: Array  # c with tr Q = c' x

    def matrices(self, x: Array) -> list[Array]:
        return [f0 + np.tensordot(x, fk, axes=1) for f0, fk in zip(self.f0, self.fk, strict=True)]


def _blocks(g: GeneralizedPlant, d: dict[str, Array], rows: list[int]):
    """The transformed closed-loop matrices (A, B, C, D) of the change of variables."""
    a, bw, bu, cy, dyw = g.A, g.Bw, g.Bu, g.Cy, g.Dyw
    cz, dzw, dzu = g.Cz[rows], g.Dzw[rows], g.Dzu[rows]
    x, y, ah, bh, ch, dh = (d[k] for k in ("x", "y", "ah", "bh", "ch", "dh"))
    acal = np.block([[a @ y + bu @ ch, a + bu @ dh @ cy], [ah, x @ a + bh @ cy]])
    bcal = np.vstack([bw + bu @ dh @ dyw, x @ bw + bh @ dyw])
    ccal = np.hstack([cz @ y + dzu @ ch, cz + dzu @ dh @ cy])
    return acal, bcal, ccal, dzw + dzu @ dh @ dyw


def _constraints(
    g: GeneralizedPlant, d: dict[str, Array], rows_2: list[int], rows_inf: list[int], gamma: float
) -> list[Array]:
    """[-M_inf, -M_2, [[Q, C],[C', L]], L, bound - X, bound - Y] (all > 0), L = [[Y, I], [I, X]]."""
    n, nw = g.n, g.Bw.shape[1]
    a, b, c, dd = _blocks(g, d, rows_inf)
    m_inf = np.block(
        [
            [a + a.T, b, c.T],
            [b.T, -gamma * np.eye(nw), dd.T],
            [c, dd, -gamma * np.eye(len(rows_inf))],
        ]
    )
    a2, b2, c2, _ = _blocks(g, d, rows_2)
    m_2 = np.block([[a2 + a2.T, b2], [b2.T, -np.eye(nw)]])
    lyap = np.block([[d["y"], np.eye(n)], [np.eye(n), d["x"]]])
    return [
        -m_inf,
        -m_2,
        np.block([[d["q"], c2], [c2.T, lyap]]),
        lyap,
        BOUND * np.eye(n) - d["x"],
        BOUND * np.eye(n) - d["y"],
    ]


def _problem(
    g: GeneralizedPlant, rows_2: list[int], rows_inf: list[int], gamma: float, proper: bool
) -> _Problem:
    """The affine maps F_i(x), read off by evaluating the LMIs at 0 and at unit vectors."""
    lay = _Layout(g.n, g.Bu.shape[1], g.Cy.shape[0], len(rows_2), proper)
    zero = lay.unpack(np.zeros(lay.size))
    f0 = _constraints(g, zero, rows_2, rows_inf, gamma)
    cols: list[list[Array]] = [[] for _ in f0]
    objective = np.zeros(lay.size)
    for k in range(lay.size):
        e = np.zeros(lay.size)
        e[k] = 1.0
        dk = lay.unpack(e)
        fks = _constraints(g, dk, rows_2, rows_inf, gamma)
        for i, (fi, f0i) in enumerate(zip(fks, f0, strict=True)):
            cols[i].append(fi - f0i)
        objective[k] = np.trace(dk["q"])
        if np.any(_blocks(g, dk, rows_2)[3] != _blocks(g, zero, rows_2)[3]):
            raise DesignError("H2 channel: the controller's feedthrough reaches it from w")
    if np.any(_blocks(g, zero, rows_2)[3] != 0):
        raise DesignError("H2 channel has a direct feedthrough from w: its H2 norm is infinite")
    fk = [np.array(c) for c in cols]
    margins = [EPS, EPS, 0.0, EPS, EPS * BOUND, EPS * BOUND]
    return _Problem(lay, f0, fk, margins, objective)


def mixed_synthesis(
    g: GeneralizedPlant,
    rows_2: list[int],
    rows_inf: list[int],
    gamma: float,
    *,
    strictly_proper: bool = False,
) -> tuple[StateSpace, float, float]:
    """min ||T_z2w||_2 s.t. ||T_zinf w||_inf < gamma, common Lyapunov matrix (SGC 1997):
    the analytic centre of the (1 + CENTER_DELTA)-optimal set (module docstring).

    Returns (K, nu_star, nu_centre): the controller of the centre (scaled coordinates), the
    LMI's optimal H2 bound and the centre's bound sqrt(tr Q) (<= sqrt(1 + delta) nu_star).
    """
    what = f"mixed H2/H-infinity synthesis with gamma = {gamma:g}"
    prob = _problem(g, rows_2, rows_inf, gamma, not strictly_proper)
    nu2, x1 = _optimum(prob, what)
    x0 = _interior_start(prob, x1, (1.0 + CENTER_DELTA) * nu2, what)
    x = analytic_center(prob, x0, (1.0 + CENTER_DELTA) * nu2, what)
    d = prob.layout.unpack(x)
    return _controller(g, d), float(np.sqrt(nu2)), float(np.sqrt(prob.objective @ x))


def _optimum(prob: _Problem, what: str) -> tuple[float, Array]:
    """Stage 1: min tr Q over the LMIs (strict ones with margin EPS): (nu*^2, its point)."""
    x = cp.Variable(prob.layout.size)
    cons = []
    for f0, fk, margin in zip(prob.f0, prob.fk, prob.margins, strict=True):
        expr = f0 + sum(x[k] * fk[k] for k in range(fk.shape[0]))
        cons.append(0.5 * (expr + expr.T) >> margin * np.eye(f0.shape[0]))
    problem = cp.Problem(cp.Minimize(prob.objective @ x), cons)
    status = _solve(problem)
    if x.value is None or status not in ("optimal", "optimal_inaccurate"):
        raise DesignError(f"{what}: the LMI is infeasible (solver status {status!r})")
    return float(prob.objective @ x.value), np.asarray(x.value, dtype=float)


def _solve(problem: cp.Problem) -> str:
    """Clarabel, then SCS: the status of the first that returns a point.  "optimal_inaccurate"
    is passed on (with cvxpy's warning silenced): the point is verified by _interior_start,
    which is what caught Clarabel 0.11 reporting an infeasible LMI as "optimal_inaccurate"."""
    status = "solver_error"
    for solver in SOLVERS:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=solver)
        except cp.error.SolverError:
            continue
        status = str(problem.status)
        if status in ("optimal", "optimal_inaccurate"):
            return status
    return status


def _interior_start(prob: _Problem, x1: Array, nu2_max: float, what: str) -> Array:
    """The stage-1 point with Q raised into the interior (tr Q halfway to nu2_max); it must
    satisfy every LMI strictly -- a solver point that does not (an infeasible problem
    reported "optimal_inaccurate") is refused here."""
    lay = prob.layout
    d = lay.unpack(x1)
    q = d["q"]
    tr = float(np.trace(q))
    raise_by = 0.5 * (nu2_max - tr) / lay.nz2
    d["q"] = q + max(raise_by, 0.0) * np.eye(lay.nz2)
    x0 = lay.pack(d)
    worst = min(float(np.linalg.eigvalsh(0.5 * (f + f.T))[0]) for f in prob.matrices(x0))
    if not (worst > 0 and prob.objective @ x0 < nu2_max):
        raise DesignError(
            f"{what}: the LMI is infeasible (the solver's point violates it by {-worst:.3g})"
        )
    return x0


def analytic_center(prob: _Problem, x0: Array, nu2_max: float, what: str) -> Array:
    """Damped Newton on phi(x) = -sum log det F_i(x) - log(nu2_max - tr Q) from x0 (strictly
    feasible).  Steps 1/(1 + lambda) while the decrement lambda >= 0.3 (they keep x strictly
    feasible for a self-concordant phi), full steps after; the Hessian is solved after
    Jacobi scaling by its eigen-decomposition."""
    x = x0.copy()
    fx = _barrier(prob, x, nu2_max)
    for _ in range(CENTER_MAX_STEPS):
        grad, hess = _derivatives(prob, x, nu2_max)
        step = _newton_direction(grad, hess)
        lam2 = float(-grad @ step)
        if lam2 <= CENTER_TOL:
            return x
        t = 1.0 if lam2 < 0.09 else 1.0 / (1.0 + np.sqrt(lam2))
        while True:
            x_new = x + t * step
            f_new = _barrier(prob, x_new, nu2_max)
            if f_new <= fx + 0.25 * t * float(grad @ step):
                break
            t *= 0.5
            if t < 1e-3:
                return x if lam2 < 1e3 * CENTER_TOL else _no_centre(what, lam2)
        x, fx = x_new, f_new
    return _no_centre(what, lam2)


def _no_centre(what: str, lam2: float) -> Array:
    raise DesignError(
        f"{what}: the analytic centre was not reached (Newton decrement^2 {lam2:.3g})"
    )


def _barrier(prob: _Problem, x: Array, nu2_max: float) -> float:
    slack = nu2_max - float(prob.objective @ x)
    if not slack > 0:
        return np.inf
    total = -np.log(slack)
    for f in prob.matrices(x):
        try:
            chol = np.linalg.cholesky(0.5 * (f + f.T))
        except np.linalg.LinAlgError:
            return np.inf
        total -= 2.0 * float(np.sum(np.log(np.diag(chol))))
    return total


def _derivatives(prob: _Problem, x: Array, nu2_max: float) -> tuple[Array, Array]:
    """Gradient and Hessian of the barrier: -tr(F^-1 F_k), tr(F^-1 F_k F^-1 F_l) (+ the
    objective slack's terms)."""
    c = prob.objective
    slack = nu2_max - float(c @ x)
    grad = c / slack
    hess = np.outer(c, c) / slack**2
    for f, fk in zip(prob.matrices(x), prob.fk, strict=True):
        fi = np.linalg.inv(0.5 * (f + f.T))
        g_k = np.einsum("ab,kbc->kac", fi, fk)
        grad -= np.einsum("kii->k", g_k)
        hess += np.einsum("kab,lba->kl", g_k, g_k)
    return grad, hess


def _newton_direction(grad: Array, hess: Array) -> Array:
    scale = 1.0 / np.sqrt(np.maximum(np.diag(hess), 1e-300))
    w, v = np.linalg.eigh(scale[:, None] * hess * scale[None, :])
    w = np.maximum(w, w[-1] * 1e-15)
    return -scale * (v @ ((v.T @ (scale * grad)) / w))


def _controller(g: GeneralizedPlant, d: dict[str, Array]) -> StateSpace:
    """Recover (Ak, Bk, Ck, Dk) from the LMI variables with M = I, N = I - X Y."""
    x, y, ah, bh, ch, dk = (d[k] for k in ("x", "y", "ah", "bh", "ch", "dh"))
    n_mat = np.eye(g.n) - x @ y
    ck = ch - dk @ g.Cy @ y
    bk = np.linalg.solve(n_mat, bh - x @ g.Bu @ dk)
    rest = ah - n_mat @ bk @ g.Cy @ y - x @ g.Bu @ ck - x @ (g.A + g.Bu @ dk @ g.Cy) @ y
    ak = np.linalg.solve(n_mat, rest)
    return StateSpace(ak, bk, ck, dk)
