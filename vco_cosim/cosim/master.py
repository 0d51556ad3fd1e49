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
compiled loop (:mod:`vco_cosim.cosim.fastpath`) for FMI CS slaves with a library
controller (its C kernel, control/c/vco_ctl.c). Both give the same numbers
(tests/cosim/test_fmu_runs.py).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from vco_cosim.cosim import fastpath
from vco_cosim.cosim.record import (
    COLUMNS,
    Growth,
    MemorySink,
    RecordSink,
    RecordStats,
    sustained_growth,
)
from vco_cosim.cosim.rig import Rig
from vco_cosim.cosim.signals import (
    RECORD_SIGNALS,
    ArrayDisturbance,
    DisturbanceSpec,
    DisturbanceStream,
    NoiseStream,
    rng_streams,
)
from vco_cosim.errors import ConfigError, SimulationError
from vco_cosim.metrics import performance_index

if TYPE_CHECKING:  # only MemorySink.frame makes a DataFrame: a run into a file needs no pandas
    import pandas as pd

__all__ = ["COLUMNS", "NullController", "SimulationResult", "performance_index", "simulate"]

L_INTERVAL = 1000
#: steps of the first chunk; a chunk that took less than GROW_BELOW_S makes the next one
#: 2, 4, ... times as long, up to MAX_CHUNK (every chunk a multiple of CHUNK, itself one of
#: L_INTERVAL: the index L and the RMS figures of a chunked record are bit-identical
#: whatever the chunking)
CHUNK = 4000
MAX_CHUNK = 16 * CHUNK
#: a chunk shorter than this (wall seconds) grows the next one, by the largest power of two
#: (at least 2) that keeps it under this at the same pace: the per-chunk overhead (~50 us)
#: fades on fast loops, a fast run of 40,000 steps takes 2 chunks, while a slow one still
#: moves the progress bar every chunk
GROW_BELOW_S = 0.05
#: coupling flags (Rig.coupling_flags): interpolate the disturbance, predict the actuator
#: force's slope over the step, give the actuator the host motion's slopes
INTERP_D, PREDICT_F, HOST_SLOPES = 1, 2, 4
#: the recorded signals whose growth before an FMU error makes it a divergence
GROWTH_SIGNALS = ("acceleration", "acceleration_true", "displacement", "velocity", "control",
                  "force")  # fmt: skip
SIGNAL_NAMES = {
    "acceleration": "measured acceleration",
    "acceleration_true": "acceleration",
    "displacement": "displacement",
    "velocity": "velocity",
    "control": "control (coil command)",
    "force": "actuator force",
}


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


@dataclass
class SimulationResult:
    """How one run ended, its summary figures, and its record (``data``: a DataFrame, or
    None when the record went to a sink given to :func:`simulate`)."""

    data: pd.DataFrame | None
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
    stats: RecordStats | None = None

    @property
    def simulated_time_s(self) -> float:
        return self.steps * self.step

    def summary(self) -> dict[str, Any]:
        """Figures of the run: RMS values, index L per 1000 samples, stability, timing."""
        stats = self.stats if self.stats is not None else _stats_of(self.data, self.step)
        wall = self.wall_time_s
        return {
            "rms_acceleration": stats.rms("acceleration"),
            "rms_acceleration_true": stats.rms("acceleration_true"),
            "rms_control": stats.rms("control"),
            "rms_disturbance": stats.rms("disturbance"),
            "L": stats.index_L().tolist(),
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


def _stats_of(data: pd.DataFrame | None, step: float) -> RecordStats:
    """Figures of a record given as a table (a result built by hand)."""
    if data is None:
        raise ValueError("a result without data needs its stats")
    stats = RecordStats(len(data), step, L_INTERVAL)
    stats.add(0, len(data), {c: data[c].to_numpy(dtype=float) for c in COLUMNS})
    return stats


class _Diverged(Exception):
    pass


@dataclass
class _Run:
    """Everything one run needs, prepared before the first step."""

    rig: Rig
    controller: Any
    n: int
    h: float
    dist: Any  # window(k0, k1) -> d_k0 .. d_k1
    noise: NoiseStream
    bound: float
    flags: int
    #: the current chunk's record rows: views of the memory sink's columns (written in
    #: place), else of ``spare``, reused chunk after chunk
    buf: dict[str, np.ndarray]
    spare: dict[str, np.ndarray] | None
    sink: RecordSink
    stats: RecordStats
    progress: Callable[[int], None]
    k_stop: int = 0
    diverged: bool = False
    cause: str = ""  # what diverged (for the message)
    last: dict[str, float] = field(default_factory=dict)  # the last row kept
    write_s: float = 0.0  # wall time spent in the sink


def _disturbance(rig: Rig, disturbance: Any, n: int, h: float, rng: np.random.Generator) -> Any:
    """d_0 .. d_n (as a stream) from the rig's spec, a given spec, or given samples."""
    if disturbance is None:
        disturbance = rig.disturbance
    if isinstance(disturbance, DisturbanceSpec):
        return DisturbanceStream(disturbance, n, h, rng, rig.band)
    d = np.asarray(disturbance, dtype=float).ravel()
    if d.size == n:
        d = np.append(d, d[-1])
    if d.size != n + 1:
        raise ConfigError(f"disturbance: {d.size} samples given, the run needs {n + 1}")
    if not np.all(np.isfinite(d)):
        raise ConfigError(
            f"disturbance: sample {int(np.flatnonzero(~np.isfinite(d))[0])} is not finite"
        )
    return ArrayDisturbance(d)


def _check_sample_time(controller: Any, h: float) -> None:
    ts = getattr(controller, "sample_time", h)
    if not math.isclose(float(ts), h, rel_tol=1e-9):
        raise ConfigError(f"controller sample_time {ts} s differs from the step {h} s")


def steps_of(duration: float, h: float) -> int:
    """The number of steps of ``duration`` at step ``h`` (ConfigError unless whole)."""
    if h <= 0 or duration <= 0:
        raise ConfigError(f"step ({h}) and duration ({duration}) must be > 0")
    n = int(round(duration / h))
    if n < 1 or abs(n * h - duration) > 1e-6 * duration:
        raise ConfigError(f"step {h} s does not divide duration {duration} s")
    return n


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
    sink: RecordSink | None = None,
) -> SimulationResult:
    """Run ``rig`` with ``controller`` (None: passive) for ``duration`` s at step ``step``.

    ``disturbance``: None (the rig's configured signal), a :class:`DisturbanceSpec`, or
    samples d_0..d_N (N or N+1 values). ``seed``, ``noise_std`` and ``divergence_bound``
    default to the rig's settings; ``fast_path`` (default: the rig's) allows the compiled
    loop for library controllers (linear ones with A, B, C, D attributes and zero state
    after ``reset()``, smc, adaptive-lqr) and FMI CS slaves; it runs the controller in its C
    kernel, so the Python controller object's own state is not advanced by such a run
    (adaptive-lqr's ``history`` and ``evaluations`` are: the block closes each evaluation).
    ``progress`` shows a tqdm bar on stderr.

    The record goes chunk by chunk to ``sink`` (``append(k0, k1, arrays)``, then
    ``close()``; ``abort()`` instead, if it has one, when an exception ends the run); by
    default it is kept in memory as ``result.data``. The summary figures are accumulated
    on the way either way (``result.stats``), so memory does not grow with the duration.
    ``wall_time_s`` is the co-simulation's; the time spent in the sink is
    ``extra["record_write_s"]``.

    Stability (``result.stable``): the run stops, keeping its record, when |a| passes the
    divergence bound, when x, v, a, the command u or the actuator force turns NaN/inf, or
    when an FMU call fails after a signal grew (:func:`~vco_cosim.cosim.record.
    sustained_growth`; without such growth an FMU failure is a SimulationError). A run that
    completes is unstable too if its index L (3.57) shows sustained growth at the end.
    """
    try:
        return _simulate(
            rig, controller, duration, step, disturbance, seed, noise_std, divergence_bound,
            fast_path, progress, sink,
        )  # fmt: skip
    except BaseException:
        if sink is not None:
            getattr(sink, "abort", sink.close)()
        raise


def _simulate(
    rig: Rig,
    controller: Any | None,
    duration: float | None,
    step: float | None,
    disturbance: Any,
    seed: int | None,
    noise_std: float | None,
    divergence_bound: float | None,
    fast_path: bool | None,
    progress: bool,
    sink: RecordSink | None,
) -> SimulationResult:
    h = float(rig.step if step is None else step)
    duration = float(rig.duration if duration is None else duration)
    n = steps_of(duration, h)
    controller = NullController(h) if controller is None else controller
    _check_sample_time(controller, h)
    d_rng, s_rng = rng_streams(rig.seed if seed is None else seed)
    dist = _disturbance(rig, disturbance, n, h, d_rng)
    noise = NoiseStream(rig.sensor_noise_std if noise_std is None else noise_std, s_rng)
    bound = float(rig.divergence_bound if divergence_bound is None else divergence_bound)
    use_fast = rig.fast_path if fast_path is None else fast_path
    memory = MemorySink(n) if sink is None else None
    kept = memory.columns if memory is not None else None  # the envelope comes from it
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
        {},
        None if memory is not None else {c: np.empty(min(MAX_CHUNK, n)) for c in RECORD_SIGNALS},
        memory if memory is not None else sink,
        RecordStats(n, h, L_INTERVAL, rms_group=CHUNK // L_INTERVAL, record=kept),
        bar.update if bar is not None else (lambda _k: None),
    )
    t0 = time.perf_counter()
    try:
        rig.start(0.0)
        controller.reset()
        used_fast = _run_fast(run) if use_fast else False
        if not used_fast:
            _run_python(run)
        t_close = time.perf_counter()
        run.sink.close()
        run.write_s += time.perf_counter() - t_close
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0 - run.write_s
    return _result(run, wall, used_fast, memory)


def _progress_bar(n: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=n, unit="step", file=sys.stderr, mininterval=0.5, leave=False, desc="co-simulation"
    )


# --- chunks, divergence and growth ----------------------------------------------------------


def _run_chunks(run: _Run, chunk: Callable[[int, int, np.ndarray, np.ndarray], None]) -> None:
    """Steps 0 .. n-1 in chunks (CHUNK steps, growing while they are quick: see
    GROW_BELOW_S): signals generated per chunk, the record handed on."""
    k0, size = 0, CHUNK
    while k0 < run.n:
        k1 = min(k0 + size, run.n)
        t_chunk = time.perf_counter()
        d, noise = run.dist.window(k0, k1), run.noise.chunk(k0, k1)
        run.buf = _chunk_rows(run, k0, k1)
        try:
            chunk(k0, k1, d, noise)
        except _Diverged:
            _emit(run, k0, run.k_stop + 1)
            run.diverged = True
            return
        except SimulationError as exc:
            _emit(run, k0, run.k_stop + 1)
            if not _fmu_error_after_growth(run, exc):
                raise
            return
        _emit(run, k0, k1)
        run.progress(k1 - k0)
        size = _next_size(size, time.perf_counter() - t_chunk)
        k0 = k1
    run.k_stop = run.n
    _check_growth(run)


def _next_size(size: int, elapsed: float) -> int:
    """Steps of the chunk after one of ``size`` steps that took ``elapsed`` s: if that was
    under GROW_BELOW_S, ``size`` doubled, and doubled again while the next chunk would still
    take less than GROW_BELOW_S at the same pace; at most MAX_CHUNK."""
    if elapsed < GROW_BELOW_S:
        size, elapsed = 2 * size, 2 * elapsed
        while size < MAX_CHUNK and 2 * elapsed < GROW_BELOW_S:
            size, elapsed = 2 * size, 2 * elapsed
    return min(size, MAX_CHUNK)


def _chunk_rows(run: _Run, k0: int, k1: int) -> dict[str, np.ndarray]:
    """The record rows of steps k0 .. k1-1, NaN until written (what a stopped step leaves
    unset stays NaN): in the memory sink itself (its rows start NaN), else in the spare
    buffers."""
    if run.spare is None:
        assert isinstance(run.sink, MemorySink)
        return {c: run.sink.columns[c][k0:k1] for c in RECORD_SIGNALS}
    rows = {c: v[: k1 - k0] for c, v in run.spare.items()}
    for column in rows.values():
        column.fill(np.nan)
    return rows


def _emit(run: _Run, k0: int, k1: int) -> None:
    """Rows k0 .. k1-1 of the chunk buffers to the sink and the figures."""
    rows = k1 - k0
    arrays = {"time": np.arange(k0, k1) * run.h}
    arrays.update({c: v[:rows] for c, v in run.buf.items()})
    t0 = time.perf_counter()
    run.sink.append(k0, k1, arrays)
    run.write_s += time.perf_counter() - t0
    run.stats.add(k0, k1, arrays)
    if rows:
        run.last = {c: float(v[-1]) for c, v in arrays.items()}


def _growth(run: _Run, column: str, partial: bool) -> Growth | None:
    stats = run.stats
    return sustained_growth(stats.energies(column, partial), stats.energies("disturbance", partial))


def _growth_text(run: _Run, column: str, g: Growth) -> str:
    t0 = g.first * L_INTERVAL * run.h
    how = "past the float range (its squares overflow)" if math.isinf(g.factor) else (
        f"{g.factor:.3g}x"
    )  # fmt: skip
    return (
        f"the {SIGNAL_NAMES[column]} grew {how} over the last {g.intervals} interval(s) of"
        f" {L_INTERVAL} samples (from t = {t0:.6g} s) while the disturbance did not"
    )


def _fmu_error_after_growth(run: _Run, exc: SimulationError) -> bool:
    """An FMU failure that follows growth of a signal is the loop diverging (kept)."""
    for column in GROWTH_SIGNALS:
        g = _growth(run, column, partial=True)
        if g is not None:
            run.diverged = True
            run.cause = f"{exc} after {_growth_text(run, column, g)}"
            return True
    return False


def _check_growth(run: _Run) -> None:
    """A completed run whose L (3.57) grows at its end is unstable (record kept whole)."""
    g = _growth(run, "acceleration", partial=False)
    if g is not None:
        run.diverged = True
        run.cause = f"sustained growth of L (3.57): {_growth_text(run, 'acceleration', g)}"


def _divergence_cause(run: _Run) -> str:
    """Which signal of the last row stopped the run."""
    row = run.last
    a = row.get("acceleration_true", math.nan)
    for column in ("displacement", "velocity", "acceleration_true", "control"):
        if not math.isfinite(row.get(column, math.nan)):
            return f"the {SIGNAL_NAMES[column]} turned NaN/inf"
        if column == "acceleration_true" and not abs(a) <= run.bound:
            return f"|a| = {abs(a):.3g} m/s^2 passed the divergence bound {run.bound:.3g} m/s^2"
    return f"the {SIGNAL_NAMES['force']} turned NaN/inf"


def _result(run: _Run, wall: float, used_fast: bool, memory: MemorySink | None) -> SimulationResult:
    completed = run.k_stop == run.n
    rows = run.n if completed else run.k_stop + 1
    if not run.diverged:
        msg = f"completed {run.n} steps of {run.h:g} s"
    elif completed:
        msg = f"unstable: {run.cause}; the run completed, {rows} samples kept"
    else:
        what = run.cause or _divergence_cause(run)
        t = run.k_stop * run.h
        msg = f"unstable: {what} at t = {t:.6g} s; run stopped, {rows} samples kept"
    return SimulationResult(
        data=memory.frame() if memory is not None else None,
        stable=not run.diverged,
        steps=run.k_stop,
        wall_time_s=wall,
        message=msg,
        step=run.h,
        fast_path=used_fast,
        extra={"record_write_s": run.write_s},
        stats=run.stats,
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
    _run_chunks(run, lambda k0, k1, d, noise: _python_chunk(run, k0, k1, d, noise, io))


def _python_chunk(
    run: _Run, k0: int, k1: int, dist: np.ndarray, noise: np.ndarray, io: dict[str, Any]
) -> None:
    """Steps k0 .. k1-1 in the documented order (see the module docstring); ``dist`` and
    ``noise`` and the record buffers are indexed from k0."""
    h, bound = run.h, run.bound
    buf = run.buf
    r_d, r_u, r_y, r_a = (
        buf[c] for c in ("disturbance", "control", "acceleration", "acceleration_true")
    )
    r_x, r_v, r_f = buf["displacement"], buf["velocity"], buf["force"]
    get_s, set_s, slope_s = io["get_s"], io["set_s"], io["slope_s"]
    set_a, get_a, slope_a = io["set_a"], io["get_a"], io["slope_a"]
    interp_d, predict = bool(run.flags & INTERP_D), bool(run.flags & PREDICT_F)
    ctrl_step = run.controller.step
    s_step = run.rig.structure.do_step
    a_step = run.rig.actuator.do_step if run.rig.actuator is not None else None
    isfinite, nan = math.isfinite, math.nan
    j = 0
    try:
        for j in range(k1 - k0):
            out = get_s()
            x, v, a = out[0], out[1], out[2]
            y = a + noise[j]
            d = dist[j]
            r_d[j], r_y[j], r_a[j], r_x[j], r_v[j] = d, y, a, x, v
            if not abs(a) <= bound or not isfinite(x) or not isfinite(v):
                raise _Diverged
            u = float(ctrl_step(y))
            r_u[j] = u
            if not isfinite(u):
                raise _Diverged
            t = (k0 + j) * h
            f_slope = 0.0
            if a_step is not None:
                set_a(u, x, v)
                if slope_a is not None:
                    slope_a(v, a)
                force = get_a()[0]
                r_f[j] = force
                if not isfinite(force):
                    raise _Diverged
                a_step(t, h)
                if predict:
                    f_slope = (get_a()[0] - force) / h
                set_s(force, d)
            else:
                r_f[j] = nan
                set_s(u, d)
            if slope_s is not None:
                slope_s(f_slope, (dist[j + 1] - d) / h if interp_d else 0.0)
            s_step(t, h)
    except (_Diverged, SimulationError):
        run.k_stop = k0 + j
        raise


# --- the compiled loop -------------------------------------------------------------------


def _run_fast(run: _Run) -> bool:
    """Run with the compiled loop if possible; False if the Python loop must run instead."""
    rig = run.rig
    params = fastpath.kernel_params(run.controller)
    handles = [s.fmi_handles() for s in rig.slaves]
    if params is None or any(hd is None for hd in handles):
        return False
    lib = fastpath.load_library()
    lin = None if lib is None else fastpath.kernel_controller(lib, params)
    if lin is None:
        return False
    sp = rig.structure_ports
    out_vr = [sp.vr("displacement"), sp.vr("velocity"), sp.vr("acceleration")]
    in_port = "command_input" if rig.monolithic else "force_input"
    vrs = [(out_vr, [sp.vr(in_port), sp.vr("disturbance_input")])]
    if rig.actuator is not None:
        ap = rig.actuator_ports
        vrs.append(
            (
                [ap.vr("force_output")],
                [ap.vr("command_input"), ap.vr("host_displacement"), ap.vr("host_velocity")],
            )
        )
    if any(vr >> 32 for pair in vrs for vr in (*pair[0], *pair[1])):
        return False  # an FMI 3 array element (virtual value reference): the Python loop
    s_c = fastpath.c_slave(handles[0], *vrs[0])
    a_c = fastpath.c_slave(handles[1], *vrs[1]) if rig.actuator is not None else None

    def steps(k0: int, k1: int, j0: int, dist: np.ndarray, noise: np.ndarray) -> Any:
        rec = fastpath.record_struct(run.buf, j0)  # one per chunk (or VCO-LQR-A window)
        return fastpath.run_chunk(
            lib, s_c, a_c, lin, dist[j0:], noise[j0:], run.h, k0, k1, run.bound, run.flags, rec
        )

    run_steps = fastpath.window_runner(lin, run.controller, steps)

    def chunk(k0: int, k1: int, dist: np.ndarray, noise: np.ndarray) -> None:
        status, k_stop, call, fmi_status = run_steps(k0, k1, 0, dist, noise)
        if status == fastpath.DIVERGED:
            run.k_stop = k_stop
            raise _Diverged
        if status == fastpath.FMI_ERROR:
            run.k_stop = k_stop
            raise _fmi_error(rig, call, fmi_status, k_stop * run.h, run.h)

    _run_chunks(run, chunk)
    return True


def _fmi_error(rig: Rig, call: int, status: int, t: float, h: float) -> SimulationError:
    who, fn = fastpath.CALLS.get(call, ("structure", "an FMI call"))
    slave = rig.structure if who == "structure" else rig.actuator
    own = getattr(slave, "step_failure", None)  # an adapter's own message (me_compiled)
    if own is not None and own():
        return SimulationError(own())
    labels = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]
    label = labels[status] if 0 <= status < len(labels) else str(status)
    detail = slave.last_message() if hasattr(slave, "last_message") else ""
    where = f"(t={t:.6g} s, h={h:.6g} s)" if fn == "fmi2DoStep" else f"at t={t:.6g} s"
    return SimulationError(
        f"{slave.source} ({slave.name}): {fn}{where} returned fmi2{label}{detail}"
    )
