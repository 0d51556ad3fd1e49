"""Fast runs of the adaptive VCO-LQR-A (chapter 5), with the block's C kernel (vco_ctl).

Without the stability guard the kernel runs NLSPSA (5.5)-(5.6) itself over the whole run
(one compiled call) and the Python block replays the measured y afterwards
(:meth:`AdaptiveLQRController.replay`); with the guard the kernel runs the observer and the
block closes every evaluation of m samples (its eigenvalue test; fastpath.window_runner):

- :func:`run_adaptive_linear` - a linear time-invariant rig (:mod:`.linear_rig`): the
  rig's sampled step and the kernel in one compiled loop (:mod:`.rig_loop`); without a
  compiler the exact sampled-data closed loop of each interval's Tustin compensator
  (:meth:`AdaptiveLQRController.linear_matrices`, the state carried over), on the ``dss``
  kernel;
- :func:`run_adaptive_fmu` - any FMU rig (also time-varying, S2/S3): the master's compiled
  loop (:mod:`vco_cosim.cosim.fastpath`); :func:`run_kernel_fmu` runs it with any
  controller that has a C kernel.

Both produce the master's columns for the same seed (same disturbance and sensor noise
samples) and leave the controller's ``history``/``evaluations`` as ``step`` would; the
tests prove them equal to :func:`vco_cosim.cosim.master.simulate` with the Python block.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from vco_cosim.errors import SimulationError
from vco_cosim.tuning.linear_rig import OUTPUTS, LinearRig, dss_run, excitation

COLUMNS = ("acceleration", "control", "acceleration_true", "displacement", "velocity", "force")


@dataclass(frozen=True)
class _Mats:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def _frame(h: float, dist: np.ndarray, rec: dict[str, np.ndarray], rows: int) -> pd.DataFrame:
    data = {"time": np.arange(rows) * h, "disturbance": dist[:rows]}
    data.update({k: rec[k][:rows] for k in COLUMNS})
    order = ["time", "disturbance", "control", "acceleration", "acceleration_true"]
    order += ["displacement", "velocity", "force"]
    return pd.DataFrame(data)[order]


def run_adaptive_linear(
    lin: LinearRig,
    controller: Any,
    duration: float | None = None,
    *,
    seed: int | None = None,
    noise_std: float | None = None,
    disturbance: np.ndarray | None = None,
) -> pd.DataFrame:
    """VCO-LQR-A on a linear rig, interval by interval (see the module docstring).

    ``disturbance``: samples d_0..d_n instead of the rig's signal (the noise keeps its seed).
    """
    from vco_cosim.tuning.rig_loop import run_rig_loop, sensor_noise_of

    n = lin.n_steps(duration)
    controller.require_samples(n)
    seed = lin.seed if seed is None else seed
    if disturbance is None:
        dist, noise = lin.signals(n, seed, noise_std)
    else:
        dist, noise = _checked(disturbance, n), sensor_noise_of(lin, n, seed, noise_std)
    rec = run_rig_loop(lin, controller, dist, noise, COLUMNS)
    if rec is not None:
        return _frame(lin.h, dist, rec, rec["acceleration_true"].size)
    return _adaptive_intervals(lin, controller, dist, noise)


def _adaptive_intervals(
    lin: LinearRig, controller: Any, dist: np.ndarray, noise: np.ndarray
) -> pd.DataFrame:
    """The closed loop of each interval's Tustin realisation on the ``dss`` kernel."""
    n = noise.size
    exc = excitation(dist, noise)
    controller.reset()
    nr = lin.model.order
    z = np.zeros(nr + controller.state.size)
    rec = {k: np.full(n, np.nan) for k in COLUMNS}
    k = 0
    while k < n:
        steps = min(controller.samples_to_switch, n - k)
        sys = lin.model.close(_Mats(*controller.linear_matrices()))
        z[nr:] = controller.state
        y, k_stop = dss_run(sys, z, exc[k : k + steps], lin.divergence_bound, row=2)
        for i, name in enumerate(OUTPUTS):
            rec[name][k : k + steps] = y[:, i]
        if k_stop < steps:
            return _frame(lin.h, dist, rec, k + k_stop + 1)
        controller.advance(y[:, 0], z[nr:])
        k += steps
    return _frame(lin.h, dist, rec, n)


def run_adaptive_fmu(
    rig: Any,
    controller: Any,
    duration: float,
    *,
    seed: int | None = None,
    noise_std: float | None = None,
    disturbance: np.ndarray | None = None,
) -> pd.DataFrame:
    """VCO-LQR-A on an FMU rig with the master's compiled loop (see the module docstring)."""
    h = float(rig.step)
    controller.require_samples(int(round(duration / h)))
    if getattr(controller, "kind", "") != "adaptive-lqr":
        raise SimulationError("run_adaptive_fmu runs an adaptive-lqr block (its C kernel)")
    rec, rows = run_kernel_fmu(rig, controller, duration, seed=seed, noise_std=noise_std,
                               disturbance=disturbance)  # fmt: skip
    return _frame(h, rec["disturbance"], rec, rows)


def run_kernel_fmu(
    rig: Any,
    controller: Any | None,
    duration: float,
    *,
    seed: int | None = None,
    noise_std: float | None = None,
    disturbance: np.ndarray | None = None,
) -> tuple[dict[str, np.ndarray], int]:
    """A controller with a C kernel (None: passive) on an FMU rig with the master's compiled
    loop (VCO-LQR-A as in the module docstring): the record (``disturbance`` and
    :data:`COLUMNS`, n rows) and its valid rows (up to a divergence).

    ``disturbance``: samples d_0..d_n instead of the rig's signal (not drawn then; the
    noise keeps its seed)."""
    from vco_cosim.cosim import fastpath
    from vco_cosim.cosim.signals import disturbance_samples, rng_streams, sensor_noise
    from vco_cosim.tuning.rig_loop import self_tuned, tuned_run

    h = float(rig.step)
    n = int(round(duration / h))
    d_rng, s_rng = rng_streams(rig.seed if seed is None else seed)
    if disturbance is None:
        dist = disturbance_samples(rig.disturbance, n, h, d_rng, rig.band)
    else:
        dist = _checked(disturbance, n)
    std = rig.sensor_noise_std if noise_std is None else float(noise_std)
    noise = sensor_noise(std, n, s_rng)
    rec = _fmu_record(n)
    rig.start(0.0)
    if controller is None:
        from vco_cosim.cosim.master import NullController

        controller = NullController(h)
    lib = fastpath.load_library()
    handles = [s.fmi_handles() for s in rig.slaves]
    if lib is None or any(hd is None for hd in handles):
        raise SimulationError("run_kernel_fmu needs FMI CS slaves and the compiled loop")
    s_c, a_c = _c_slaves(rig, handles, fastpath)
    params = fastpath.kernel_params(controller)
    kernel = None if params is None else fastpath.kernel_controller(lib, params)
    if kernel is None:
        raise SimulationError("run_kernel_fmu runs a controller with a C kernel")

    def steps(k0: int, k1: int, j0: int, d: np.ndarray, nz: np.ndarray) -> Any:
        return fastpath.run_chunk(  # the arrays from row j0 = k0 on
            lib, s_c, a_c, kernel, d[j0:], nz[j0:], h, k0, k1, rig.divergence_bound,
            rig.coupling_flags(), fastpath.record_struct(rec, j0),
        )  # fmt: skip

    status, k_stop = tuned_run(kernel, controller, steps, n, dist, noise)
    if status not in (fastpath.DONE, fastpath.DIVERGED):
        raise SimulationError(f"FMI error in the compiled loop at step {k_stop}")
    done = n if status == fastpath.DONE else k_stop  # the steps completed
    if self_tuned(kernel, controller):
        final = kernel.theta() if status == fastpath.DONE else None
        controller.replay(rec["acceleration"][:done], final)
    return rec, n if status == fastpath.DONE else k_stop + 1


def _fmu_record(n: int) -> dict[str, np.ndarray]:
    """The compiled FMU loop's record: it writes the structure's signals of every step it
    starts, the control and force only past the divergence checks (NaN where it stopped)."""
    rec = {k: np.empty(n) for k in ("disturbance", *COLUMNS)}
    rec["control"].fill(np.nan)
    rec["force"].fill(np.nan)
    return rec


def _checked(disturbance: np.ndarray, n: int) -> np.ndarray:
    d = np.ascontiguousarray(disturbance, dtype=float).ravel()
    if d.size != n + 1 or not np.all(np.isfinite(d)):
        raise SimulationError(f"disturbance needs {n + 1} finite samples, got {d.size}")
    return d


def _c_slaves(rig: Any, handles: list, fastpath: Any) -> tuple[Any, Any]:
    sp = rig.structure_ports
    out_vr = [sp.vr("displacement"), sp.vr("velocity"), sp.vr("acceleration")]
    in_port = "command_input" if rig.monolithic else "force_input"
    s_c = fastpath.c_slave(handles[0], out_vr, [sp.vr(in_port), sp.vr("disturbance_input")])
    if rig.actuator is None:
        return s_c, None
    ap = rig.actuator_ports
    a_in = [ap.vr("command_input"), ap.vr("host_displacement"), ap.vr("host_velocity")]
    return s_c, fastpath.c_slave(handles[1], [ap.vr("force_output")], a_in)


def interval_sums(y: np.ndarray, fs: float, m: int = 1000) -> np.ndarray:
    """L̂ (5.7) of each complete m-sample interval of y."""
    y = np.asarray(y, dtype=float)
    k = (y.size // m) * m
    return (y[:k].reshape(-1, m) ** 2).sum(axis=1) / fs
