"""A linear rig closed with the C controller kernel: every controller kind in one C loop.

:class:`~vco_cosim.tuning.linear_rig.SampledRig` gives the master's step of a linear rig,
``r+ = A r + B [u_k, d_k, d_{k+1}]``; ``c/rig_ctl.c`` runs it with the controller in the
kernel of control/c (``vco_ctl``, the one the compiled FMU loop and the exported controller
FMU run), step by step, recording only the columns asked for. VCO-LQR-A: without the
guard the kernel tunes itself over the whole run and the block replays the measured y
(:func:`tuned_run`); with the guard the block closes every evaluation
(:func:`vco_cosim.cosim.fastpath.window_runner`); either way its ``history`` and
``evaluations`` are those of the Python loop. Same seed, same disturbance and noise samples
as :func:`vco_cosim.cosim.master.simulate` (tests/tuning/test_rig_loop.py).
"""

from __future__ import annotations

import ctypes
from ctypes import POINTER, c_double, c_int, c_long, c_void_p
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.ckernel import load_kernel
from vco_cosim.tuning.linear_rig import LinearRig, SampledRig

SOURCE = Path(__file__).with_name("c") / "rig_ctl.c"
#: largest rig state the loop takes (RIG_CTL_MAX_NR of c/rig_ctl.c)
MAX_ORDER = 256
#: columns the loop can record; "acceleration" = acceleration_true + sensor noise
COLUMNS = ("acceleration", "control", "acceleration_true", "displacement", "velocity", "force")
#: rows of SampledRig.C / D of the extra outputs
_EXTRA_ROWS = {"displacement": 0, "velocity": 1, "force": 3}
_PD = POINTER(c_double)


@cache
def library() -> Any | None:
    """The compiled loop (with the controller kernel), or None without a compiler."""
    from vco_cosim.cosim import fastpath

    try:
        lib = load_kernel(fastpath.loop_source(SOURCE, "rig_ctl"), "rig_ctl", "-O3")
    except OSError:
        return None
    fastpath.declare_kernel(lib)
    fn = lib.rig_ctl_run
    fn.restype = c_int
    fn.argtypes = [c_long] * 3 + [_PD] * 5 + [c_long, _PD, _PD, c_void_p, _PD, _PD, _PD]
    fn.argtypes += [c_double, _PD, _PD, _PD, POINTER(c_long)]
    return lib


def _c(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _ptr(a: np.ndarray | None) -> Any:
    return None if a is None else a.ctypes.data_as(_PD)


def sensor_noise_of(lin: LinearRig, n: int, seed: int, noise_std: float | None) -> np.ndarray:
    """The sensor noise n_0..n_{n-1} of :meth:`LinearRig.signals` without drawing the
    disturbance (the two streams are independent)."""
    from vco_cosim.cosim.signals import rng_streams, sensor_noise

    std = lin.sensor_noise_std if noise_std is None else float(noise_std)
    return sensor_noise(std, n, rng_streams(seed)[1])


class _Prepared:
    """The rig's matrices in the loop's layout (A column-major, B by columns)."""

    def __init__(self, model: SampledRig, extra: tuple[str, ...]) -> None:
        nr = model.order
        self.nr, self.nz = nr, len(extra)
        self.at = _c(model.A.T)
        self.bu, self.bd0, self.bd1 = (_c(model.B[:, j]) for j in range(3))
        self.ca = _c(model.C[2])
        rows = [_EXTRA_ROWS[name] for name in extra]
        self.oc = _c(model.C[rows].reshape(len(rows), nr))
        self.od = _c(model.D[rows].reshape(len(rows), 3))


def kernel_of(lib: Any, controller: Any | None) -> Any | None:
    """The controller in the kernel; None for no controller; False if it has no kernel."""
    from vco_cosim.cosim import fastpath

    if controller is None:
        return None
    params = fastpath.kernel_params(controller)
    kernel = None if params is None else fastpath.kernel_controller(lib, params)
    return False if kernel is None else kernel


def run_rig_loop(
    lin: LinearRig,
    controller: Any | None,
    dist: np.ndarray,
    noise: np.ndarray,
    columns: tuple[str, ...] = COLUMNS,
) -> dict[str, np.ndarray] | None:
    """Closed-loop run of n = noise.size steps (d_0..d_n in ``dist``): the ``columns``
    (a subset of :data:`COLUMNS`), cut after the step where the run diverged. None when
    the loop cannot run it (no compiler, a controller without a C kernel, a large rig).

    An ``adaptive-lqr`` controller is reset and leaves ``history``/``evaluations`` as
    ``step`` would."""
    from vco_cosim.cosim import fastpath

    lib = library()
    if lib is None or lin.model.order > MAX_ORDER:
        return None
    kernel = kernel_of(lib, controller)
    if kernel is False:
        return None
    bad = [c for c in columns if c not in COLUMNS]
    if bad:
        raise ValueError(f"unknown columns {bad}; choose from {COLUMNS}")
    n = int(noise.size)
    d, nz_ = _c(dist), _c(noise)
    if d.size < n + 1:
        raise ValueError(f"the disturbance needs {n + 1} samples, got {d.size}")
    extra = tuple(c for c in ("displacement", "velocity", "force") if c in columns)
    prep = _Prepared(lin.model, extra)
    acc = np.full(n, np.nan)
    u = np.full(n, np.nan) if "control" in columns else None
    z = np.full((n, prep.nz), np.nan) if extra else None
    r = np.zeros(prep.nr)
    fn = lib.rig_ctl_run
    fixed = [_ptr(m) for m in (prep.at, prep.bu, prep.bd0, prep.bd1, prep.ca)]
    tail = [_ptr(prep.oc), _ptr(prep.od), None if kernel is None else kernel.address]
    outs = [_ptr(r), _ptr(d), _ptr(nz_), float(lin.divergence_bound)]
    outs += [_ptr(acc), _ptr(u), _ptr(z)]

    def steps(k0: int, k1: int, j0: int, _d: np.ndarray, _n: np.ndarray) -> tuple:
        stop = c_long(0)
        status = fn(k0, k1, prep.nr, *fixed, prep.nz, *tail, *outs, ctypes.byref(stop))
        return status, int(stop.value), 0, 0

    status, k_stop = tuned_run(kernel, controller, steps, n, d, nz_)
    done = n if status == fastpath.DONE else k_stop  # the steps completed
    if self_tuned(kernel, controller):
        final = kernel.theta() if status == fastpath.DONE else None
        controller.replay(acc[:done] + nz_[:done], final)
    rows = n if status == fastpath.DONE else k_stop + 1
    return _columns(columns, rows, acc, u, z, extra, nz_)


def self_tuned(kernel: Any | None, controller: Any) -> bool:
    """VCO-LQR-A without the guard: the kernel tunes itself, the block replays the run."""
    return bool(kernel is not None and kernel.adaptive and not controller.tuning.guard)


def tuned_run(
    kernel: Any | None, controller: Any, steps: Any, n: int, dist: np.ndarray, noise: np.ndarray
) -> tuple[int, int]:
    """``steps(k0, k1, j0, dist, noise)`` over the run's n steps: (status, k_stop).

    VCO-LQR-A is reset; without the guard its kernel tunes itself in one pass (the caller
    then replays the measured y into the block: :meth:`AdaptiveLQRController.replay`),
    with the guard the block closes every evaluation (fastpath.window_runner)."""
    from vco_cosim.cosim import fastpath

    run = steps
    if kernel is not None and kernel.adaptive:
        controller.reset()
        if controller.tuning.guard:
            run = fastpath.window_runner(kernel, controller, steps)
    status, k_stop, *_ = run(0, n, 0, dist, noise)
    return status, k_stop


def _columns(
    columns: tuple[str, ...],
    rows: int,
    acc: np.ndarray,
    u: np.ndarray | None,
    z: np.ndarray | None,
    extra: tuple[str, ...],
    noise: np.ndarray,
) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name in columns:
        if name == "acceleration_true":
            out[name] = acc[:rows]
        elif name == "acceleration":
            out[name] = acc[:rows] + noise[:rows]
        elif name == "control":
            out[name] = u[:rows]
        else:
            out[name] = z[:rows, extra.index(name)]
    return out
