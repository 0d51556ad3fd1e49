"""Chapter 5 reproduction: Table 5.3, VCO-LQR-C against the adaptive VCO-LQR-A on S1-S5.

Setting (section 5.4.1; what the thesis leaves open is chosen and stated here):

- structures: presets s1 (SDOF), s2 (SDOF, k 1.0e6 -> 1.3e6 N/m over 0-60 s), s3 (2-DOF,
  masses 1.0 kg +-30 %, period 40 s), s4 (plate Structure#1), s5 (plate Structure#4), each
  with the proof-mass actuator; 20 kHz; run length 60 s in the full run (S2's preset ramp
  0-60 s; 1.5 periods of S3's 40-s mass variation);
- disturbance: "random noise" of unstated spectrum and level. White Gaussian noise
  low-passed at 1 kHz (4th-order Butterworth, the controlled band's upper edge), one record
  per trial shared by the three controllers, scaled per structure so that the expected
  uncontrolled sum equals the thesis's "W/o control" value (exact stationary variance of
  the linearised rig; S2 and S3 at t = 0). With unfiltered 20 kHz white noise the
  broadband direct-feedthrough floor dominates: VCO-LQR-C / uncontrolled on S1 is 0.42
  (thesis 0.146; 1 kHz band: 0.15);
- controllers: ``none``; VCO-LQR-C = ``lqr`` with Q_initial = diag{1, 1, 1.2, 1},
  R_initial = 1e-4; VCO-LQR-A = ``adaptive-lqr`` with Table 5.1 (the SPSA Δ stream seeded
  by the trial); and beyond the thesis :data:`ADAPTIVE_TUNED`, the same VCO-LQR-A with a
  perturbation c = 0.3 and a loss-normalised gain a = 0.04 (``relative``);
- why the second VCO-LQR-A: with Table 5.1 the expected drift of θ over a run is bounded
  by a Σ_k |∂L̂/∂θ| ≈ a (n_windows / 2) |∂L̂/∂θ|, and the table's own sums fix
  L̂ per window (sum / n_windows), so the bound, ≈ a |∂ ln L/∂θ_3| sum_C / 2 ≈ 1e-3 x 0.43 x
  350 ≈ 0.15 on S1, does not depend on the run length; the perturbation 2 c ∂L̂/∂θ ≈ 3 %
  of L̂ is buried in the ~40 % window-to-window scatter of L̂ under random excitation. So
  Table 5.1 as printed cannot move θ far enough for the thesis's 17-21 % whatever the run
  length; c = 0.3 lifts the per-iteration signal-to-noise ratio 5x, and the normalised step
  makes a independent of the vibration level (chosen on S1 from a = 0.02 / 0.04 / 0.08, all
  within 1 % of each other, and applied unchanged to S2-S5);
- figure of merit: the sum over the run of L̂ (5.7) = (1/fs) Σ y² of the acceleration,
  mean and standard error over the trials; with sensor noise (20 dB SNR: noise RMS = 0.1 x
  the acceleration RMS under VCO-LQR-C) the controllers see the noisy signal and the sum is
  taken of the true acceleration (the noise adds the same to every controller).

Runs: the linear rig with the controller's C kernel for the LTI structures (S1, S4, S5),
the master's compiled FMU loop for S2 and S3 (VCO-LQR-A tuned by its kernel, the block
replaying the run), both proven equal to the FMU co-simulation in tests/tuning
(test_adaptive.py, test_rig_loop.py). Both tables share one process pool, longest jobs
first; with sensor noise the uncontrolled runs of the table without noise are reused.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import math
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.reproduce import Reproduction, reproduction, standard_error

THESIS_53 = {
    "S1": (4.7621e3, 6.9335e2, 5.4449e2),
    "S2": (5.0806e3, 7.3108e2, 5.8717e2),
    "S3": (4.7344e3, 9.0758e2, 7.5197e2),
    "S4": (1.9502e3, 1.0418e3, 9.6920e2),
    "S5": (1.7863e3, 4.8124e2, 4.0369e2),
}
PRESETS = {"S1": "s1", "S2": "s2", "S3": "s3", "S4": "s4", "S5": "s5"}
LTI = {"S1", "S4", "S5"}
TUNED_LABEL = "VCO-LQR-A (c = 0.3, relative a = 0.04)"
#: VCO-LQR-A settings beyond Table 5.1 (see the module docstring)
ADAPTIVE_TUNED: dict[str, Any] = {"c": 0.3, "a": 0.04, "relative": True}
CONTROLLERS = ("none", "VCO-LQR-C", "VCO-LQR-A", TUNED_LABEL)
#: column of THESIS_53 each controller is compared with (both VCO-LQR-A with the thesis's)
THESIS_COLUMN = {"none": 0, "VCO-LQR-C": 1, "VCO-LQR-A": 2, TUNED_LABEL: 2}
ADAPTIVE = ("VCO-LQR-A", TUNED_LABEL)
FS = 20_000.0
H = 1.0 / FS
WARMUP = 4000  # filter samples dropped before the record


def config(label: str, duration: float) -> Any:
    from vco_cosim.cosim.config import RigConfig

    return RigConfig.from_dict(
        {
            "simulation": {"step": H, "duration": duration, "seed": 1},
            "structure": {"preset": PRESETS[label]},
            "actuator": {"preset": "proof-mass"},
            "disturbance": {"kind": "white-noise", "variance": 1.0, "interpolation": "hold"},
        },
        source=f"{label} (Table 5.3)",
    )


def band_limited(n: int, seed: int, fc: float = 1000.0) -> np.ndarray:
    """Unit white Gaussian noise through a 4th-order Butterworth low-pass at fc (n + 1;
    read-only: the record of a trial is shared by the structures a process runs)."""
    return _band_limited(int(n), int(seed), float(fc))


@functools.lru_cache(maxsize=10)  # a trial's record, ~10 MB at 60 s
def _band_limited(n: int, seed: int, fc: float) -> np.ndarray:
    import scipy.signal as sg

    b, a = sg.butter(4, fc, fs=FS)
    w = np.random.default_rng([seed, 5, 3]).standard_normal(n + 1 + WARMUP)
    out = sg.lfilter(b, a, w)[WARMUP:]
    out.flags.writeable = False
    return out


# --------------------------------------------------------------------------- one case


class _Case:
    """The rig of one structure, opened once per process (linear model or FMU rig)."""

    _cache: dict[tuple[str, float], _Case] = {}

    def __init__(self, label: str, duration: float) -> None:
        self.label, self.duration = label, duration
        self.cfg = config(label, duration)
        self.lin = self.rig = None
        if label in LTI:
            from vco_cosim.tuning.linear_rig import LinearRig

            self.lin = LinearRig.from_config(self.cfg)
        else:
            from vco_cosim.cosim.rig import build_rig

            self.rig = build_rig(self.cfg)

    @classmethod
    def get(cls, label: str, duration: float) -> _Case:
        key = (label, duration)
        if key not in cls._cache:
            cls._cache[key] = _Case(label, duration)
        return cls._cache[key]

    def run(self, ctrl: Any, dist: np.ndarray, seed: int, noise_std: float) -> Any:
        """One run: the columns ``acceleration_true`` (without the sensor noise) and, on the
        FMU rigs, ``acceleration`` (measured)."""
        if self.lin is not None:
            return self._run_linear(ctrl, dist, seed, noise_std)
        from vco_cosim.tuning.adaptive import run_kernel_fmu

        if getattr(ctrl, "kind", "") == "adaptive-lqr":
            ctrl.require_samples(int(round(self.duration / H)))
        rec, rows = run_kernel_fmu(self.rig, ctrl, self.duration, seed=seed,
                                   noise_std=noise_std, disturbance=dist)  # fmt: skip
        return {k: rec[k][:rows] for k in ("acceleration_true", "acceleration")}

    def _run_linear(self, ctrl: Any, dist: np.ndarray, seed: int, noise_std: float) -> Any:
        """The linear rig with the controller's C kernel (tuning/rig_loop.py), only the true
        acceleration recorded; the general fast paths where that loop cannot run."""
        from vco_cosim.tuning.adaptive import run_adaptive_linear
        from vco_cosim.tuning.linear_rig import simulate_linear
        from vco_cosim.tuning.rig_loop import run_rig_loop, sensor_noise_of

        n = self.lin.n_steps(self.duration)
        adaptive = getattr(ctrl, "kind", "") == "adaptive-lqr"
        if adaptive:
            ctrl.require_samples(n)
        noise = sensor_noise_of(self.lin, n, seed, noise_std)
        rec = run_rig_loop(self.lin, ctrl, dist, noise, ("acceleration_true",))
        if rec is not None:
            return rec
        if adaptive:
            return run_adaptive_linear(self.lin, ctrl, seed=seed, noise_std=noise_std,
                                       disturbance=dist)  # fmt: skip
        return simulate_linear(self.lin, ctrl, seed=seed, noise_std=noise_std, dist=dist,
                               columns=("acceleration_true",))  # fmt: skip


def controllers(seed: int, a: float | None = None) -> dict[str, Any]:
    """Fresh controllers of one trial (the SPSA Δ streams seeded by it)."""
    lqr, adaptive, tuned = _designs(a)
    return {
        "none": None,
        "VCO-LQR-C": copy.deepcopy(lqr),
        "VCO-LQR-A": _reseeded(adaptive, seed),
        TUNED_LABEL: _reseeded(tuned, seed),
    }


@functools.lru_cache(maxsize=4)
def _designs(a: float | None) -> tuple[Any, Any, Any]:
    """The designs (Riccati, Kalman) of the three controllers, once per process."""
    import vco_cosim.control.adaptive_lqr  # noqa: F401  (registers "adaptive-lqr")
    from vco_cosim.control.design import design_controller

    params: dict[str, Any] = {} if a is None else {"a": float(a)}
    return (
        design_controller("lqr", {"Q": [1.0, 1.0, 1.2, 1.0], "R": 1e-4}, H),
        design_controller("adaptive-lqr", params, H),
        design_controller("adaptive-lqr", ADAPTIVE_TUNED, H),
    )


def _reseeded(design: Any, seed: int) -> Any:
    """VCO-LQR-A of ``design`` with the SPSA seed ``seed`` (what design_controller gives for
    the same parameters and that seed: the seed enters the tuning only)."""
    from dataclasses import replace

    from vco_cosim.control.adaptive_lqr import AdaptiveLQRController

    tuning = replace(design.tuning, seed=int(seed))
    meta = {**design.meta, "tuning": dict(tuning.__dict__)}
    return AdaptiveLQRController(design.plant, design.K_initial, design.L, H, tuning, meta)


def _sum_l(y: np.ndarray) -> float:
    y = np.asarray(y, dtype=float)
    return float(np.dot(y, y) / FS) if np.all(np.isfinite(y)) else math.inf


def filtered_variance(lin: Any, controller: Any, fc: float = 1000.0) -> float:
    """Stationary E[a²] of a linear rig (held disturbance) driven by the band-limited noise
    of :func:`band_limited` (the filter's states appended to the loop; exact)."""
    import scipy.signal as sg

    from vco_cosim.tuning.exact_loss import stationary_output_variance

    a, b, c, _ = lin.model.close(controller)
    af, bf, cf, df = sg.tf2ss(*sg.butter(4, fc, fs=FS))
    nz, nf = a.shape[0], af.shape[0]
    a_aug = np.block([[a, b[:, :1] @ cf], [np.zeros((nf, nz)), af]])
    b_aug = np.vstack([b[:, :1] @ df, bf])
    c_aug = np.hstack([c[2:3], np.zeros((1, nf))])  # a_k has no feedthrough from d_k
    return float(stationary_output_variance(a_aug, b_aug, c_aug, np.zeros((1, 1)))[0])


def calibrate(label: str, duration: float, thesis_open: float) -> tuple[float, float]:
    """(disturbance scale, RMS acceleration under VCO-LQR-C per unit scale) of a structure:
    the expected uncontrolled sum over the run equals the thesis's, from the exact stationary
    variance of the rig linearised at t = 0 (S2, S3: their models at t = 0)."""
    from vco_cosim.tuning.linear_rig import LinearRig

    lin = LinearRig.from_config(config(label, duration))
    var_open = filtered_variance(lin, None)
    var_c = filtered_variance(lin, controllers(0)["VCO-LQR-C"])
    return math.sqrt(thesis_open / (duration * var_open)), math.sqrt(var_c)


def run_trial(job: tuple) -> dict[str, Any]:
    """The controllers ``names`` (default: all) on one structure for one trial (one
    disturbance record)."""
    label, duration, trial, scale, noise_std, a, *rest = job
    names = tuple(rest[0]) if rest else CONTROLLERS
    from vco_cosim.tuning.linear_rig import limit_blas_threads

    limit_blas_threads(1)
    case = _Case.get(label, duration)
    n = int(round(duration / H))
    dist = scale * band_limited(n, trial)
    out: dict[str, Any] = {"structure": label, "trial": trial, "L": {}, "sum": {}, "theta": {}}
    for name, ctrl in controllers(trial, a).items():
        if name not in names:
            continue
        data = case.run(ctrl, dist, trial, noise_std)
        y = np.asarray(data["acceleration_true"], dtype=float)
        out["sum"][name] = _sum_l(y)
        out["L"][name] = (np.reshape(y[: (y.size // 1000) * 1000], (-1, 1000)) ** 2).sum(1) / FS
        if name in ADAPTIVE:
            out.setdefault("theta", {})[name] = ctrl.theta.tolist()
    return out


# --------------------------------------------------------------------------- the table

#: relative CPU cost of one run per structure (the FMU rigs S2, S3 are the long ones), for
#: submitting the longest jobs first
RUN_COST = {"S1": 1.0, "S2": 6.0, "S3": 9.0, "S4": 1.9, "S5": 1.6}


def sizes(options: dict[str, Any]) -> dict[str, Any]:
    if options.get("quick"):  # one process: spawning workers costs more than the run
        return {"trials": 2, "duration": 1.0, "workers": int(options.get("workers", 1))}
    workers = int(options.get("workers", min(2, os.cpu_count() or 1)))
    trials, duration = int(options.get("trials", 10)), float(options.get("duration", 60.0))
    return {"trials": trials, "duration": duration, "workers": workers}


def run_table(options: dict[str, Any], snr_db: float | None) -> tuple[list[dict], dict]:
    """Trials of every structure; rows of Table 5.3 and the per-interval L̂ traces."""
    return run_tables(options, (snr_db,))[0]


def _trials(options: dict[str, Any], snr_db: float | None) -> int:
    size = sizes(options)
    if snr_db is not None and not options.get("quick"):
        return int(options.get("noise_trials", 10))
    return size["trials"]


def run_tables(
    options: dict[str, Any], snrs: tuple[float | None, ...]
) -> list[tuple[list[dict], dict]]:
    """:func:`run_table` for each sensor-noise setting, all trials in one process pool.

    With sensor noise the ``none`` controller ignores the sensor, so its true acceleration
    is that of the run without noise on the same disturbance record: a trial the table
    without noise runs too is not run again (tests/reproduce/test_chapter5.py)."""
    size = sizes(options)
    labels = list(options.get("structures", PRESETS))
    with _pool(size["workers"]) as ex:
        if ex is not None:  # the workers start while the structures are calibrated
            for _ in range(size["workers"]):
                ex.submit(open_cases, labels, size["duration"])
        calib = {lb: calibrate(lb, size["duration"], THESIS_53[lb][0]) for lb in labels}
        jobs, table_of = _jobs(options, snrs, labels, calib)
        results = _map(jobs, ex)
    per_table = [[r for r, i in zip(results, table_of, strict=True) if i == index]
                 for index in range(len(snrs))]  # fmt: skip
    clean_results = per_table[snrs.index(None)] if None in snrs else []
    tables = []
    for snr_db, mine in zip(snrs, per_table, strict=True):
        _fill_none(mine, clean_results)
        tables.append((_rows(mine, labels, snr_db), _traces(mine, labels)))
    return tables


def _jobs(
    options: dict[str, Any], snrs: tuple[float | None, ...], labels: list[str], calib: dict
) -> tuple[list[tuple], list[int]]:
    """run_trial's jobs of every table, and the table of each (the uncontrolled runs of a
    noisy trial left out where the table without noise has them)."""
    size = sizes(options)
    clean = set()
    if None in snrs:
        clean = {(lb, t) for lb in labels for t in range(_trials(options, None))}
    jobs: list[tuple] = []
    table_of: list[int] = []
    for index, snr_db in enumerate(snrs):
        for label in labels:
            scale, rms_c = calib[label]
            std = 0.0 if snr_db is None else scale * rms_c * 10.0 ** (-snr_db / 20.0)
            for t in range(_trials(options, snr_db)):
                reuse = snr_db is not None and (label, t) in clean
                names = tuple(c for c in CONTROLLERS if not (reuse and c == "none"))
                jobs.append((label, size["duration"], t, scale, std, options.get("a"), names))
                table_of.append(index)
    return jobs, table_of


def _fill_none(results: list[dict], clean: list[dict]) -> None:
    """The ``none`` entries a noisy trial did not run, from the same trial without noise."""
    ref = {(r["structure"], r["trial"]): r for r in clean}
    for r in results:
        if "none" not in r["sum"]:
            src = ref[(r["structure"], r["trial"])]
            r["sum"]["none"], r["L"]["none"] = src["sum"]["none"], src["L"]["none"]


def _job_cost(job: tuple) -> float:
    """Expected relative CPU time of a job: the structure's cost per run x the runs."""
    names = job[6] if len(job) > 6 else CONTROLLERS
    return RUN_COST.get(job[0], 1.0) * len(names)


@contextlib.contextmanager
def _pool(workers: int) -> Iterator[Any]:
    """A spawn process pool of ``workers`` (None for one: the jobs run here)."""
    if workers <= 1:
        yield None
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    old = os.environ.get("OPENBLAS_NUM_THREADS")
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    try:
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
            yield ex
    finally:
        if old is None:
            os.environ.pop("OPENBLAS_NUM_THREADS", None)
        else:
            os.environ["OPENBLAS_NUM_THREADS"] = old


def open_cases(labels: list[str], duration: float) -> None:
    """A worker's start: its rigs opened and the compiled loops loaded (while the parent
    calibrates)."""
    from vco_cosim.cosim import fastpath
    from vco_cosim.tuning import rig_loop
    from vco_cosim.tuning.linear_rig import limit_blas_threads

    limit_blas_threads(1)
    rig_loop.library()
    fastpath.load_library()
    for label in labels:
        _Case.get(label, duration)


def _map(jobs: list[tuple], ex: Any) -> list[dict]:
    """run_trial of every job, in the jobs' order; the longest submitted first."""
    if ex is None:
        return [run_trial(j) for j in jobs]
    order = sorted(range(len(jobs)), key=lambda i: -_job_cost(jobs[i]))
    futures = {i: ex.submit(run_trial, jobs[i]) for i in order}
    return [futures[i].result() for i in range(len(jobs))]


def _rows(results: list[dict], labels: list[str], snr_db: float | None) -> list[dict]:
    rows = []
    noise = "none" if snr_db is None else f"{snr_db:g} dB SNR"
    for label in labels:
        res = [r for r in results if r["structure"] == label]
        for name in CONTROLLERS:
            sums = np.array([r["sum"][name] for r in res])
            thesis = THESIS_53[label][THESIS_COLUMN[name]] if snr_db is None else None
            rows.append({"structure": label, "controller": name, "sensor_noise": noise,
                         "trials": len(res), "thesis": thesis, "ours": float(np.mean(sums)),
                         "sem": standard_error(sums), "unit": "(m/s^2)^2 s"})  # fmt: skip
        thesis_ratio = THESIS_53[label][2] / THESIS_53[label][1] - 1.0
        for name in ADAPTIVE:
            diff = np.array([r["sum"][name] / r["sum"]["VCO-LQR-C"] - 1.0 for r in res])
            rows.append({"structure": label, "controller": ratio_label(name),
                         "sensor_noise": noise, "trials": len(res),
                         "thesis": thesis_ratio if snr_db is None else None,
                         "ours": float(np.mean(diff)), "sem": standard_error(diff),
                         "unit": "-"})  # fmt: skip
    return rows


def ratio_label(name: str) -> str:
    """Row label of the paired ratio A/C - 1 of an adaptive controller."""
    return "A/C - 1 (paired)" if name == "VCO-LQR-A" else f"A/C - 1 (paired, {name})"


def _traces(results: list[dict], labels: list[str]) -> dict:
    out = {}
    for label in labels:
        res = [r for r in results if r["structure"] == label]
        out[label] = {c: np.mean([r["L"][c] for r in res], axis=0) for c in CONTROLLERS}
        out[label]["theta"] = {n: np.mean([r["theta"][n] for r in res], axis=0) for n in ADAPTIVE}
    return out


def plot_traces(traces: dict, path: Path) -> Path:
    """Figs. 5.3-5.7: L̂ (5.7) per 1000-sample interval against time, mean over trials."""
    from matplotlib.figure import Figure

    from vco_cosim.report.plots import save_png

    fig = Figure(figsize=(12, 6.5))
    axes = fig.subplots(2, 3).ravel()
    colors = {"none": "tab:blue", "VCO-LQR-C": "tab:red", "VCO-LQR-A": "tab:green",
              TUNED_LABEL: "tab:purple"}  # fmt: skip
    for ax, (label, tr) in zip(axes, traces.items(), strict=False):
        for c in CONTROLLERS:
            t = (np.arange(tr[c].size) + 1) * 1000 / FS
            ax.plot(t, tr[c], color=colors[c], lw=0.8, label=c)
        ax.set_title(label)
        ax.set_yscale("log")  # the controlled traces sit an order below the passive one
        ax.set_xlabel("time [s]")
        ax.set_ylabel("L̂ (5.7) [(m/s^2)^2 s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes[len(traces) :]:
        ax.set_visible(False)
    fig.tight_layout()
    return save_png(fig, path)


@reproduction("table5.3", "Sum of the performance index (5.7): VCO-LQR-C vs VCO-LQR-A on S1-S5")
def table_5_3(out_dir: Path, options: dict[str, Any]) -> Reproduction:
    t0 = time.perf_counter()
    (rows, traces), (rows_n, traces_n) = run_tables(options, (None, 20.0))
    figs = [plot_traces(traces, out_dir / "fig5_3to7_index.png")]
    figs.append(plot_traces(traces_n, out_dir / "fig5_sensor_noise_index.png"))
    size = sizes(options)
    notes = [
        f"{size['trials']} trials x {size['duration']:g} s per structure (with sensor noise: "
        f"{options.get('noise_trials', 10) if not options.get('quick') else size['trials']} "
        "trials); disturbance: white "
        "noise low-passed at 1 kHz, scaled so that the expected uncontrolled sum equals the "
        "thesis's (the 'none' rows match it in expectation; S2, S3 by their t = 0 models)",
        "sum of L̂ = (1/fs) Σ a² over the run (true acceleration); sem = standard error over "
        "trials; 'A/C - 1 (paired)' = mean of VCO-LQR-A / VCO-LQR-C - 1 per trial",
        "VCO-LQR-A = Table 5.1 as printed; " + TUNED_LABEL + " = beyond the thesis (c = 0.3, "
        "step normalised by the mean of L̂+ and L̂-; see vco_cosim/reproduce/chapter5.py)",
        *(f"mean θ at the end ({n}): " + "; ".join(
            f"{k}: {np.round(v['theta'][n], 3).tolist()}" for k, v in traces.items())
          for n in ADAPTIVE),
        f"wall time {time.perf_counter() - t0:.0f} s",
    ]  # fmt: skip
    return Reproduction("table5.3", "Sum of the performance index", rows + rows_n, figs, notes)


# --------------------------------------------------------------------------- beyond: guard

GUARD_CASES = {
    "Table 5.1": {},
    "forced large steps (a = 1e6, d = 20, θ in ±30)": {"a": 1e6, "d": 20.0, "lower": -30.0,
                                                         "upper": 30.0},
}  # fmt: skip


def guard_rows(duration: float, trials: int) -> list[dict[str, Any]]:
    """VCO-LQR-A with and without the stability guard on S1 (fast linear path)."""
    import vco_cosim.control.adaptive_lqr  # noqa: F401
    from vco_cosim.control.design import design_controller

    case = _Case.get("S1", duration)
    scale, _ = calibrate("S1", duration, THESIS_53["S1"][0] * duration / 60.0)
    n = int(round(duration / H))
    rows = []
    for label, params in GUARD_CASES.items():
        for guard in (False, True):
            sums, rejected, diverged = [], 0, 0
            for t in range(trials):
                ctrl = design_controller("adaptive-lqr", {**params, "seed": t, "guard": guard}, H)
                data = case.run(ctrl, scale * band_limited(n, t), t, 0.0)
                y = np.asarray(data["acceleration_true"], dtype=float)
                diverged += int(len(y) < n or not np.all(np.isfinite(y)))
                sums.append(_sum_l(y) if len(y) == n else math.inf)
                rejected += int(ctrl.history["guard_rejected"].sum())
            rows.append({"setting": label, "guard": guard, "trials": trials, "thesis": None,
                         "ours": float(np.mean(sums)), "diverged_runs": diverged,
                         "guard_rejections": rejected, "unit": "(m/s^2)^2 s"})  # fmt: skip
    return rows


@reproduction("beyond5.3", "Beyond the thesis: stability guard of the adaptive update (Remark 5.3)")
def beyond_5_3(out_dir: Path, options: dict[str, Any]) -> Reproduction:
    quick = bool(options.get("quick"))
    duration, trials = (0.5, 2) if quick else (10.0, 4)
    rows = guard_rows(duration, trials)
    notes = [
        f"S1, {duration:g} s, {trials} trials, band-limited disturbance scaled as in table5.3; "
        "the guard rejects an update whose Tustin-sampled design loop ((2.8) + observer + gain) "
        "has a pole on or outside the unit circle",
    ]
    return Reproduction("beyond5.3", "Stability guard vs the unguarded update", rows, [], notes)
