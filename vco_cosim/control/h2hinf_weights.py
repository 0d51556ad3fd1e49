"""Synthesis kernel of kind "h2hinf": a frozen copy of the mixed H2/H-infinity LMIs.

Copied on 2026-12-12 from ``vco_cosim.control.lmi`` (which is being reworked for the
H-infinity designs) so that the mixed design (2.38) does not move while lmi.py does:
``StateSpace``/``GeneralizedPlant`` containers, the time-scaling/state-balancing of the
plant (``scale_plant``), the common-Lyapunov change-of-variables LMIs of Scherer,
Gahinet & Chilali, "Multiobjective output-feedback control via LMI optimization",
IEEE TAC 42(7), 1997 (``mixed_synthesis``), the restoration of a nonzero Dyu
(``absorb_dyu``), the ZOH discretisation and the sampled design-plant loop check. The
independent norm checks (``h2_norm``, ``hinf_norm``, ``lft_gains``) stay in lmi.py.

With the closed-loop Lyapunov matrix P = [[X, N], [N', *]], P^-1 = [[Y, M], [M', *]] and

    A^ = N Ak M' + N Bk Cy Y + X Bu Ck M' + X (A + Bu Dk Cy) Y,
    B^ = N Bk + X Bu Dk,   C^ = Ck M' + Dk Cy Y,   D^ = Dk,

the congruence diag([[Y, I], [M', 0]], I, I) turns the bounded-real and the H2 Lyapunov
inequalities into LMIs in (X, Y, A^, B^, C^, D^). The H2 channel must have zero
closed-loop feedthrough; the plant must have Dyu = 0 during synthesis.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cvxpy as cp
import numpy as np
import scipy.linalg as sla
import scipy.signal as ss
from numpy.typing import NDArray

from vco_cosim.errors import DesignError

Array = NDArray[np.float64]


@dataclass(frozen=True)
class StateSpace:
    """Continuous-time x' = A x + B u, y = C x + D u."""

    A: Array
    B: Array
    C: Array
    D: Array

    def freqresp(self, omega: Array) -> NDArray[np.complex128]:
        """Frequency response G(j w), shape (len(omega), ny, nu)."""
        n = self.A.shape[0]
        out = np.empty((len(omega), self.C.shape[0], self.B.shape[1]), complex)
        for i, w in enumerate(omega):
            out[i] = self.C @ np.linalg.solve(1j * w * np.eye(n) - self.A, self.B) + self.D
        return out

    @property
    def poles(self) -> NDArray[np.complex128]:
        return np.linalg.eigvals(self.A)


@dataclass(frozen=True)
class GeneralizedPlant:
    """x' = A x + Bw w + Bu u;  z = Cz x + Dzw w + Dzu u;  y = Cy x + Dyw w + Dyu u."""

    A: Array
    Bw: Array
    Bu: Array
    Cz: Array
    Dzw: Array
    Dzu: Array
    Cy: Array
    Dyw: Array
    Dyu: Array

    @property
    def n(self) -> int:
        return int(self.A.shape[0])

    def closed_loop(self, k: StateSpace) -> StateSpace:
        """Lower LFT F_l(G, K) from w to z, with the algebraic loop through Dyu solved."""
        e = np.linalg.inv(np.eye(k.D.shape[0]) - k.D @ self.Dyu)
        # u = E (Ck xi + Dk Cy x + Dk Dyw w);  y = Cy x + Dyw w + Dyu u
        ux, uk, uw = e @ k.D @ self.Cy, e @ k.C, e @ k.D @ self.Dyw
        yx, yk, yw = self.Cy + self.Dyu @ ux, self.Dyu @ uk, self.Dyw + self.Dyu @ uw
        a = np.block([[self.A + self.Bu @ ux, self.Bu @ uk], [k.B @ yx, k.A + k.B @ yk]])
        b = np.vstack([self.Bw + self.Bu @ uw, k.B @ yw])
        c = np.hstack([self.Cz + self.Dzu @ ux, self.Dzu @ uk])
        d = self.Dzw + self.Dzu @ uw
        return StateSpace(a, b, c, d)

    def rows(self, idx: list[int]) -> GeneralizedPlant:
        """The same plant keeping only the performance outputs z[idx]."""
        return replace(self, Cz=self.Cz[idx], Dzw=self.Dzw[idx], Dzu=self.Dzu[idx])


@dataclass(frozen=True)
class Scaling:
    """t = tau / omega, x = Tx xs, w = sw ws, u = su us, z = sz zs, y = sy ys (diagonals)."""

    omega: float
    tx: Array
    sw: Array
    su: Array
    sz: Array
    sy: Array


def scale_plant(
    g: GeneralizedPlant, omega: float, sw: Array, sz: Array
) -> tuple[GeneralizedPlant, Scaling]:
    """Time-scale by omega, balance the states (scipy matrix_balance), unit-norm u and y rows.

    The disturbance and performance scalings sw, sz are chosen by the caller because they
    change the norms (||Ts|| = ||diag(1/sz) T diag(sw)||, H2 additionally / sqrt(omega)).
    """
    a = g.A / omega
    _, (tx, _) = sla.matrix_balance(a, permute=False, separate=True)
    t, ti = np.diag(tx), np.diag(1.0 / tx)
    bu0 = ti @ g.Bu / omega
    su = 1.0 / np.maximum(np.linalg.norm(bu0, axis=0), 1e-300)
    cy0 = np.hstack([g.Cy @ t, g.Dyw * sw, g.Dyu * su])
    sy = np.maximum(np.linalg.norm(cy0, axis=1), 1e-300)
    isz, isy = np.diag(1.0 / sz), np.diag(1.0 / sy)
    gs = GeneralizedPlant(
        A=ti @ a @ t,
        Bw=ti @ g.Bw * sw / omega,
        Bu=bu0 * su,
        Cz=isz @ g.Cz @ t,
        Dzw=isz @ g.Dzw * sw,
        Dzu=isz @ g.Dzu * su,
        Cy=isy @ g.Cy @ t,
        Dyw=isy @ g.Dyw * sw,
        Dyu=isy @ g.Dyu * su,
    )
    return gs, Scaling(float(omega), tx, np.asarray(sw, float), su, np.asarray(sz, float), sy)


def unscale_controller(k: StateSpace, s: Scaling) -> StateSpace:
    """Map a controller designed for the scaled plant back to original time and signals."""
    isy = np.diag(1.0 / s.sy)
    su = np.diag(s.su)
    return StateSpace(s.omega * k.A, s.omega * k.B @ isy, su @ k.C, su @ k.D @ isy)


def absorb_dyu(k: StateSpace, dyu: Array) -> StateSpace:
    """Controller K for y from K~ designed on y~ = y - Dyu u:  K = (I + K~ Dyu)^-1 K~."""
    e = np.linalg.inv(np.eye(k.D.shape[0]) + k.D @ dyu)
    a = k.A - k.B @ dyu @ e @ k.C
    b = k.B - k.B @ dyu @ e @ k.D
    return StateSpace(a, b, e @ k.C, e @ k.D)


def _sym(m: cp.Expression) -> cp.Expression:
    return 0.5 * (m + m.T)


@dataclass
class _Vars:
    x: cp.Variable
    y: cp.Variable
    ah: cp.Variable
    bh: cp.Variable
    ch: cp.Variable
    dh: cp.Variable | np.ndarray


def _variables(g: GeneralizedPlant, strictly_proper: bool) -> _Vars:
    n, nu, ny = g.n, g.Bu.shape[1], g.Cy.shape[0]
    dh = np.zeros((nu, ny)) if strictly_proper else cp.Variable((nu, ny))
    return _Vars(
        cp.Variable((n, n), symmetric=True),
        cp.Variable((n, n), symmetric=True),
        cp.Variable((n, n)),
        cp.Variable((n, ny)),
        cp.Variable((nu, n)),
        dh,
    )


def _blocks(g: GeneralizedPlant, v: _Vars, rows: list[int]):
    """The transformed closed-loop matrices (A, B, C, D) of the change of variables."""
    a, bw, bu, cy, dyw = g.A, g.Bw, g.Bu, g.Cy, g.Dyw
    cz, dzw, dzu = g.Cz[rows], g.Dzw[rows], g.Dzu[rows]
    acal = cp.bmat([[a @ v.y + bu @ v.ch, a + bu @ v.dh @ cy], [v.ah, v.x @ a + v.bh @ cy]])
    bcal = cp.vstack([bw + bu @ v.dh @ dyw, v.x @ bw + v.bh @ dyw])
    ccal = cp.hstack([cz @ v.y + dzu @ v.ch, cz + dzu @ v.dh @ cy])
    dcal = dzw + dzu @ v.dh @ dyw
    return acal, bcal, ccal, dcal


def _hinf_lmi(g: GeneralizedPlant, v: _Vars, rows: list[int], gamma, eps: float):
    acal, bcal, ccal, dcal = _blocks(g, v, rows)
    nw, nz = g.Bw.shape[1], len(rows)
    m = cp.bmat(
        [
            [acal + acal.T, bcal, ccal.T],
            [bcal.T, -gamma * np.eye(nw), dcal.T],
            [ccal, dcal, -gamma * np.eye(nz)],
        ]
    )
    return _sym(m) << -eps * np.eye(m.shape[0])


def _h2_lmis(g: GeneralizedPlant, v: _Vars, rows: list[int], eps: float):
    acal, bcal, ccal, dcal = _blocks(g, v, rows)
    nw, nz, n = g.Bw.shape[1], len(rows), g.n
    q = cp.Variable((nz, nz), symmetric=True)
    m1 = cp.bmat([[acal + acal.T, bcal], [bcal.T, -np.eye(nw)]])
    m2 = cp.bmat([[q, ccal], [ccal.T, _lyap(v, n)]])
    cons = [_sym(m1) << -eps * np.eye(m1.shape[0]), _sym(m2) >> 0]
    if isinstance(dcal, cp.Expression):
        cons.append(dcal == 0)
    elif np.any(np.asarray(dcal) != 0):
        raise DesignError("H2 channel has a direct feedthrough from w: its H2 norm is infinite")
    return cons, cp.trace(q)


def _lyap(v: _Vars, n: int) -> cp.Expression:
    return cp.bmat([[v.y, np.eye(n)], [np.eye(n), v.x]])


def _common(v: _Vars, n: int, eps: float, bound: float) -> list:
    """[[Y, I], [I, X]] > 0 and a bound on X, Y that keeps the controller well conditioned."""
    lyap = _lyap(v, n)
    return [_sym(lyap) >> eps * np.eye(2 * n), v.x << bound * np.eye(n), v.y << bound * np.eye(n)]


def _solve(prob: cp.Problem, what: str) -> None:
    for solver in ("CLARABEL", "SCS"):
        try:
            prob.solve(solver=solver)
        except cp.error.SolverError:
            continue
        if prob.status in ("optimal", "optimal_inaccurate"):
            return
    raise DesignError(f"{what}: the LMI is infeasible (solver status {prob.status!r})")


def _controller(g: GeneralizedPlant, v: _Vars) -> StateSpace:
    """Recover (Ak, Bk, Ck, Dk) from the LMI variables with M = I, N = I - X Y."""
    x, y, ah, bh, ch = (np.asarray(t.value) for t in (v.x, v.y, v.ah, v.bh, v.ch))
    dk = np.asarray(v.dh.value) if isinstance(v.dh, cp.Variable) else v.dh
    x, y = 0.5 * (x + x.T), 0.5 * (y + y.T)
    n_mat = np.eye(g.n) - x @ y
    ck = ch - dk @ g.Cy @ y
    bk = np.linalg.solve(n_mat, bh - x @ g.Bu @ dk)
    rest = ah - n_mat @ bk @ g.Cy @ y - x @ g.Bu @ ck - x @ (g.A + g.Bu @ dk @ g.Cy) @ y
    ak = np.linalg.solve(n_mat, rest)
    return StateSpace(ak, bk, ck, dk)


def mixed_synthesis(
    g: GeneralizedPlant,
    rows_2: list[int],
    rows_inf: list[int],
    gamma: float,
    *,
    eps: float = 1e-7,
    bound: float = 1e4,
    strictly_proper: bool = False,
) -> tuple[StateSpace, float]:
    """min ||T_z2w||_2 s.t. ||T_zinf w||_inf < gamma, common Lyapunov matrix (SGC 1997).

    Returns (K, nu) with nu the LMI's upper bound on ||T_z2w||_2 (scaled coordinates).
    """
    v = _variables(g, strictly_proper)
    h2_cons, obj = _h2_lmis(g, v, rows_2, eps)
    cons = [_hinf_lmi(g, v, rows_inf, gamma, eps), *h2_cons, *_common(v, g.n, eps, bound)]
    prob = cp.Problem(cp.Minimize(obj), cons)
    _solve(prob, f"mixed H2/H-infinity synthesis with gamma = {gamma:g}")
    return _controller(g, v), float(np.sqrt(max(obj.value, 0.0)))


def zoh(k: StateSpace, ts: float) -> StateSpace:
    """Step-invariant (ZOH) discretisation of a continuous controller (lqr.py's "zoh").

    Chosen over Tustin because the H-infinity controllers have poles at 1e6-1e11 rad/s:
    Tustin maps them onto z ~ -1 (a marginal Nyquist mode; #3.2's sampled rig loop then has
    spectral radius 1.015), ZOH maps them to z ~ 0.
    """
    ad, bd, cd, dd, _ = ss.cont2discrete((k.A, k.B, k.C, k.D), ts, "zoh")
    return StateSpace(*(np.asarray(m, dtype=float) for m in (ad, bd, cd, dd)))


def sampled_loop_radius(
    a: Array, b: Array, c: Array, du: float, kd: StateSpace, ts: float
) -> float:
    """Spectral radius of a ZOH-sampled plant (x' = A x + b u, y = c x + du u) in the loop.

    Project contract: y_k = c x_k + du u_{k-1}; u_k = Ck xi_k + Dk y_k, held on [t_k, t_k+1).
    """
    n = a.shape[0]
    blk = np.zeros((n + 1, n + 1))
    blk[:n, :n], blk[:n, n:] = a, b
    e = sla.expm(blk * ts)
    ad, bd = e[:n, :n], e[:n, n:]
    cy = np.hstack([c, [[du]]])  # y_k from [x_k, u_{k-1}]
    ap = np.block([[ad, np.zeros((n, 1))], [np.zeros((1, n + 1))]])
    bp = np.vstack([bd, [[1.0]]])
    acl = np.block([[ap + bp @ kd.D @ cy, bp @ kd.C], [kd.B @ cy, kd.A]])
    return float(np.max(np.abs(np.linalg.eigvals(acl))))
