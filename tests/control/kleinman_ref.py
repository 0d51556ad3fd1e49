"""Independent high-precision LQR reference: Newton-Kleinman iteration in 50-digit decimals.

Test-only helper. Each Newton step solves the Lyapunov equation
(A + B K)' P + P (A + B K) + Q + K' R K = 0 as a dense n^2 linear system by Gaussian
elimination with partial pivoting, all in :mod:`decimal` arithmetic; K <- -R^-1 B' P.
"""

from __future__ import annotations

from decimal import Decimal, localcontext

Matrix = list[list[Decimal]]


def _dec(m) -> Matrix:
    return [[Decimal(repr(float(x))) for x in row] for row in m]


def _mul(a: Matrix, b: Matrix) -> Matrix:
    return [
        [sum(a[i][k] * b[k][j] for k in range(len(b))) for j in range(len(b[0]))]
        for i in range(len(a))
    ]


def _t(a: Matrix) -> Matrix:
    return [list(r) for r in zip(*a, strict=True)]


def _solve(m: Matrix, rhs: list[Decimal]) -> list[Decimal]:
    n = len(m)
    a = [row[:] + [rhs[i]] for i, row in enumerate(m)]
    for c in range(n):
        piv = max(range(c, n), key=lambda r: abs(a[r][c]))
        a[c], a[piv] = a[piv], a[c]
        for r in range(c + 1, n):
            f = a[r][c] / a[c][c]
            if f:
                for j in range(c, n + 1):
                    a[r][j] -= f * a[c][j]
    x = [Decimal(0)] * n
    for r in range(n - 1, -1, -1):
        x[r] = (a[r][n] - sum(a[r][j] * x[j] for j in range(r + 1, n))) / a[r][r]
    return x


def _lyap(acl: Matrix, q: Matrix) -> Matrix:
    """Solve acl' P + P acl + q = 0 for symmetric P."""
    n = len(acl)
    idx = [(i, j) for i in range(n) for j in range(n)]
    m = [[Decimal(0)] * (n * n) for _ in idx]
    for row, (i, j) in enumerate(idx):
        for k in range(n):
            m[row][k * n + j] += acl[k][i]  # (acl' P)_ij = sum_k acl_ki P_kj
            m[row][i * n + k] += acl[k][j]  # (P acl)_ij = sum_k P_ik acl_kj
    x = _solve(m, [-q[i][j] for i, j in idx])
    return [[x[i * n + j] for j in range(n)] for i in range(n)]


def lqr_kleinman(A, B, Q, r: float, K0, iterations: int = 12, digits: int = 50):
    """High-precision LQR gain K (row) by Newton-Kleinman from a stabilising K0."""
    with localcontext() as ctx:
        ctx.prec = digits
        a, b, q = _dec(A), _dec(B), _dec(Q)
        rr = Decimal(repr(float(r)))
        k = _dec(K0)
        for _ in range(iterations):
            acl = [[a[i][j] + b[i][0] * k[0][j] for j in range(len(a))] for i in range(len(a))]
            qk = [[q[i][j] + k[0][i] * rr * k[0][j] for j in range(len(a))] for i in range(len(a))]
            p = _lyap(acl, qk)
            k = [[-x / rr for x in _mul(_t(b), p)[0]]]
        return [float(x) for x in k[0]], p
