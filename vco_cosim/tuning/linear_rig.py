"""Fast path for linear rigs: the master's sampled-data step as one discrete state-space.

A rig whose FMUs are linear time-invariant (the RCO, S1, Structure#5, the plates) is
linearised once (:func:`vco_cosim.analysis.linearize_fmu`, exact Jacobians), and the
master's step order (docs/architecture.md, :mod:`vco_cosim.cosim.master`) is reproduced
with exact discretisations instead of the FMUs' RK4 substeps. With the master's coupling
flags (disturbance slope, actuator-force predictor, host-motion slopes) one step is:

    [x_k, v_k, a_k] = Cs xs_k + Ds [F_in, d_in]        (inputs as left by the last step)
    F_k   = Ca xa_k + Da [u_k, x_k, v_k]
    xa_{k+1} = Phi_a xa_k + Gam_a [u_k, x_k, v_k] + h Lam_a [0, v_k, a_k]   (host slopes)
    F_end = Ca xa_{k+1} + Da [u_k, x_k + h v_k, v_k + h a_k]              (predictor)
    xs_{k+1} = Phi_s xs_k + Gam_s [F_k, d_k] + h Lam_s [(F_end - F_k)/h, (d_{k+1} - d_k)/h]

with F_in, d_in <- F_end, d_{k+1} (the FMU leaves an interpolated input at its end value).
Lam is the first-order-hold integral of :func:`vco_cosim.analysis.frf.foh_discretize`.
Every line is linear, so the step is ``r_{k+1} = A r_k + B [u_k, d_k, d_{k+1}]`` with
``r = [xs, xa, F_in, d_in]``; its matrices are read off by applying the step to unit
vectors. Closing the loop with a discrete controller gives one state-space driven by
``[d_k, d_{k+1}, n_k]`` (n: sensor noise), simulated by a small compiled kernel (``c/dss.c``).

For the project's FMUs the discretisation is the map of their CS doStep, read from
fmus/manifest.json (matched by file name and GUID): ``stepping = "exact"`` FMUs discretise
exactly (the expm above), ``stepping = "rk4"`` ones integrate with classical RK4 in
ceil(h / max_step) substeps (:func:`rk4_map`). So the fast path equals the FMU
co-simulation for the same seed to rounding (tests/tuning/test_linear_rig.py); other FMUs
are integrated exactly. :func:`check_against_master` measures the agreement at run time, so a
rig that is not linear time-invariant is caught.
"""

from __future__ import annotations

import ctypes
import glob
import os
from ctypes import POINTER, c_double, c_long
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.analysis.frf import foh_discretize
from vco_cosim.ckernel import kernel_function
from vco_cosim.errors import SimulationError

SOURCE = Path(__file__).with_name("c") / "dss.c"
#: master coupling flags (vco_cosim.cosim.master): disturbance slope, force slope, host slopes
INTERP_D, PREDICT_F, HOST_SLOPES = 1, 2, 4
#: closed-loop output rows
OUTPUTS = ("acceleration", "control", "acceleration_true", "displacement", "velocity", "force")
_PD = POINTER(c_double)


# --------------------------------------------------------------------------- BLAS threads


def limit_blas_threads(n: int = 1) -> bool:
    """Set the OpenBLAS thread count of numpy's and scipy's bundled libraries (best effort).

    On small (4x4 ... 12x12) problems OpenBLAS's thread pool makes LAPACK calls ~15x
    slower on a 2-core machine (a CARE solve: 32 ms threaded, 2 ms single-threaded).
    """
    import numpy
    import scipy

    done = False
    for pkg in (numpy, scipy):
        for lib in glob.glob(os.path.dirname(pkg.__file__) + ".libs/*openblas*"):
            try:
                handle = ctypes.CDLL(lib)
            except OSError:
                continue
            for name in (
                "scipy_openblas_set_num_threads64_",
                "scipy_openblas_set_num_threads",
                "openblas_set_num_threads",
            ):
                fn = getattr(handle, name, None)
                if fn is not None:
                    fn(int(n))
                    done = True
                    break
    return done


# --------------------------------------------------------------------------- the kernel


@cache
def _kernel() -> Any | None:
    """The compiled dss_run, or None (then a numpy loop runs instead)."""
    args = [c_long] * 4 + [_PD] * 7 + [c_double, c_long, POINTER(c_long)]
    return kernel_function(SOURCE, "dss", "dss_run", args, "-O3")


def _c(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def dss_run(
    sys: tuple[np.ndarray, ...],
    x: np.ndarray,
    e: np.ndarray,
    bound: float = np.inf,
    row: int = -1,
) -> tuple[np.ndarray, int]:
    """Outputs (n, ny) of ``x+ = A x + B e, y = C x + D e``; x is updated in place.

    Returns (y, k_stop): the run stops at the first k with |y_k[row]| > bound or a
    non-finite output (rows after k_stop are NaN).
    """
    a, b, c, d = (_c(m) for m in sys)
    e = _c(np.atleast_2d(e) if e.ndim > 1 else e[:, None])
    n, ne = e.shape
    nx, ny = a.shape[0], c.shape[0]
    y = np.full((n, ny), np.nan)
    fn = _kernel()
    if fn is None:
        return y, _numpy_run((a, b, c, d), x, e, y, bound, row)
    k_stop = c_long(0)
    ptr = [m.ctypes.data_as(_PD) for m in (a, b, c, d, x, e, y)]
    if not (x.dtype == np.float64 and x.flags.c_contiguous):
        raise TypeError("x must be a contiguous float64 array")
    fn(n, nx, ne, ny, *ptr, float(bound), int(row), ctypes.byref(k_stop))
    return y, int(k_stop.value)


def _numpy_run(sys: tuple, x: np.ndarray, e: np.ndarray, y: np.ndarray, bound, row) -> int:
    a, b, c, d = sys
    for k in range(e.shape[0]):
        yk = c @ x + d @ e[k]
        y[k] = yk
        if not np.all(np.isfinite(yk)) or (row >= 0 and abs(yk[row]) > bound):
            return k
        x[:] = a @ x + b @ e[k]
    return e.shape[0]


# --------------------------------------------------------------------------- rig model


@dataclass(frozen=True)
class Continuous:
    """x' = A x + B v, z = C x + D v (one FMU's linearisation)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def rk4_map(A: np.ndarray, B: np.ndarray, h: float, n_sub: int) -> tuple[np.ndarray, ...]:
    """The exact map of ``n_sub`` classical RK4 substeps over h for x' = A x + B v(s),
    v(s) = v0 + v1 s (the project's FMU doStep, fmu/c/vco_fmi2.c): (Phi, Gam, Lam_h) with
    x(h) = Phi x0 + Gam v0 + Lam_h v1. RK4 is linear in (x0, v0, v1), so the map is
    obtained by stepping their coefficient matrices."""
    n, m = B.shape
    dt = h / n_sub
    x = np.hstack([np.eye(n), np.zeros((n, 2 * m))])  # coefficients of [x0, v0, v1]
    eye_m = np.eye(m)
    for sub in range(n_sub):
        ks = []
        for j, off in enumerate((0.0, 0.5, 0.5, 1.0)):
            xs = x if j == 0 else x + off * dt * ks[-1]
            t = (sub + off) * dt
            v = np.hstack([np.zeros((m, n)), eye_m, t * eye_m])
            ks.append(A @ xs + B @ v)
        x = x + dt / 6.0 * (ks[0] + 2.0 * ks[1] + 2.0 * ks[2] + ks[3])
    return x[:, :n], x[:, n : n + m], x[:, n + m :]


@dataclass(frozen=True)
class _Discrete:
    phi: np.ndarray
    gam: np.ndarray
    lam_h: np.ndarray  # h * Lambda: response to an input ramping with unit slope
    C: np.ndarray
    D: np.ndarray

    @classmethod
    def of(cls, m: Continuous, h: float, n_sub: int | None = None) -> _Discrete:
        """Exact (expm) discretisation, or the FMU's RK4 with n_sub substeps."""
        if n_sub is not None:
            return cls(*rk4_map(m.A, m.B, h, n_sub), m.C, m.D)
        phi, gam, lam = foh_discretize(m.A, m.B, h)
        return cls(phi, gam, h * lam, m.C, m.D)


@dataclass(frozen=True)
class SampledRig:
    """The master's step for a linear rig: r+ = A r + B [u_k, d_k, d_{k+1}],
    [x_k, v_k, a_k, F_k] = C r + D [u_k, d_k, d_{k+1}] (F: actuator force, 0 if monolithic)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    h: float
    flags: int
    monolithic: bool

    @classmethod
    def coupled(
        cls,
        structure: Continuous,
        actuator: Continuous,
        h: float,
        flags: int,
        substeps: tuple[int | None, int | None] = (None, None),
    ) -> SampledRig:
        """Structure (inputs [F, d], outputs [x, v, a]) + actuator ([u, x, v] -> [F]).

        ``substeps``: RK4 substeps of each FMU's doStep (None: exact integration)."""
        s, a = _Discrete.of(structure, h, substeps[0]), _Discrete.of(actuator, h, substeps[1])
        ns, na = s.phi.shape[0], a.phi.shape[0]

        def step(r: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            xs, xa, f_in, d_in = r[:ns], r[ns : ns + na], r[ns + na], r[ns + na + 1]
            u, d0, d1 = w
            x, v, acc = s.C @ xs + s.D @ np.array([f_in, d_in])
            ua0 = np.array([u, x, v])
            ua1 = np.array([0.0, v, acc]) if flags & HOST_SLOPES else np.zeros(3)
            force = float((a.C @ xa + a.D @ ua0)[0])
            xa1 = a.phi @ xa + a.gam @ ua0 + a.lam_h @ ua1
            f_end = float((a.C @ xa1 + a.D @ (ua0 + h * ua1))[0]) if flags & PREDICT_F else force
            d_end = d1 if flags & INTERP_D else d0
            slopes = np.array([f_end - force, d_end - d0]) / h
            xs1 = s.phi @ xs + s.gam @ np.array([force, d0]) + s.lam_h @ slopes
            return np.concatenate([xs1, xa1, [f_end, d_end]]), np.array([x, v, acc, force])

        return cls(*_jacobians(step, ns + na + 2), h, flags, False)

    @classmethod
    def monolithic_rig(
        cls, rig: Continuous, h: float, flags: int, substeps: int | None = None
    ) -> SampledRig:
        """A rig FMU: inputs [u, d], outputs [x, v, a]; u held, d ramped if INTERP_D."""
        s = _Discrete.of(rig, h, substeps)
        ns = s.phi.shape[0]

        def step(r: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            xs, u_in, d_in = r[:ns], r[ns], r[ns + 1]
            u, d0, d1 = w
            x, v, acc = s.C @ xs + s.D @ np.array([u_in, d_in])
            d_end = d1 if flags & INTERP_D else d0
            xs1 = (
                s.phi @ xs + s.gam @ np.array([u, d0]) + s.lam_h @ np.array([0.0, (d_end - d0) / h])
            )
            return np.concatenate([xs1, [u, d_end]]), np.array([x, v, acc, 0.0])

        return cls(*_jacobians(step, ns + 2), h, flags, True)

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def close(self, controller: Any) -> tuple[np.ndarray, ...]:
        """Closed loop with a discrete controller u_k = Cc xi + Dc y_k, y_k = a_k + n_k.

        State [r, xi], inputs [d_k, d_{k+1}, n_k], outputs :data:`OUTPUTS`.
        """
        ac, bc, cc, dc = controller_matrices(controller)
        nr, nc = self.order, ac.shape[0]
        c_a = self.C[2:3]  # a_k = c_a r (no feedthrough from this step's inputs)
        b_u, b_d = self.B[:, :1], self.B[:, 1:]
        k_z = np.hstack([dc @ c_a, cc])  # u_k = k_z z + dc n_k
        a_cl = np.block([[self.A, np.zeros((nr, nc))], [bc @ c_a, ac]]) + np.vstack(
            [b_u @ k_z, np.zeros((nc, nr + nc))]
        )
        b_cl = np.block([[b_d, b_u @ dc], [np.zeros((nc, 2)), bc]])
        zc = np.zeros((1, nc))
        c_cl = np.vstack(
            [np.hstack([c_a, zc]), k_z, np.hstack([c_a, zc]), np.hstack([self.C[0:1], zc]),
             np.hstack([self.C[1:2], zc]), np.hstack([self.C[3:4], zc]) + self.D[3, 0] * k_z]
        )  # fmt: skip
        d_cl = np.zeros((6, 3))
        d_cl[0, 2] = 1.0
        d_cl[1, 2] = dc[0, 0]
        d_cl[5, :2] = self.D[3, 1:]
        d_cl[5, 2] = self.D[3, 0] * dc[0, 0]
        return a_cl, b_cl, c_cl, d_cl


def _jacobians(step: Any, nr: int) -> tuple[np.ndarray, ...]:
    """(A, B, C, D) of a linear step(r, w) -> (r+, z) with w = [u, d_k, d_{k+1}]."""
    cols_r = [step(np.eye(nr)[j], np.zeros(3)) for j in range(nr)]
    cols_w = [step(np.zeros(nr), np.eye(3)[j]) for j in range(3)]
    a = np.column_stack([c[0] for c in cols_r])
    c = np.column_stack([c[1] for c in cols_r])
    b = np.column_stack([c[0] for c in cols_w])
    d = np.column_stack([c[1] for c in cols_w])
    return a, b, c, d


def controller_matrices(controller: Any | None) -> tuple[np.ndarray, ...]:
    """(Ac, Bc, Cc, Dc) of a linear SISO controller (None: u = 0)."""
    if controller is None:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1))
    a = np.asarray(controller.A, dtype=float)
    n = 0 if a.size == 0 else a.shape[0]
    return (
        a.reshape(n, n),
        np.asarray(controller.B, dtype=float).reshape(n, 1),
        np.asarray(controller.C, dtype=float).reshape(1, n),
        np.asarray(controller.D, dtype=float).reshape(1, 1),
    )


# --------------------------------------------------------------------------- building


def fmu_substeps(slave: Any, h: float) -> int | None:
    """RK4 substeps of one doStep of h for an RK4-stepping FMU built by this project (found
    in the FMU manifest by file name and GUID), else None (exact stepping, or an unknown
    integrator: integrate exactly)."""
    import math

    from vco_cosim.fmu.manifest import read_fmu_manifest

    path = Path(slave.path)
    manifest = read_fmu_manifest(path.parent) or {}
    guid = getattr(getattr(slave, "md", None), "guid", None)
    for entry in manifest.get("fmus", []):
        if entry.get("file") != path.name or entry.get("guid") != guid:
            continue
        if entry.get("stepping", "rk4") == "rk4" and entry.get("max_step"):
            return max(1, math.ceil(h / float(entry["max_step"]) - 1e-9))
    return None


def sampled_rig_from_rig(rig: Any, h: float | None = None, integrator: str = "fmu") -> SampledRig:
    """Linearise the FMUs of an open :class:`~vco_cosim.cosim.rig.Rig` (ME interface).

    ``integrator="fmu"`` reproduces the project FMUs' RK4 doStep exactly (so the fast path
    equals the co-simulation to rounding); "exact" integrates the linear model exactly.
    """
    from vco_cosim.analysis.linear_rig import rig_models

    h = float(rig.step if h is None else h)
    flags = rig.coupling_flags()
    models = rig_models(rig)
    if rig.monolithic:
        a, b, c, d = models.main.linearize()  # outputs [a, x, v]
        m = Continuous(a, b, c[[1, 2, 0]], d[[1, 2, 0]])  # -> [x, v, a]
        sub = fmu_substeps(rig.structure, h) if integrator == "fmu" else None
        return SampledRig.monolithic_rig(m, h, flags, sub)
    ms, ma = models.main.linearize(), models.actuator.linearize()  # [x, v, a]; [F]
    subs = (None, None)
    if integrator == "fmu":
        subs = (fmu_substeps(rig.structure, h), fmu_substeps(rig.actuator, h))
    return SampledRig.coupled(Continuous(*ms), Continuous(*ma), h, flags, subs)


@dataclass(frozen=True)
class LinearRig:
    """A linearised rig plus the run settings the master would use (picklable)."""

    model: SampledRig
    disturbance: Any  # DisturbanceSpec
    band: tuple[float, float]
    sensor_noise_std: float
    seed: int
    duration: float
    divergence_bound: float
    actuator_nominal: dict[str, float]

    @property
    def h(self) -> float:
        return self.model.h

    @classmethod
    def from_config(cls, cfg: Any, integrator: str = "fmu") -> LinearRig:
        """Build from a :class:`~vco_cosim.cosim.config.RigConfig` (opens the FMUs once)."""
        from vco_cosim.cosim.rig import build_rig

        with build_rig(cfg) as rig:
            model = sampled_rig_from_rig(rig, cfg.step, integrator)
            nominal = dict(rig.actuator_nominal)
        return cls(
            model, cfg.disturbance, tuple(cfg.band), float(cfg.sensor_noise_std), int(cfg.seed),
            float(cfg.duration), float(cfg.divergence_bound), nominal,
        )  # fmt: skip

    def n_steps(self, duration: float | None = None) -> int:
        d = self.duration if duration is None else float(duration)
        return int(round(d / self.h))

    def signals(
        self, n: int, seed: int, noise_std: float | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Disturbance d_0..d_n and sensor noise n_0..n_{n-1}, drawn as the master draws them."""
        from vco_cosim.cosim.signals import disturbance_samples, rng_streams, sensor_noise

        d_rng, s_rng = rng_streams(seed)
        dist = disturbance_samples(self.disturbance, n, self.h, d_rng, self.band)
        std = self.sensor_noise_std if noise_std is None else float(noise_std)
        return dist, sensor_noise(std, n, s_rng)


def excitation(dist: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """The closed loop's input rows [d_k, d_{k+1}, n_k], k = 0..n-1."""
    n = noise.size
    return np.column_stack([dist[:n], dist[1 : n + 1], noise])


def simulate_linear(
    lin: LinearRig,
    controller: Any | None,
    duration: float | None = None,
    *,
    seed: int | None = None,
    noise_std: float | None = None,
    dist: np.ndarray | None = None,
    columns: tuple[str, ...] = OUTPUTS,
) -> dict[str, np.ndarray]:
    """Closed-loop run on the fast path: the master's columns (NaN after a divergence).

    Same seed, same disturbance and noise samples as :func:`vco_cosim.cosim.master.simulate`.
    ``columns``: the outputs to compute (a subset of :data:`OUTPUTS`; fewer is faster).
    """
    n = lin.n_steps(duration)
    d, noise = lin.signals(n, lin.seed if seed is None else seed, noise_std)
    if dist is not None:
        d = np.asarray(dist, dtype=float)
    a, b, c, dd = lin.model.close(controller)
    rows = [OUTPUTS.index(col) for col in ("acceleration_true", *columns)]
    x = np.zeros(a.shape[0])
    y, _ = dss_run((a, b, c[rows], dd[rows]), x, excitation(d, noise), lin.divergence_bound, 0)
    out = {name: y[:, i + 1] for i, name in enumerate(columns)}
    out["disturbance"] = d[:n].copy()
    out["time"] = np.arange(n) * lin.h
    return out


def check_against_master(
    cfg: Any, lin: LinearRig, controller: Any, duration: float = 0.05, seed: int = 1
) -> float:
    """Largest deviation of the fast path from the FMU co-simulation, relative to max |.|,
    over the acceleration and control columns of a short run (a linearity check)."""
    from vco_cosim.cosim.master import simulate
    from vco_cosim.cosim.rig import build_rig

    with build_rig(cfg) as rig:
        ref = simulate(rig, controller, duration, cfg.step, seed=seed)
    if not ref.stable:
        raise SimulationError("check_against_master: the FMU reference run diverged")
    fast = simulate_linear(lin, controller, duration, seed=seed)
    worst = 0.0
    for col in ("acceleration", "control"):
        r = ref.data[col].to_numpy()
        scale = max(float(np.max(np.abs(r))), 1e-300)
        worst = max(worst, float(np.max(np.abs(fast[col] - r))) / scale)
    return worst
