"""Small helpers shared by the co-simulation tests (no FMUs needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
#: every example that is one rig configuration (campaign and tuning files have own tests)
RIG_EXAMPLES = tuple(
    sorted(p.stem for p in EXAMPLES.glob("*.toml") if not p.stem.startswith(("campaign_", "tune_")))
)


class LinearController:
    """A minimal linear controller block (the contract of docs/architecture.md)."""

    def __init__(self, A, B, C, D, Ts: float) -> None:
        self.A = np.atleast_2d(np.asarray(A, dtype=float))
        n = self.A.shape[0]
        self.B = np.asarray(B, dtype=float).reshape(n, 1)
        self.C = np.asarray(C, dtype=float).reshape(1, n)
        self.D = np.asarray(D, dtype=float).reshape(1, 1)
        self.sample_time = Ts
        self.kind = "test-linear"
        self.reset()

    def reset(self) -> None:
        self.xi = np.zeros(self.A.shape[0])

    def step(self, y: float) -> float:
        u = float(self.C[0] @ self.xi + self.D[0, 0] * y)
        self.xi = self.A @ self.xi + self.B[:, 0] * y
        return u


def damping_controller(Ts: float, gain: float = 2.0) -> LinearController:
    """A fixed, stabilising first-order filter from acceleration to coil force.

    The proof-mass actuator pushes the host with F = ... - u, so u = +g * (integrated a)
    adds damping; a leaky integrator (pole 0.99) keeps it bounded.
    """
    return LinearController([[0.99]], [[Ts]], [[gain * 100.0]], [[0.0]], Ts)


def replay(ctrl, y: np.ndarray) -> np.ndarray:
    """u_k from y_k with u_k = C xi_k + D y_k, xi_{k+1} = A xi_k + B y_k (float64)."""
    A = np.atleast_2d(np.asarray(ctrl.A, dtype=float))
    n = A.shape[0] if A.size else 0
    B = np.asarray(ctrl.B, dtype=float).reshape(n)
    C = np.asarray(ctrl.C, dtype=float).reshape(n)
    D = float(np.asarray(ctrl.D, dtype=float).reshape(()))
    xi = np.zeros(n)
    u = np.empty(len(y))
    for k, yk in enumerate(y):
        u[k] = C @ xi + D * yk
        xi = (A.reshape(n, n) @ xi if n else xi) + B * yk
    return u


def max_rel_error(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max |b|."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))
