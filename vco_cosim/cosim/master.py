"""The master algorithm: fixed-step co-simulation of a rig with a controller in the loop.

Step order at t_k = k h (docs/architecture.md): read the structure's motion (x, v, a) -
``a`` reflects the coil command held over [t_{k-1}, t_k) - add sensor noise, ``u_k =
controller.step(a_meas)``, set u_k and the host motion on the actuator, read the actuator
force F_k, set it and the disturbance on the structure, then ``doStep`` both slaves over
[t_k, t_k + h). The command u_k is held (zero-order hold) over the step, as a DAC would.

Coupling (``simulation.coupling``): with "zoh" the force and the host motion are held
over the step too; the explicit coupling then costs ~2e-3 of the peak at a 145 Hz
resonance. With "predictor" (default, where the FMUs interpolate inputs) the actuator gets
the host motion's slopes (v_k, a_k), is stepped first, and its force at the end of the
step (still under u_k) gives the structure the force's slope over the step: the coupling
error drops to ~3e-5, and the sampled-data structure is unchanged (a_{k+1} depends on u_k,
not u_{k+1}). The disturbance gets its slope (d_{k+1} - d_k)/h likewise.

Two implementations run this order: a Python loop for any controller and any slave, and a
compiled loop (:mod:`vco_cosim.cosim.fastpath`) for FMI CS slaves with a linear discrete
controller. Both give the same numbers (tests/cosim/test_fmu_runs.py).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from vco_cosim.cosim import fastpath
from vco_cosim.cosim.rig import Rig
from vco_cosim.cosim.signals import (
    RECORD_SIGNALS,
    DisturbanceSpec,
    disturbance_samples,
    rng_streams,
    sensor_noise,
)
from vco_cosim.errors import ConfigError, SimulationError
from vco_cosim.metrics import performance_index

COLUMNS = ("time", *RECORD_SIGNALS)
L_INTERVAL = 1000
CHUNK = 4000
#: coupling flags (Rig.coupling_flags): interpolate the disturbance, predict the actuator
#: force's slope over the step, give the actuator the host motion's slopes
INTERP_D, PREDICT_F, HOST_SLOPES = 1, 2, 4


class NullController:
    """No control: u = 0 (a linear controller with no state, for the fast path too)."""

    kind = "none"

    def __init__(self, sample_time: float) -> None:
        self.sample_time = sample_time
        self.A = np.zeros((0, 0))
        self.B = np.zeros((0, 1))
        self.C = np.zeros((1, 0))
        self.D = np.zeros((1, 1))
        self.Ts = sample_time

    def reset(self) -> None:
        return None

    def step(self, y: float) -> float:
        return 0.0


def _finite_prefix(a: np.ndarray) -> np.ndarray:
    """The samples before the first NaN/inf (a diverged run's record ends in them)."""
    bad = np.flatnonzero(~np.isfinite(a))
    return a if bad.size == 0 else a[: bad[0]]


def _rms(a: np.ndarray) -> float:
    """RMS over the finite samples (a diverged run's last row has no control force)."""
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(np.sqrt(np.mean(a * a))) if a.size else float("nan")


@dataclass
class SimulationResult:
    """The record of one run and how it ended."""

    data: pd.DataFrame
    stable: bool
    steps: int
    wall_time_s: float
    message: str
    step: float
    fast_path: bool = False
    extra: dict[str, Any] = field(default_factory=dict)
    #: further records written as ``<name>.csv`` next to the time series (e.g. the θ
    #: history of an adaptive controller)
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)

    @property
    def simulated_time_s(self) -> float:
        return self.steps * self.step

    def summary(self) -> dict[str, Any]:
        """Figures of the run: RMS values, index L per 1000 samples, stability, timing."""
        y = self.data["acceleration"].to_numpy()
        wall = self.wall_time_s
        return {
            "rms_acceleration": _rms(y),
            "rms_acceleration_true": _rms(self.data["acceleration_true"].to_numpy()),
            "rms_control": _rms(self.data["control"].to_numpy()),
            "rms_disturbance": _rms(self.data["disturbance"].to_numpy()),
            "L": performance_index(_finite_prefix(y), 1.0 / self.step, L_INTERVAL).tolist(),
            "L_interval_samples": L_INTERVAL,
            "stable": self.stable,
            "steps": self.steps,
            "step": self.step,
            "simulated_time_s": self.simulated_time_s,
            "wall_time_s": wall,
            "real_time_factor": self.simulated_time_s / wall if wall > 0 else float("inf"),
            "fast_path": self.fast_path,
            "message": self.message,
            **self.extra,
        }


class _Diverged(Exception):
    pass


@dataclass
class _Run:
    """Everything one run needs, prepared before the first step."""

    rig: Rig
    controller: Any
    n: int
    h: float
    dist: np.ndarray
    noise: np.ndarray
    bound: float
    flags: int
    rec: dict[str, np.ndarray]
    progress: Callable[[int], None]
    k_stop: int = 0
    diverged: bool = False


def _disturbance(
    rig: Rig, disturbance: Any, n: int, h: float, rng: np.random.Generator
) -> np.ndarray:
    """d_0 .. d_n from the rig's spec, a given spec, or given samples."""
    if disturbance is None:
        disturbance = rig.disturbance
    if isinstance(disturbance, DisturbanceSpec):
        return disturbance_samples(disturbance, n, h, rng, rig.band)
    d = np.asarray(disturbance, dtype=float).ravel()
    if d.size == n:
        d = np.append(d, d[-1])
    if d.size != n + 1:
        raise ConfigError(f"disturbance: {d.size} samples given, the run needs {n + 1}")
    if not np.all(np.isfinite(d)):
        raise ConfigError(
            f"disturbance: sample {int(np.flatnonzero(~np.isfinite(d))[0])} is not finite"
        )
    return d


def _check_sample_time(controller: Any, h: float) -> None:
    ts = getattr(controller, "sample_time", h)
    if not math.isclose(float(ts), h, rel_tol=1e-9):
        raise ConfigError(f"controller sample_time {ts} s differs from the step {h} s")


def _linear(controller: Any) -> fastpath.LinearState | None:
    try:
        return fastpath.LinearState(controller.A, controller.B, controller.C, controller.D)
    except (AttributeError, ValueError, TypeError):
        return None


def simulate(
    rig: Rig,
    controller: Any | None,
    duration: float | None = None,
    step: float | None = None,
    disturbance: Any = None,
    *,
    seed: int | None = None,
    noise_std: float | None = None,
    divergence_bound: float | None = None,
    fast_path: bool | None = None,
    progress: bool = False,
) -> SimulationResult:
    """Run ``rig`` with ``controller`` (None: passive) for ``duration`` s at step ``step``.

    ``disturbance``: None (the rig's configured signal), a :class:`DisturbanceSpec`, or
    samples d_0..d_N (N or N+1 values). ``seed``, ``noise_std`` and ``divergence_bound``
    default to the rig's settings; ``fast_path`` (default: the rig's) allows the compiled
    loop for linear controllers (A, B, C, D attributes, zero state after ``reset()``) and
    FMI CS slaves; it runs the controller's matrices in C, so the Python controller object's
    own state is not advanced by such a run. ``progress`` shows a tqdm bar on stderr.
    """
    h = float(rig.step if step is None else step)
    duration = float(rig.duration if duration is None else duration)
    if h <= 0 or duration <= 0:
        raise ConfigError(f"step ({h}) and duration ({duration}) must be > 0")
    n = int(round(duration / h))
    if n < 1 or abs(n * h - duration) > 1e-6 * duration:
        raise ConfigError(f"step {h} s does not divide duration {duration} s")
    controller = NullController(h) if controller is None else controller
    _check_sample_time(controller, h)
    d_rng, s_rng = rng_streams(rig.seed if seed is None else seed)
    dist = _disturbance(rig, disturbance, n, h, d_rng)
    noise = sensor_noise(rig.sensor_noise_std if noise_std is None else noise_std, n, s_rng)
    bound = float(rig.divergence_bound if divergence_bound is None else divergence_bound)
    use_fast = rig.fast_path if fast_path is None else fast_path
    rec = {name: np.full(n, np.nan) for name in COLUMNS[1:]}
    bar = _progress_bar(n, progress)
    run = _Run(
        rig,
        controller,
        n,
        h,
        dist,
        noise,
        bound,
        rig.coupling_flags(),
        rec,
        bar.update if bar is not None else (lambda _k: None),
    )
    t0 = time.perf_counter()
    try:
        rig.start(0.0)
        controller.reset()
        used_fast = _run_fast(run) if use_fast else False
        if not used_fast:
            _run_python(run)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    return _result(run, wall, used_fast)


def _progress_bar(n: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=n, unit="step", file=sys.stderr, mininterval=0.5, leave=False, desc="co-simulation"
    )


def _result(run: _Run, wall: float, used_fast: bool) -> SimulationResult:
    rows = run.k_stop + 1 if run.diverged else run.n
    data = {"time": np.arange(rows) * run.h}
    data.update({k: v[:rows] for k, v in run.rec.items()})
    frame = pd.DataFrame(data, columns=list(COLUMNS))
    if run.diverged:
        t = run.k_stop * run.h
        a = run.rec["acceleration_true"][run.k_stop]
        x, v = run.rec["displacement"][run.k_stop], run.rec["velocity"][run.k_stop]
        if np.isfinite([a, x, v]).all():
            what = f"|a| = {abs(a):.3g} m/s^2 passed the divergence bound {run.bound:.3g} m/s^2"
        else:
            what = "the response turned NaN/inf"
        msg = f"unstable: {what} at t = {t:.6g} s; run stopped, {rows} samples kept"
    else:
        msg = f"completed {run.n} steps of {run.h:g} s"
    return SimulationResult(
        data=frame,
        stable=not run.diverged,
        steps=run.k_stop,
        wall_time_s=wall,
        message=msg,
        step=run.h,
        fast_path=used_fast,
    )


# --- the Python loop ---------------------------------------------------------------------


def _python_setters(run: _Run) -> dict[str, Any]:
    """Getters/setters bound to the port value references (built once per run)."""
    rig = run.rig
    sp, s = rig.structure_ports, rig.structure
    in_port = "command_input" if rig.monolithic else "force_input"
    s_inputs = [sp.vr(in_port), sp.vr("disturbance_input")]
    io: dict[str, Any] = {
        "get_s": s.real_getter([sp.vr("displacement"), sp.vr("velocity"), sp.vr("acceleration")]),
        "set_s": s.real_setter(s_inputs),
        "slope_s": s.slope_setter(s_inputs) if run.flags & (INTERP_D | PREDICT_F) else None,
        "set_a": None,
        "get_a": None,
        "slope_a": None,
    }
    if rig.actuator is not None:
        ap, a = rig.actuator_ports, rig.actuator
        io["set_a"] = a.real_setter(
            [ap.vr("command_input"), ap.vr("host_displacement"), ap.vr("host_velocity")]
        )
        io["get_a"] = a.real_getter([ap.vr("force_output")])
        if run.flags & HOST_SLOPES:
            io["slope_a"] = a.slope_setter([ap.vr("host_displacement"), ap.vr("host_velocity")])
    return io


def _run_python(run: _Run) -> None:
    """The generic loop: any controller, any slave (FMI CS, ME, or a test fake)."""
    io = _python_setters(run)
    for k0 in range(0, run.n, CHUNK):
        k1 = min(k0 + CHUNK, run.n)
        try:
            _python_chunk(run, k0, k1, io)
        except _Diverged:
            run.diverged = True
            return
        run.progress(k1 - k0)
    run.k_stop = run.n


def _python_chunk(run: _Run, k0: int, k1: int, io: dict[str, Any]) -> None:
    """Steps k0 .. k1-1 in the documented order (see the module docstring)."""
    h, dist, noise, bound = run.h, run.dist, run.noise, run.bound
    rec = run.rec
    r_d, r_u, r_y, r_a = (
        rec[c] for c in ("disturbance", "control", "acceleration", "acceleration_true")
    )
    r_x, r_v, r_f = rec["displacement"], rec["velocity"], rec["force"]
    get_s, set_s, slope_s = io["get_s"], io["set_s"], io["slope_s"]
    set_a, get_a, slope_a = io["set_a"], io["get_a"], io["slope_a"]
    interp_d, predict = bool(run.flags & INTERP_D), bool(run.flags & PREDICT_F)
    ctrl_step = run.controller.step
    s_step = run.rig.structure.do_step
    a_step = run.rig.actuator.do_step if run.rig.actuator is not None else None
    isfinite, nan = math.isfinite, math.nan
    for k in range(k0, k1):
        out = get_s()
        x, v, a = out[0], out[1], out[2]
        y = a + noise[k]
        d = dist[k]
        r_d[k], r_y[k], r_a[k], r_x[k], r_v[k] = d, y, a, x, v
        if not abs(a) <= bound or not isfinite(x + v):
            run.k_stop = k
            raise _Diverged
        u = float(ctrl_step(y))
        t = k * h
        f_slope = 0.0
        if a_step is not None:
            set_a(u, x, v)
            if slope_a is not None:
                slope_a(v, a)
            force = get_a()[0]
            a_step(t, h)
            if predict:
                f_slope = (get_a()[0] - force) / h
            set_s(force, d)
        else:
            force = nan
            set_s(u, d)
        r_u[k], r_f[k] = u, force
        if slope_s is not None:
            slope_s(f_slope, (dist[k + 1] - d) / h if interp_d else 0.0)
        s_step(t, h)


# --- the compiled loop -------------------------------------------------------------------


def _run_fast(run: _Run) -> bool:
    """Run with the compiled loop if possible; False if the Python loop must run instead."""
    rig = run.rig
    lin = _linear(run.controller)
    handles = [s.fmi_handles() for s in rig.slaves]
    if lin is None or any(hd is None for hd in handles):
        return False
    lib = fastpath.load_library()
    if lib is None:
        return False
    sp = rig.structure_ports
    out_vr = [sp.vr("displacement"), sp.vr("velocity"), sp.vr("acceleration")]
    in_port = "command_input" if rig.monolithic else "force_input"
    s_c = fastpath.c_slave(handles[0], out_vr, [sp.vr(in_port), sp.vr("disturbance_input")])
    a_c = None
    if rig.actuator is not None:
        ap = rig.actuator_ports
        a_c = fastpath.c_slave(
            handles[1],
            [ap.vr("force_output")],
            [ap.vr("command_input"), ap.vr("host_displacement"), ap.vr("host_velocity")],
        )
    rec = fastpath.record_struct(run.rec)
    for k0 in range(0, run.n, CHUNK):
        k1 = min(k0 + CHUNK, run.n)
        status, k_stop, call, fmi_status = fastpath.run_chunk(
            lib, s_c, a_c, lin, run.dist, run.noise, run.h, k0, k1, run.bound, run.flags, rec
        )
        if status == fastpath.DIVERGED:
            run.k_stop, run.diverged = k_stop, True
            return True
        if status == fastpath.FMI_ERROR:
            _raise_fmi(rig, call, fmi_status, k_stop * run.h, run.h)
        run.progress(k1 - k0)
    run.k_stop = run.n
    return True


def _raise_fmi(rig: Rig, call: int, status: int, t: float, h: float) -> None:
    who, fn = fastpath.CALLS.get(call, ("structure", "an FMI call"))
    slave = rig.structure if who == "structure" else rig.actuator
    labels = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]
    label = labels[status] if 0 <= status < len(labels) else str(status)
    detail = slave.last_message() if hasattr(slave, "last_message") else ""
    where = f"(t={t:.6g} s, h={h:.6g} s)" if fn == "fmi2DoStep" else f"at t={t:.6g} s"
    raise SimulationError(
        f"{slave.source} ({slave.name}): {fn}{where} returned fmi2{label}{detail}"
    )
