"""Random test matrices of the design sizes, shared by the riccati tests."""

from __future__ import annotations

import numpy as np


def random_design_matrices(seed: int, per_size: int) -> list[np.ndarray]:
    """``per_size`` matrices of each order 1, 2, 4, 8, 10, entries over 7 decades (many with
    complex eigenvalue pairs), from ``seed``."""
    rng = np.random.default_rng(seed)
    return [
        rng.standard_normal((n, n)) * 10.0 ** rng.integers(-3, 4, size=(n, n))
        for n in (1, 2, 4, 8, 10)
        for _ in range(per_size)
    ]
