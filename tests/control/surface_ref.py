"""Independent high-precision sliding surface (3.30)-(3.37): the reduced problem (3.36) solved
by Newton-Kleinman in 60-digit decimals from the physical parameters (test-only helper).

The blocks are formed here in decimal arithmetic from T A T^-1 and T' W T of (3.26)-(3.30)
(4x4 products, no closed forms), so the comparison also checks smc.reduced_problem.
"""

from __future__ import annotations

from decimal import Decimal, localcontext

from kleinman_ref import _lyap, _mul, _t

Matrix = list[list[Decimal]]


def _d(x: float) -> Decimal:
    return Decimal(repr(float(x)))


def _plant(m0, k0, c0, mv, kv, cv) -> Matrix:
    """A_vn (3.21) = A_va (2.10) in decimals."""
    z, one = Decimal(0), Decimal(1)
    return [
        [z, z, one, z],
        [z, z, z, one],
        [-(k0 + kv) / mv, k0 / mv, -(c0 + cv) / mv, c0 / mv],
        [k0 / m0, -k0 / m0, c0 / m0, -c0 / m0],
    ]


def surface_reference(actuator, vco, w, k_start, digits: int = 60, iterations: int = 40):
    """S (4 floats) of (3.37) for ActuatorParams/VCOParams and W (4 diagonal entries).

    ``k_start``: a stabilising gain of the reduced problem (3 floats, e.g. the design's own
    Q22^-1 A12' P for W normalised by its largest entry); Newton converges from it.
    """
    with localcontext() as ctx:
        ctx.prec = digits
        m0, k0, c0 = _d(actuator.m0), _d(actuator.k0), _d(actuator.c0)
        mv, kv, cv = _d(vco.mv), _d(vco.kv), _d(vco.cv)
        scale = max(_d(x) for x in w)
        wd = [_d(x) / scale for x in w]
        a = _plant(m0, k0, c0, mv, kv, cv)
        mu = m0 / mv  # -B21/B22 = (0, 0, m0/mv)
        t = [[Decimal(int(i == j)) for j in range(4)] for i in range(4)]
        ti = [row[:] for row in t]
        t[2][3], ti[2][3] = mu, -mu
        az = _mul(_mul(t, a), ti)
        wm = [[wd[i] if i == j else Decimal(0) for j in range(4)] for i in range(4)]
        qz = _mul(_mul(_t(t), wm), t)
        a12 = [[az[i][3]] for i in range(3)]
        q12 = [qz[i][3] for i in range(3)]
        q22 = qz[3][3]
        ah = [[az[i][j] - a12[i][0] * q12[j] / q22 for j in range(3)] for i in range(3)]
        qh = [[qz[i][j] - q12[i] * q12[j] / q22 for j in range(3)] for i in range(3)]
        k = [[-_d(x) for x in k_start]]
        for _ in range(iterations):
            acl = [[ah[i][j] + a12[i][0] * k[0][j] for j in range(3)] for i in range(3)]
            qk = [[qh[i][j] + k[0][i] * q22 * k[0][j] for j in range(3)] for i in range(3)]
            p = _lyap(acl, qk)
            k = [[-sum(a12[i][0] * p[i][j] for i in range(3)) / q22 for j in range(3)]]
        s_z1 = [sum(a12[i][0] * p[i][j] for i in range(3)) + q12[j] for j in range(3)]
        s = [*s_z1, s_z1[2] * mu + q22]  # S_z T
        return [float(x * scale) for x in s]
