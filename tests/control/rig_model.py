"""Test-only linear model of the physical rig, independent of the controller design code.

Proof-mass actuator (Table 2.1) on a structure whose damping-point mass carries the
actuator; the actuator pushes the host with F = k0 (x0 - x1) + c0 (v0 - v1) - u and its proof
mass obeys m0 x0'' = -k0 (x0 - x1) - c0 (v0 - v1) + u. Sampled-data loop at Ts: u and w are
held over [t_k, t_{k+1}) (exact ZOH); the measured acceleration at t_k reflects the force
and disturbance held over [t_{k-1}, t_k):

    a_k = C x(t_k) + Du u_{k-1} + Dw w_{k-1},
    u_k = Cc xi_k + Dc a_k,   xi_{k+1} = Ac xi_k + Bc a_k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

M0, K0, C0 = 0.2031, 3518.0, 1.186


@dataclass(frozen=True)
class Rig:
    """Continuous rig x' = A x + B [u, w]; damping-point acceleration a = C x + D [u, w]."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def chain_rig(masses, springs, dampers, dist_mass: int, erk: float = 0.0, erc: float = 0.0) -> Rig:
    """Chain ground-(k_n,c_n)-m_n-...-(k_1,c_1)-m_1 with the actuator on m_1.

    masses[i], springs[i], dampers[i] for i = 0..n-1: spring i joins mass i to mass i+1
    (the last one to ground). Disturbance force on mass ``dist_mass``. The simulated
    actuator has k0 (1 + erk), c0 (1 + erc) (ErK, ErC of Table 3.2).
    """
    n = len(masses)
    kmat = np.zeros((n + 1, n + 1))
    cmat = np.zeros((n + 1, n + 1))
    for i in range(n):
        j = i + 1  # neighbour index, n = ground (dropped)
        for mat, val in ((kmat, springs[i]), (cmat, dampers[i])):
            mat[i, i] += val
            if j < n:
                mat[j, j] += val
                mat[i, j] -= val
                mat[j, i] -= val
    # actuator: proof mass is DOF n, spring k0 to mass 0
    for mat, val in ((kmat, K0 * (1.0 + erk)), (cmat, C0 * (1.0 + erc))):
        mat[0, 0] += val
        mat[n, n] += val
        mat[0, n] -= val
        mat[n, 0] -= val
    minv = np.diag(1.0 / np.array([*masses, M0]))
    force = np.zeros((n + 1, 2))
    force[0, 0], force[n, 0] = -1.0, 1.0  # -u on the host, +u on the proof mass
    force[dist_mass, 1] = 1.0
    m = n + 1
    a = np.block([[np.zeros((m, m)), np.eye(m)], [-minv @ kmat, -minv @ cmat]])
    b = np.vstack([np.zeros((m, 2)), minv @ force])
    return Rig(a, b, a[m : m + 1, :].copy(), b[m : m + 1, :].copy())


def rco(erk: float = 0.0, erc: float = 0.0) -> Rig:
    """RCO (Table 4.1) = the SDOF of Table 3.1: m = 1.2 kg, k = 1e6 N/m, c = 10.95 Ns/m;
    disturbance on the mass; actuator errors ErK, ErC as fractions."""
    return chain_rig([1.2], [1.0e6], [10.95], dist_mass=0, erk=erk, erc=erc)


def structure5() -> Rig:
    """Structure#5 (4.7.1): ground-(k2,c2)-m2-(k1,c1)-m1, actuator on m1, disturbance on m2."""
    return chain_rig([2.0, 2.0], [5.0e6, 5.0e6], [31.0, 31.0], dist_mass=1)


def zoh(rig: Rig, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of the rig for both inputs (block matrix exponential)."""
    n, m = rig.B.shape
    blk = np.zeros((n + m, n + m))
    blk[:n, :n], blk[:n, n:] = rig.A, rig.B
    e = sla.expm(blk * Ts)
    return e[:n, :n], e[:n, n:]


def sampled_loop(rig: Rig, ctrl, Ts: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete closed loop w_k -> a_k; state [x, u_{k-1}, w_{k-1}, xi] (ctrl: A, B, C, D)."""
    phi, gam = zoh(rig, Ts)
    ac, bc, cc, dc = (np.atleast_2d(np.asarray(m, dtype=float)) for m in ctrl)
    n, nc = phi.shape[0], ac.shape[0] if ac.size else 0
    size = n + 2 + nc
    c_a = np.zeros((1, size))
    c_a[0, :n], c_a[0, n], c_a[0, n + 1] = rig.C[0], rig.D[0, 0], rig.D[0, 1]
    c_u = dc.reshape(1, 1) @ c_a
    if nc:
        c_u[0, n + 2 :] += cc.reshape(1, nc)[0]
    a = np.zeros((size, size))
    b = np.zeros((size, 1))
    a[:n, :] = np.outer(gam[:, 0], c_u[0])
    a[:n, :n] += phi
    b[:n, 0] = gam[:, 1]
    a[n, :] = c_u[0]
    b[n + 1, 0] = 1.0
    if nc:
        a[n + 2 :, :] = bc.reshape(nc, 1) @ c_a
        a[n + 2 :, n + 2 :] += ac
    return a, b, c_a


def frf(loop, freq_hz, Ts: float) -> np.ndarray:
    """a/w of a discrete loop at z = exp(j 2 pi f Ts) (one batched solve)."""
    a, b, c = loop
    z = np.exp(2j * np.pi * np.asarray(freq_hz, dtype=float) * Ts)
    mats = z[:, None, None] * np.eye(a.shape[0])[None] - a[None]
    rhs = np.broadcast_to(b.astype(complex), (z.size, *b.shape))
    return (c @ np.linalg.solve(mats, rhs))[:, 0, 0]


OPEN_LOOP = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)))


def peak_reduction_db(rig: Rig, ctrl, Ts: float, band: tuple[float, float]) -> dict[str, float]:
    """Open-loop peak in band vs closed loop: peak-to-peak and at the open-loop peak [dB]."""
    f = np.linspace(band[0], band[1], 4001)
    h_open = np.abs(frf(sampled_loop(rig, OPEN_LOOP, Ts), f, Ts))
    h_closed = np.abs(frf(sampled_loop(rig, ctrl, Ts), f, Ts))
    i = int(np.argmax(h_open))
    return {
        "f_peak": float(f[i]),
        "peak_to_peak": float(20 * np.log10(h_closed.max() / h_open[i])),
        "at_open_peak": float(20 * np.log10(h_closed[i] / h_open[i])),
    }


def spectral_radius(rig: Rig, ctrl, Ts: float) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(sampled_loop(rig, ctrl, Ts)[0]))))


def loss_j(rig: Rig, ctrl, Ts: float) -> float:
    """Stationary loss (4.18) with W_y = W_u = 1: E[a_k^2] + E[u_k^2] for unit-variance white
    disturbance samples held over each step (the RCO tuning setting of section 4.6.3)."""
    a, b, c_a = sampled_loop(rig, ctrl, Ts)
    cov = sla.solve_discrete_lyapunov(a, b @ b.T)
    ac, _, cc, dc = (np.atleast_2d(np.asarray(m, dtype=float)) for m in ctrl)
    nc = ac.shape[0] if ac.size else 0
    c_u = dc.reshape(1, 1) @ c_a
    if nc:
        c_u[0, a.shape[0] - nc :] += cc.reshape(1, nc)[0]
    return float((c_a @ cov @ c_a.T)[0, 0] + (c_u @ cov @ c_u.T)[0, 0])
