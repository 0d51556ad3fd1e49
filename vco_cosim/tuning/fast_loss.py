"""The simulated loss (4.18) of the tuning, faster: the numbers of
``loss_418(simulate_linear(...))`` with less work per evaluation.

- the kernel (``c/dss_loop.c``) reads the disturbance and the noise directly (no
  excitation matrix), skips the all-zero noise and vectorises across rows, with the sums of
  ``dss.c`` in the same order;
- the disturbance of a seed is drawn once: with common random numbers the two SPSA
  evaluations of an iteration (θ ± cΔ) share one record;
- :func:`closed_loop_losses` runs those two closed loops in ONE kernel call, interleaved,
  each explicitly vectorised across its rows (2 lanes, 4 with AVX, 8 with AVX-512 where
  the rig and the controller are one vector per column: the same values, and
  the same as two calls), and sums y² and u² of (4.18) in C, in sample order, without
  writing the rows. For the linear rig it runs ``dss_split_loss``: rig and controller
  apart, the rank-one couplings of the closed-loop matrix applied through the scalars u and
  y (0.6x the products, no ``LinearRig.close``); otherwise ``dss_loss`` on the closed-loop
  matrix. The two group the sums otherwise: they, and ``loss_418`` of the rows (BLAS's
  ``ddot``), differ by the loop's rounding (tests/tuning/test_fast_loss.py derives the
  bound from the loop).
"""

from __future__ import annotations

import ctypes
import math
from ctypes import POINTER, c_double, c_int, c_long
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.ckernel import kernel_function
from vco_cosim.tuning.linear_rig import (
    OUTPUTS,
    LinearRig,
    SampledRig,
    controller_matrices,
    simulate_linear,
)

SOURCE = Path(__file__).with_name("c") / "dss_loop.c"
_PD = POINTER(c_double)
#: vector lanes of dss_loss and dss_split_loss: 0 the widest the CPU has (2, 4 or, for
#: dss_split_loss, 8 with AVX-512: the same numbers)
LANES = 0
#: the outputs the loss needs, after acceleration_true (the divergence check's row)
LOSS_ROWS = [OUTPUTS.index(c) for c in ("acceleration_true", "acceleration", "control")]


@cache
def _kernel() -> Any | None:
    """The compiled dss_loop, or None (then :func:`simulate_linear` runs instead)."""
    args = [c_long] * 3 + [_PD] * 8 + [c_double, c_long, POINTER(c_long)]
    return kernel_function(SOURCE, "dss_loop", "dss_loop", args, "-O3")


@cache
def _loss_kernel() -> Any | None:
    """The compiled dss_loss (the loss sums of one or two loops), or None."""
    pp = POINTER(_PD)
    args = [c_long] * 4 + [pp] * 3 + [_PD] * 2 + [c_double, _PD, POINTER(c_long)]
    return kernel_function(SOURCE, "dss_loop", "dss_loss", [*args, POINTER(c_int), c_long], "-O3")


@cache
def _split_kernel() -> Any | None:
    """The compiled dss_split_loss (the loss sums of one or two loops from their parts)."""
    args = [c_long] * 4 + [_PD] + [POINTER(_PD)] * 2 + [_PD] * 2 + [c_double, _PD]
    return kernel_function(SOURCE, "dss_loop", "dss_split_loss", [*args, POINTER(c_long),
                           POINTER(c_int), c_long], "-O3")  # fmt: skip


class _LastSignals:
    """The signals of the last (rig, n, seed) asked for (one entry: an iteration's pair)."""

    def __init__(self) -> None:
        self.key: tuple[int, int] | None = None
        self.lin: LinearRig | None = None
        self.value: tuple[np.ndarray, np.ndarray | None] = (np.empty(0), None)

    def get(self, lin: LinearRig, n: int, seed: int) -> tuple[np.ndarray, np.ndarray | None]:
        """d_0 .. d_n and n_0 .. n_(n-1) (None when all zero), as ``lin.signals`` draws them."""
        if self.lin is not lin or self.key != (n, seed):
            self.lin, self.key = lin, (n, seed)
            self.value = _signals(lin, n, seed)
        return self.value


def _signals(lin: LinearRig, n: int, seed: int) -> tuple[np.ndarray, np.ndarray | None]:
    """``lin.signals(n, seed)``, the noise as None where it is all zero; without noise
    (std 0: no draws from its stream, zeros) only the disturbance is made, unit white
    noise as the draws themselves (what mean + sqrt(variance) x leaves of them)."""
    if lin.sensor_noise_std == 0.0:
        from vco_cosim.cosim.signals import disturbance_samples, rng_streams

        d_rng, _ = rng_streams(seed)
        spec = lin.disturbance
        if spec.kind == "white-noise" and spec.mean == 0.0 and spec.variance == 1.0:
            return d_rng.standard_normal(n + 1), None  # 0 + 1 x: the same samples
        d = disturbance_samples(spec, n, lin.h, d_rng, lin.band)
        return np.ascontiguousarray(d, dtype=float), None
    d, noise = lin.signals(n, seed)
    return np.ascontiguousarray(d, dtype=float), _nonzero(noise)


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


def closed_loop_losses(
    lin: LinearRig, controllers: list[Any], duration: float, seed: int,
    weights: tuple[float, float] = (1.0, 1.0),
) -> list[float]:  # fmt: skip
    """(4.18) (1/N)(W_y Σ y² + W_u Σ u²) of each controller's closed loop on the SAME
    record of ``seed`` (inf after a divergence); one or two controllers per kernel call."""
    n = lin.n_steps(duration)
    split = _split_losses(lin, controllers, n, seed, weights)
    if split is not None:
        return split
    fn = _loss_kernel()
    systems = [lin.model.close(ctrl) for ctrl in controllers]
    if fn is None or not _fits(systems):
        return [_loss_of_rows(loss_outputs(lin, c, duration, seed), weights) for c in controllers]
    d, noise = _SIGNALS.get(lin, n, seed)
    m, nx = len(systems), systems[0][0].shape[0]
    n_pad = -(-(nx + 2) // 4) * 4
    packed = [_packed(sys, n_pad) for sys in systems]
    ptrs = [(_PD * m)(*(p[i].ctypes.data_as(_PD) for p in packed)) for i in range(3)]
    sums = np.zeros(2 * m)
    k_stop, stopped = (c_long * m)(), (c_int * m)()
    noise_ptr = None if noise is None else noise.ctypes.data_as(_PD)
    status = fn(
        n, m, nx, n_pad, *ptrs, d.ctypes.data_as(_PD), noise_ptr,
        float(lin.divergence_bound), sums.ctypes.data_as(_PD), k_stop, stopped, LANES,
    )  # fmt: skip
    if status != 0:  # sizes out of the kernel's range: one at a time, the general way
        return [_loss_of_rows(loss_outputs(lin, c, duration, seed), weights) for c in controllers]
    return _losses(sums, stopped, n, weights)


def _split_losses(
    lin: LinearRig, controllers: list[Any], n: int, seed: int, weights: tuple[float, float]
) -> list[float] | None:
    """:func:`closed_loop_losses` by dss_split_loss (the loops from the rig's and the
    controllers' matrices, not from ``LinearRig.close``); None where it does not apply."""
    fn, rig = _split_kernel(), lin.model
    if fn is None or not isinstance(rig, SampledRig) or not 1 <= len(controllers) <= 2:
        return None
    parts = [controller_matrices(c) for c in controllers]
    if len({p[0].shape[0] for p in parts}) != 1:
        return None
    d, noise = _SIGNALS.get(lin, n, seed)
    m, nr, nc = len(parts), rig.order, parts[0][0].shape[0]
    rig_buf = _RIG_PARTS.get(rig)
    ctl = [_split_part(c, p) for c, p in zip(controllers, parts, strict=True)]
    states = [np.zeros(_even_above(nr) + _even_above(nc)) for _ in range(m)]
    sums = np.zeros(2 * m)
    k_stop, stopped = (c_long * m)(), (c_int * m)()
    status = fn(
        n, m, nr, nc, rig_buf.ctypes.data_as(_PD), (_PD * m)(*(_ptr(c) for c in ctl)),
        (_PD * m)(*(_ptr(x) for x in states)), d.ctypes.data_as(_PD),
        None if noise is None else noise.ctypes.data_as(_PD), float(lin.divergence_bound),
        sums.ctypes.data_as(_PD), k_stop, stopped, LANES,
    )  # fmt: skip
    if status != 0:
        return None
    return _losses(sums, stopped, n, weights)


def _split_part(controller: Any, matrices: tuple[np.ndarray, ...]) -> np.ndarray:
    """The controller's part for dss_split_loss: built with it (lean design) or here."""
    part = getattr(controller, "split_part", None)
    return part if part is not None else _controller_parts(*matrices)


def _ptr(a: np.ndarray) -> Any:
    return a.ctypes.data_as(_PD)


def _even_above(n: int) -> int:
    """The rows of a part in dss_split_loss: n + 1 (the output row), rounded up to 4s."""
    return (n + 4) // 4 * 4


class _RigParts:
    """:func:`_rig_parts` of the last rig asked for (the tuning closes loops on one rig)."""

    def __init__(self) -> None:
        self.rig: SampledRig | None = None
        self.parts = np.empty(0)

    def get(self, rig: SampledRig) -> np.ndarray:
        if self.rig is not rig:
            self.rig, self.parts = rig, _rig_parts(rig)
        return self.parts


def _rig_parts(rig: SampledRig) -> np.ndarray:
    """dss_split_loss's rig columns [A; c_a A] (one per state), then those of d_k, d_{k+1}
    and u: [b; c_a b] (as LinearRig.close reads the rig: B's columns u, d_k, d_{k+1}, the
    acceleration row 2 of C), rows zero-padded, column after column."""
    a, b, c_a = rig.A, rig.B, rig.C[2]
    cols = np.hstack([a, b[:, 1:3], b[:, :1]])
    return _with_output_row(cols, c_a @ cols, _even_above(a.shape[0]))


_RIG_PARTS = _RigParts()


def _controller_parts(ac: np.ndarray, bc: np.ndarray, cc: np.ndarray, dc: np.ndarray) -> np.ndarray:
    """dss_split_loss's controller columns [Ac; cc Ac] (one per state), [bc; cc bc], then dc."""
    cols = np.hstack([ac, bc])
    block = _with_output_row(cols, cc[0] @ cols, _even_above(ac.shape[0]))
    return np.concatenate([block, dc[0]])


def _with_output_row(cols: np.ndarray, out_row: np.ndarray, rows: int) -> np.ndarray:
    """The columns of [cols; out_row], zero-padded to ``rows`` rows, column after column."""
    n, m = cols.shape
    block = np.zeros((m, rows))
    block[:, :n], block[:, n] = cols.T, out_row
    return block.ravel()


def _losses(sums: np.ndarray, stopped: Any, n: int, weights: tuple[float, float]) -> list[float]:
    """(4.18) of each system from its sums (inf where it stopped)."""
    w_y, w_u = weights
    return [
        math.inf if stopped[s] else float((w_y * sums[2 * s] + w_u * sums[2 * s + 1]) / n)
        for s in range(len(sums) // 2)
    ]


_TRUE, _ACC, _U = (OUTPUTS.index(c) for c in ("acceleration_true", "acceleration", "control"))
_NOISE_ONLY = np.array([0.0, 0.0, 1.0])  # acceleration = acceleration_true + n_k


def _fits(systems: list[tuple[np.ndarray, ...]]) -> bool:
    """dss_loss's case: one or two loops of one order, inputs [d_k, d_k+1, n_k], and the
    measured acceleration exactly acceleration_true + n_k (the same C row, D row + n_k)."""
    orders = {s[0].shape[0] for s in systems}
    return 1 <= len(systems) <= 2 and len(orders) == 1 and all(_noise_is_added(s) for s in systems)


def _noise_is_added(system: tuple[np.ndarray, ...]) -> bool:
    _, b, c, dd = system
    return (
        b.shape[1] == 3
        and np.array_equal(c[_ACC], c[_TRUE])
        and np.array_equal(dd[_ACC], dd[_TRUE] + _NOISE_ONLY)
        and not np.any(dd[_TRUE])
    )


def _packed(system: tuple[np.ndarray, ...], n_pad: int) -> list[np.ndarray]:
    """[Mt, Et, x0] in dss_loss's layout: M = [A; C_true; C_u], E = [B; D_true; D_u],
    transposed, rows zero-padded to n_pad."""
    a, b, c, dd = system
    nx = a.shape[0]
    mt, et = np.zeros((nx, n_pad)), np.zeros((3, n_pad))
    mt[:, :nx], et[:, :nx] = a.T, b.T
    mt[:, nx], mt[:, nx + 1] = c[_TRUE], c[_U]
    et[:, nx], et[:, nx + 1] = dd[_TRUE], dd[_U]
    return [mt, et, np.zeros(n_pad)]


def _loss_of_rows(y: np.ndarray, weights: tuple[float, float]) -> float:
    """(4.18) of the rows of :func:`loss_outputs` (inf if not finite), as ``loss_418``."""
    acc, u = y[:, 1], y[:, 2]
    if not (np.all(np.isfinite(acc)) and np.all(np.isfinite(u))):
        return math.inf
    return float((weights[0] * np.dot(acc, acc) + weights[1] * np.dot(u, u)) / acc.size)
