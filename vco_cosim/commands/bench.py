"""`vco-cosim bench`: speed of the master against a naive fmpy loop, on the same FMUs.

The rig is the coupled RCO (sdof.fmu) + proof-mass actuator (actuator.fmu) under white
noise with the LQR-Manual + Kalman controller at 20 kHz. Three loops run in the same
process: the project's master (compiled loop for the linear controller), the master's
generic Python loop, and a naive loop - fmpy ``FMU2Slave`` ``setReal``/``doStep``/
``getReal`` with Python lists and ``controller.step`` every step. The real-time factor is
simulated time over wall time.

FMU isolation (``vco_cosim.cosim.isolation``, what `run` and the other commands use): the
compiled loop runs alternately here and in isolated workers until each variant has taken
``--isolation-wall`` seconds (best run counts), which gives ``isolated_rtf`` and
``isolation_ratio`` (isolated over in-process speed; ``rtf`` is the best in-process run
of all), ``isolation_cpu_ratio`` the same by CPU time (steadier on a loaded machine);
``isolation_overhead_s`` is what isolating a run adds: an isolated call that only hands
back one run's record (fork, transfer, clean-up; the FMUs' instantiation moves to the worker
and costs the same there).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.cosim import fastpath
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.isolation import call_isolated
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import Rig, build_rig
from vco_cosim.cosim.runner import design_from_config
from vco_cosim.cosim.signals import disturbance_samples, rng_streams

NAME = "bench"
HELP = "steps per second and real-time factor of the master vs a naive fmpy loop"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--duration", type=float, default=2.0, help="simulated seconds per loop (default 2)"
    )
    parser.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="runs per loop; the fastest counts, as with timeit (default 3)",
    )
    parser.add_argument(
        "--isolation-wall",
        type=float,
        default=1.0,
        help="seconds of compiled-loop wall time per variant, in-process and isolated (1)",
    )
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")


def bench_config(duration: float) -> RigConfig:
    """RCO + proof-mass actuator, white noise, LQR-Manual + Kalman filter, 20 kHz."""
    return RigConfig.from_dict(
        {
            "simulation": {"step": 5e-5, "duration": duration, "seed": 1},
            "structure": {"preset": "rco"},
            "actuator": {"preset": "proof-mass"},
            "disturbance": {"kind": "white-noise", "variance": 1.0},
            "controller": {"kind": "lqr", "Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4},
        },
        source="bench",
    )


def naive_loop(rig: Rig, controller: Any, duration: float, h: float, seed: int) -> float:
    """Wall time of the naive fmpy loop over ``duration`` (fresh instances of rig's FMUs)."""

    with tempfile.TemporaryDirectory(prefix="vco-cosim-naive-") as tmp:
        return _naive_loop(rig, controller, duration, h, seed, Path(tmp))


def _naive_loop(
    rig: Rig, controller: Any, duration: float, h: float, seed: int, tmp: Path
) -> float:
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    n = int(round(duration / h))
    d = disturbance_samples(rig.disturbance, n, h, rng_streams(seed)[0])
    slaves = []
    for slave, params in (
        (rig.structure, rig.structure_parameters),
        (rig.actuator, rig.actuator_parameters),
    ):
        md = slave.md
        fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=extract(str(slave.path), str(tmp / slave.name)),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=f"naive-{slave.name}",
        )
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        for name, value in params.items():
            fmu.setReal([slave.variables[name].vr], [value])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        slaves.append(fmu)
    s, a = slaves
    sp, ap = rig.structure_ports, rig.actuator_ports
    s_out = [sp.vr("displacement"), sp.vr("velocity"), sp.vr("acceleration")]
    s_in = [sp.vr("force_input"), sp.vr("disturbance_input")]
    a_in = [ap.vr("command_input"), ap.vr("host_displacement"), ap.vr("host_velocity")]
    a_out = [ap.vr("force_output")]
    controller.reset()
    t0 = time.perf_counter()
    for k in range(n):
        x, v, acc = s.getReal(s_out)
        u = controller.step(acc)
        a.setReal(a_in, [u, x, v])
        (force,) = a.getReal(a_out)
        s.setReal(s_in, [force, d[k]])
        s.doStep(k * h, h)
        a.doStep(k * h, h)
    wall = time.perf_counter() - t0
    for fmu in slaves:
        fmu.terminate()
        fmu.freeInstance()
    return wall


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


def measure(duration: float, repeat: int = 3, isolation_wall: float = 1.0) -> dict[str, Any]:
    """Run the three loops (each ``repeat`` times, fastest counts) and the isolation
    comparison (``isolation_wall`` s per variant), and return the figures."""
    cfg = bench_config(duration)
    n = cfg.n_steps
    fastpath.load_library()  # compile (once) outside the timed region
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        fast = min((simulate(rig, ctrl) for _ in range(repeat)), key=lambda r: r.wall_time_s)
        python = min(
            (simulate(rig, ctrl, fast_path=False) for _ in range(repeat)),
            key=lambda r: r.wall_time_s,
        )
        naive_wall = min(naive_loop(rig, ctrl, duration, cfg.step, cfg.seed) for _ in range(repeat))
        isolation = isolation_figures(cfg, rig, ctrl, fast, isolation_wall)
    agree = float(np.max(np.abs(fast.data["acceleration"] - python.data["acceleration"])))
    wall = min(fast.wall_time_s, duration / isolation["in_process_rtf"])  # best of all runs
    rtf = duration / wall
    naive_rtf = duration / naive_wall
    return {
        "rtf": rtf,
        "naive_rtf": naive_rtf,
        "speedup": rtf / naive_rtf,
        "steps_per_s": n / wall,
        "naive_steps_per_s": n / naive_wall,
        "python_rtf": duration / python.wall_time_s,
        "python_steps_per_s": n / python.wall_time_s,
        "us_per_step": 1e6 * wall / n,
        "naive_us_per_step": 1e6 * naive_wall / n,
        "repeat": repeat,
        "fast_path": fast.fast_path,
        "fast_vs_python_max_abs_diff": agree,
        "duration_s": duration,
        "step_s": cfg.step,
        "steps": n,
        "rig": "rco (sdof.fmu) + proof-mass (actuator.fmu), CS",
        "controller": "lqr (LQR-Manual) + Kalman filter",
        "fmus": [str(Path(rig.structure.path).name), str(Path(rig.actuator.path).name)],
        **isolation,
    }


def format_table(r: dict[str, Any]) -> str:
    rows = [
        (
            "master" + (" (compiled loop)" if r["fast_path"] else " (Python loop)"),
            r["steps_per_s"],
            r["rtf"],
        ),
        ("master, compiled loop, isolated", r["isolated_steps_per_s"], r["isolated_rtf"]),
        ("master, generic Python loop", r["python_steps_per_s"], r["python_rtf"]),
        ("naive fmpy loop", r["naive_steps_per_s"], r["naive_rtf"]),
    ]
    lines = [
        f"{r['rig']}, {r['controller']}, h = {r['step_s']:g} s, "
        f"{r['duration_s']:g} s simulated, best of {r['repeat']} runs",
        f"{'loop':32s} {'steps/s':>12s} {'RTF':>8s}",
    ]
    lines += [f"{name:32s} {sps:12.0f} {rtf:8.1f}" for name, sps, rtf in rows]
    lines.append(f"speedup over the naive loop: {r['speedup']:.1f}x")
    here, isolated = r["isolation_wall_s"]
    lines.append(
        f"FMU isolation: compiled loop at {r['isolation_ratio']:.3f}x its in-process speed "
        f"({r['isolation_cpu_ratio']:.3f}x by CPU time; best of {r['isolation_runs'][1]} "
        f"isolated / {r['isolation_runs'][0]} in-process runs, {isolated:.1f} s / {here:.1f} s "
        f"of wall); {1e3 * r['isolation_overhead_s']:.0f} ms per isolated run (fork, record "
        "transfer, clean-up)"
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from vco_cosim.errors import ConfigError

    if not args.duration > 0:
        raise ConfigError(f"--duration must be > 0, got {args.duration}")
    if args.repeat < 1:
        raise ConfigError(f"--repeat must be >= 1, got {args.repeat}")
    if not args.isolation_wall > 0:
        raise ConfigError(f"--isolation-wall must be > 0, got {args.isolation_wall}")
    result = measure(args.duration, args.repeat, args.isolation_wall)
    print(json.dumps(result, indent=2) if args.json else format_table(result))
    return 0
