"""`vco-cosim bench`: speed of the master against a naive fmpy loop, on the same FMUs.

The rig is the coupled RCO (sdof.fmu) + proof-mass actuator (actuator.fmu) under white
noise with the LQR-Manual + Kalman controller at 20 kHz. The loop variants
(:mod:`vco_cosim.commands._bench_variants`: ``fast``, ``fast-rk4``, ``python``,
``fmpy-naive``, ``smc``, ``adaptive-lqr``, ``me-compiled``, ``me-cvode``) run in the same
process, each for ``--variant-wall`` seconds and at least two runs (its best run counts);
``rtf``, ``naive_rtf`` and ``python_rtf`` are those of ``fast``, ``fmpy-naive`` and
``python``. The real-time factor is simulated time over wall time.

FMU isolation (``vco_cosim.cosim.isolation``, what `run` and the other commands use): the
compiled loop runs alternately here and in isolated workers until each variant has taken
``--isolation-wall`` seconds (best run counts), which gives ``isolated_rtf`` and
``isolation_ratio`` (isolated over in-process speed; ``rtf`` is the best in-process run
of all), ``isolation_cpu_ratio`` the same by CPU time (steadier on a loaded machine);
``isolation_overhead_s`` is what isolating a run adds: an isolated call that only hands
back one run's record (fork, transfer, clean-up; the FMUs' instantiation moves to the worker
and costs the same there).

``--startup`` instead times the CLI's start-up (:mod:`vco_cosim.commands._bench_startup`),
with ``--baseline PYTHON`` next to another installation's in the same loop.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.commands._bench_variants import (
    VARIANT_MIN_RUNS,
    bench_dict,
    format_variants,
    variant_rows,
)
from vco_cosim.cosim import fastpath
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.isolation import call_isolated
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import Rig, build_rig
from vco_cosim.cosim.runner import design_from_config

NAME = "bench"
HELP = "speed of each loop variant (us/step, RTF) on one run, or of the CLI start-up"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--duration", type=float, default=2.0, help="simulated seconds per loop (default 2)"
    )
    parser.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="runs per --startup case; the fastest counts, as with timeit (default 3)",
    )
    parser.add_argument(
        "--variant-wall",
        type=float,
        default=1.0,
        help="seconds of wall time per loop variant at least (default 1; best run counts)",
    )
    parser.add_argument(
        "--isolation-wall",
        type=float,
        default=1.0,
        help="seconds of compiled-loop wall time per variant, in-process and isolated (1)",
    )
    parser.add_argument(
        "--startup",
        action="store_true",
        help="time the CLI start-up instead: --help, inspect, a 2 s run (CPU and wall)",
    )
    parser.add_argument(
        "--baseline",
        metavar="PYTHON",
        default=None,
        help="with --startup: also time the CLI of this python (e.g. main's venv), "
        "alternating with ours, and print the ratios",
    )
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")


def bench_config(duration: float) -> RigConfig:
    """RCO + proof-mass actuator, white noise, LQR-Manual + Kalman filter, 20 kHz."""
    return RigConfig.from_dict(bench_dict(duration), source="bench")


def _timed_runs(rig: Rig, ctrl: Any, runs: int) -> list[tuple[float, float]]:
    """(wall, CPU) seconds of ``runs`` compiled-loop runs (CPU time: what other processes
    on a loaded machine do not inflate)."""
    out = []
    for _ in range(runs):
        cpu = time.thread_time()
        wall = simulate(rig, ctrl).wall_time_s
        out.append((wall, time.thread_time() - cpu))
    return out


def _timed_runs_of(cfg: RigConfig, runs: int) -> list[tuple[float, float]]:
    """:func:`_timed_runs` on a rig of its own (in an isolated worker, through call_isolated)."""
    with build_rig(cfg) as rig:
        return _timed_runs(rig, design_from_config(cfg, rig), runs)


def isolation_figures(
    cfg: RigConfig, rig: Rig, ctrl: Any, first: Any, min_wall: float
) -> dict[str, Any]:
    """The compiled loop in this process and in isolated workers, alternately, until each
    has run ``min_wall`` s; plus the overhead of isolating a run (``first``: its result)."""
    per_round = max(1, math.ceil(min_wall / 5.0 / max(first.wall_time_s, 1e-6)))
    here: list[tuple[float, float]] = []
    isolated: list[tuple[float, float]] = []
    while sum(w for w, _ in here) < min_wall or sum(w for w, _ in isolated) < min_wall:
        here += _timed_runs(rig, ctrl, per_round)
        isolated += call_isolated(_timed_runs_of, cfg, per_round)
    (wall_here, cpu_here), (wall_iso, cpu_iso) = np.min(here, axis=0), np.min(isolated, axis=0)
    return {
        "in_process_rtf": cfg.duration / wall_here,
        "isolated_rtf": cfg.duration / wall_iso,
        "isolated_steps_per_s": cfg.n_steps / wall_iso,
        "isolation_ratio": float(wall_here / wall_iso),
        "isolation_cpu_ratio": float(cpu_here / cpu_iso),
        "isolation_runs": [len(here), len(isolated)],
        "isolation_wall_s": [sum(w for w, _ in here), sum(w for w, _ in isolated)],
        "isolation_overhead_s": _isolation_overhead(first),
    }


def _isolation_overhead(result: Any, repeat: int = 5) -> float:
    """Best wall time [s] of an isolated call that only hands back ``result`` (a run's
    record): fork, transfer and clean-up, what isolation adds to a run."""
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        call_isolated(lambda: result)
        walls.append(time.perf_counter() - t0)
    return min(walls)


def measure(
    duration: float, variant_wall: float = 1.0, isolation_wall: float = 1.0
) -> dict[str, Any]:
    """Time the loop variants (``variant_wall`` s each at least) and the isolation
    comparison (``isolation_wall`` s per variant), and return the figures."""
    cfg = bench_config(duration)
    n = cfg.n_steps
    fastpath.load_library()  # compile (once) outside the timed region
    variants = variant_rows(duration, variant_wall, VARIANT_MIN_RUNS)
    timed = {r["name"]: r for r in variants if "rtf" in r}
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        fast = simulate(rig, ctrl)
        python = simulate(rig, ctrl, fast_path=False)
        isolation = isolation_figures(cfg, rig, ctrl, fast, isolation_wall)
    agree = float(np.max(np.abs(fast.data["acceleration"] - python.data["acceleration"])))
    rtf = max(timed["fast"]["rtf"], isolation["in_process_rtf"])  # the best run of all
    naive_rtf, python_rtf = timed["fmpy-naive"]["rtf"], timed["python"]["rtf"]
    return {
        "rtf": rtf,
        "naive_rtf": naive_rtf,
        "speedup": rtf / naive_rtf,
        "steps_per_s": n * rtf / duration,
        "naive_steps_per_s": n * naive_rtf / duration,
        "python_rtf": python_rtf,
        "python_steps_per_s": n * python_rtf / duration,
        "us_per_step": 1e6 * duration / rtf / n,
        "naive_us_per_step": 1e6 * duration / naive_rtf / n,
        "variant_wall_s": variant_wall,
        "fast_path": fast.fast_path,
        "fast_vs_python_max_abs_diff": agree,
        "duration_s": duration,
        "step_s": cfg.step,
        "steps": n,
        "rig": "rco (sdof.fmu) + proof-mass (actuator.fmu), CS",
        "controller": "lqr (LQR-Manual) + Kalman filter",
        "fmus": [str(Path(rig.structure.path).name), str(Path(rig.actuator.path).name)],
        "variants": variants,
        **isolation,
    }


def format_table(r: dict[str, Any]) -> str:
    lines = [
        f"{r['rig']}, {r['controller']}, h = {r['step_s']:g} s, "
        f"{r['duration_s']:g} s simulated; each variant >= {r['variant_wall_s']:g} s of wall "
        "and >= 2 runs, best run counts",
        format_variants(r["variants"]),
        f"speedup of the master over the naive loop: {r['speedup']:.1f}x",
    ]
    here, isolated = r["isolation_wall_s"]
    lines.append(
        f"FMU isolation: compiled loop at {r['isolation_ratio']:.3f}x its in-process speed "
        f"({r['isolation_cpu_ratio']:.3f}x by CPU time; best of {r['isolation_runs'][1]} "
        f"isolated / {r['isolation_runs'][0]} in-process runs, {isolated:.1f} s / {here:.1f} s "
        f"of wall); {1e3 * r['isolation_overhead_s']:.0f} ms per isolated run (fork, record "
        "transfer, clean-up)"
    )
    return "\n".join(lines)


def _runnable(path: str) -> bool:
    return Path(path).is_file() and os.access(path, os.X_OK)


def run(args: argparse.Namespace) -> int:
    from vco_cosim.errors import ConfigError

    if not args.duration > 0:
        raise ConfigError(f"--duration must be > 0, got {args.duration}")
    if args.repeat < 1:
        raise ConfigError(f"--repeat must be >= 1, got {args.repeat}")
    if not args.isolation_wall > 0:
        raise ConfigError(f"--isolation-wall must be > 0, got {args.isolation_wall}")
    if not args.variant_wall >= 0:
        raise ConfigError(f"--variant-wall must be >= 0, got {args.variant_wall}")
    if args.baseline is not None and not (args.startup and _runnable(args.baseline)):
        raise ConfigError(f"--baseline {args.baseline}: needs --startup and a python to run")
    if args.startup:
        from vco_cosim.commands._bench_startup import format_startup, measure_startup

        rows = measure_startup(args.repeat, args.baseline)
        print(json.dumps({"startup": rows}, indent=2) if args.json else format_startup(rows))
        return 0
    result = measure(args.duration, args.variant_wall, args.isolation_wall)
    print(json.dumps(result, indent=2) if args.json else format_table(result))
    return 0
