"""Generalized plants, plant scaling, closed-loop norms and margins of the H-infinity designs.

The raw VCO plant is far too badly scaled for a synthesis (entries ~1e11, modes at 21 Hz and
42 kHz), so every synthesis (SB10AD in hinf.py, the LMIs of synthesis.py) runs on
:func:`scale_plant`'s output (time scaling, diagonal state balancing, signal scaling); the
controller is mapped back with :func:`unscale_controller` and all norms are re-checked in
the original coordinates (:func:`h2_norm`, :func:`hinf_norm` on the LFT of the plant and
controller frequency responses, :func:`certified_stable_poles`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from vco_cosim.control.discrete import zoh as discrete_zoh
from vco_cosim.control.riccati import certified_poles, pow2

Array = NDArray[np.float64]

#: Accepted excess of a verified H-infinity norm (:func:`hinf_norm`) over the level a
#: synthesis guarantees, relative.  The sweep evaluates |T(j w)| from the plant's and the
#: controller's frequency responses (:func:`lft_frf`) with relative error ~ n u cond(j w I -
#: A) <= 1e-13 for the design plants here, and locates the peak to 1e-9 in log w (a peak
#: error of order 1e-18); 1e-9 leaves a 1e4 margin over both and is far below any gamma
#: margin a design has (the verified norms sit >= 3e-4 below their gamma).
HINF_RTOL = 1e-9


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


def certified_stable_poles(a: Array, what: str) -> NDArray[np.complex128]:
    """Eigenvalues of a closed loop in original units, certified stable beyond rounding:
    balanced and time-scaled by powers of two (an exact similarity), then
    riccati.certified_poles.  A loop whose slow poles sit closer to the imaginary axis than
    rounding can move them in its own time scale (e.g. 7 decades between its fastest and
    slowest pole with a nearly defective pair) is refused (DesignError)."""
    ab, _ = sla.matrix_balance(a, permute=False, separate=True)
    rho = float(np.max(np.abs(np.linalg.eigvals(ab)))) if a.size else 1.0
    omega = float(pow2(rho)) if rho > 0 else 1.0
    return certified_poles(ab / omega, what, omega)


def h2_norm(sys: StateSpace) -> float:
    """||G||_2 from the controllability Gramian; inf for unstable or nonzero D."""
    if np.max(sys.poles.real) >= 0 or np.any(sys.D != 0):
        return float("inf")
    a, (t, _) = sla.matrix_balance(sys.A, permute=False, separate=True)
    b = sys.B / t[:, None]
    c = sys.C * t[None, :]
    wc = sla.solve_continuous_lyapunov(a, -b @ b.T)
    return float(np.sqrt(max(np.trace(c @ wc @ c.T), 0.0)))


def hinf_norm(
    sys: StateSpace, *, points: int = 4000, rtol: float = 1e-9, gains=None
) -> tuple[float, float]:
    """(peak gain, frequency [rad/s]): log sweep over the pole range, every local maximum of
    the sweep refined by golden section.  Independent of slycot's Hamiltonian test (ab13dd);
    inf for an unstable system.  ``gains(w)`` replaces the evaluation of sys (see lft_gains)."""
    p = sys.poles
    gf = gains or (lambda w: _gains(sys, w))
    if p.size and np.max(p.real) >= 0:
        return float("inf"), float("nan")
    mag = np.abs(p[np.abs(p) > 0]) if p.size else np.array([1.0])
    lo, hi = max(mag.min() / 100, 1e-6), mag.max() * 100
    extra = np.abs(p.imag[p.imag > 0])
    w = np.unique(np.concatenate([np.geomspace(lo, hi, points), extra, extra * 0.999]))
    gains = gf(w)
    best = (float(gf(np.array([0.0]))[0]), 0.0)
    # local maxima within a factor 2 of the largest sample: the sweep holds every pole's
    # frequency, so no resonance hides more than that between samples
    top = 0.5 * float(np.max(gains))
    peaks = [i for i in range(1, w.size - 1) if gains[i] >= max(gains[i - 1], gains[i + 1], top)]
    for i in [*peaks, int(np.argmax(gains))]:
        a, b = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
        cand = _golden(gf, a, b, rtol)
        if cand[0] > best[0]:
            best = cand
    return best


def lft_frf(g: GeneralizedPlant, k: StateSpace, w: Array) -> NDArray[np.complex128]:
    """F_l(G, K)(j w), shape (len(w), nz, nw), from the FRFs of G and K separately (each well
    conditioned; the closed-loop realisation spans 1e2..1e11 rad/s and loses ~1e-5 in a direct
    solve)."""
    gz = StateSpace(
        g.A,
        np.hstack([g.Bw, g.Bu]),
        np.vstack([g.Cz, g.Cy]),
        np.block([[g.Dzw, g.Dzu], [g.Dyw, g.Dyu]]),
    )
    nw, nz = g.Bw.shape[1], g.Cz.shape[0]
    out = np.empty((len(w), nz, nw), complex)
    for i, (h, kk) in enumerate(zip(gz.freqresp(w), k.freqresp(w), strict=True)):
        g11, g12, g21, g22 = h[:nz, :nw], h[:nz, nw:], h[nz:, :nw], h[nz:, nw:]
        out[i] = g11 + g12 @ kk @ np.linalg.solve(np.eye(g22.shape[0]) - g22 @ kk, g21)
    return out


def lft_gains(g: GeneralizedPlant, k: StateSpace, cols: slice = slice(None), rows=None):
    """w -> ||F_l(G, K)(j w)[rows, cols]||_2 (see lft_frf)."""
    rows = slice(None) if rows is None else rows

    def gains(w: Array) -> Array:
        t = lft_frf(g, k, np.asarray(w, float))
        return np.array([np.linalg.norm(ti[rows][:, cols], 2) for ti in t])

    return gains


def real_parametric_margin(
    g: GeneralizedPlant,
    k: StateSpace,
    col: int,
    rows: list[int],
    *,
    points: int = 20000,
    w_range: tuple[float, float] = (1e-1, 1e9),
) -> dict[str, float]:
    """Robust-stability margins of the loop w_e = (d_1 z_1 + d_2 z_2), z = T w_e (Fig. 3.2).

    T = [T1; T2] is the closed-loop FRF from input ``col`` to outputs ``rows`` (original
    coordinates).  The loop is singular at j w iff d_1 T1 + d_2 T2 = 1, so (zero exclusion,
    nominal loop stable, T proper):

    * ``small_gain``: ||T||_inf; < 1/sqrt(2) certifies every complex row [d_1, d_2] with
      ||[d_1, d_2]||_2 <= sqrt(2) (the unstructured test of the thesis);
    * ``complex_peak``: sup_w |T1| + |T2| (exact mu for two independent complex scalars);
      < 1 certifies |d_i| <= 1 complex;
    * ``real_margin``: min over w of the smallest max(|d_1|, |d_2|) over real d solving the
      2x2 system above (exact rank-one real mu); > 1 certifies every real d in the box
      [-1, 1]^2 - here (Delta_c, Delta_k) of (3.1)-(3.2).  Evaluated on a log grid of
      ``points`` frequencies plus w = 0, refined around the minimum.
    """

    def k_of(t: NDArray[np.complex128]) -> Array:
        t1, t2 = t[:, 0], t[:, 1]
        det = t1.real * t2.imag - t2.real * t1.imag
        scale = np.abs(t1) * np.abs(t2) + 1e-300
        out = np.full(t1.shape, np.inf)
        ok = np.abs(det) > 1e-12 * scale
        d1 = np.where(ok, t2.imag / np.where(ok, det, 1.0), 0.0)
        d2 = np.where(ok, -t1.imag / np.where(ok, det, 1.0), 0.0)
        out[ok] = np.maximum(np.abs(d1), np.abs(d2))[ok]
        # parallel T1, T2: a solution needs both real (up to rounding); min |d|_inf on the line
        real = ~ok & (np.abs(t1.imag) + np.abs(t2.imag) <= 1e-9 * (np.abs(t1) + np.abs(t2)))
        s = np.abs(t1.real) + np.abs(t2.real)
        out[real] = np.where(s[real] > 0, 1.0 / np.maximum(s[real], 1e-300), np.inf)
        return out

    def tfrf(w: Array) -> NDArray[np.complex128]:
        return lft_frf(g, k, w)[:, rows, col]

    w = np.concatenate([[0.0], np.geomspace(*w_range, points)])
    t = tfrf(w)
    kk = k_of(t)
    i = int(np.argmin(kk))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    wf = np.linspace(lo, hi, 2001)
    kf = k_of(tfrf(wf))
    j = int(np.argmin(kf))
    real_margin, w_real = (kf[j], wf[j]) if kf[j] < kk[i] else (kk[i], w[i])
    mag = np.abs(t)
    return {
        "small_gain": float(np.max(np.linalg.norm(mag, axis=1))),
        "complex_peak": float(np.max(mag.sum(axis=1))),
        "real_margin": float(real_margin),
        "real_margin_freq_hz": float(w_real / (2 * np.pi)),
    }


def _gains(sys: StateSpace, w: Array) -> Array:
    return np.array([np.linalg.norm(g, 2) for g in sys.freqresp(w)])


def _golden(gf, a: float, b: float, rtol: float) -> tuple[float, float]:
    r = (np.sqrt(5) - 1) / 2
    la, lb = np.log(max(a, 1e-12)), np.log(b)
    f = lambda lw: float(gf(np.array([np.exp(lw)]))[0])  # noqa: E731
    c, d = lb - r * (lb - la), la + r * (lb - la)
    fc, fd = f(c), f(d)
    while lb - la > rtol:
        if fc > fd:
            lb, d, fd = d, c, fc
            c = lb - r * (lb - la)
            fc = f(c)
        else:
            la, c, fc = c, d, fd
            d = la + r * (lb - la)
            fd = f(d)
    lw = 0.5 * (la + lb)
    return f(lw), float(np.exp(lw))


def zoh(k: StateSpace, ts: float) -> StateSpace:
    """Step-invariant (ZOH) discretisation of a continuous controller (lqr.py's "zoh").

    Chosen over Tustin because the H-infinity controllers have poles at 1e6-1e11 rad/s:
    Tustin maps them onto z ~ -1 (a marginal Nyquist mode; #3.2's sampled rig loop then has
    spectral radius 1.015), ZOH maps them to z ~ 0.
    """
    ad, bd, cd, dd = discrete_zoh(k.A, k.B, k.C, k.D, ts)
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
