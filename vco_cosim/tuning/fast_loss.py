"""The simulated loss (4.18) of the tuning, faster: the same numbers as
``loss_418(simulate_linear(...))`` with less work per evaluation.

- the kernel (``c/dss_loop.c``) reads the disturbance and the noise directly (no
  excitation matrix), skips the all-zero noise and vectorises across rows, with the sums of
  ``dss.c`` in the same order;
- the disturbance of a seed is drawn once: with common random numbers the two SPSA
  evaluations of an iteration (θ ± cΔ) share one record.
"""

from __future__ import annotations

import ctypes
from ctypes import POINTER, c_double, c_int, c_long
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.ckernel import load_kernel
from vco_cosim.tuning.linear_rig import OUTPUTS, LinearRig, simulate_linear

SOURCE = Path(__file__).with_name("c") / "dss_loop.c"
_PD = POINTER(c_double)
#: the outputs the loss needs, after acceleration_true (the divergence check's row)
LOSS_ROWS = [OUTPUTS.index(c) for c in ("acceleration_true", "acceleration", "control")]


@cache
def _kernel() -> Any | None:
    """The compiled dss_loop, or None (then :func:`simulate_linear` runs instead)."""
    try:
        lib = load_kernel(SOURCE, "dss_loop", "-O3")
    except OSError:
        return None
    fn = lib.dss_loop
    fn.restype = c_int
    fn.argtypes = [c_long] * 3 + [_PD] * 8 + [c_double, c_long, POINTER(c_long)]
    return fn


class _LastSignals:
    """The signals of the last (rig, n, seed) asked for (one entry: an iteration's pair)."""

    def __init__(self) -> None:
        self.key: tuple[int, int] | None = None
        self.lin: LinearRig | None = None
        self.value: tuple[np.ndarray, np.ndarray | None] = (np.empty(0), None)

    def get(self, lin: LinearRig, n: int, seed: int) -> tuple[np.ndarray, np.ndarray | None]:
        """d_0 .. d_n and n_0 .. n_(n-1) (None when all zero), as ``lin.signals`` draws them."""
        if self.lin is not lin or self.key != (n, seed):
            d, noise = lin.signals(n, seed)
            self.lin, self.key = lin, (n, seed)
            self.value = (np.ascontiguousarray(d, dtype=float), _nonzero(noise))
        return self.value


def _nonzero(noise: np.ndarray) -> np.ndarray | None:
    return np.ascontiguousarray(noise, dtype=float) if np.any(noise != 0.0) else None


_SIGNALS = _LastSignals()


def loss_outputs(lin: LinearRig, controller: Any, duration: float, seed: int) -> np.ndarray:
    """(n, 3) rows [acceleration_true, acceleration, control] of the closed-loop run (NaN
    after a divergence), the values :func:`simulate_linear` gives for the same seed."""
    n = lin.n_steps(duration)
    fn = _kernel()
    a, b, c, dd = lin.model.close(controller)
    if fn is None or b.shape[1] != 3:  # inputs other than [d_k, d_k+1, n_k]: the general path
        return _general(lin, controller, duration, seed)
    d, noise = _SIGNALS.get(lin, n, seed)
    mats = [np.ascontiguousarray(m, dtype=float) for m in (a.T, b, c[LOSS_ROWS].T, dd[LOSS_ROWS])]
    x = np.zeros(a.shape[0])
    y = np.full((n, len(LOSS_ROWS)), np.nan)
    k_stop = c_long(0)
    ptrs = [m.ctypes.data_as(_PD) for m in (*mats, x, d)]
    noise_ptr = None if noise is None else noise.ctypes.data_as(_PD)
    status = fn(
        n, a.shape[0], len(LOSS_ROWS), *ptrs, noise_ptr, y.ctypes.data_as(_PD),
        float(lin.divergence_bound), 0, ctypes.byref(k_stop),
    )  # fmt: skip
    return _general(lin, controller, duration, seed) if status == 2 else y  # 2: too large


def _general(lin: LinearRig, controller: Any, duration: float, seed: int) -> np.ndarray:
    run = simulate_linear(lin, controller, duration, seed=seed, columns=OUTPUTS)
    return np.column_stack([run[OUTPUTS[i]] for i in LOSS_ROWS])
