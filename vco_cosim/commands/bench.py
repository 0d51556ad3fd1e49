"""`vco-cosim bench`: speed of the master against a naive fmpy loop, on the same FMUs.

The rig is the coupled RCO (sdof.fmu) + proof-mass actuator (actuator.fmu) under white
noise with the LQR-Manual + Kalman controller at 20 kHz. Three loops run in the same
process: the project's master (compiled loop for the linear controller), the master's
generic Python loop, and a naive loop - fmpy ``FMU2Slave`` ``setReal``/``doStep``/
``getReal`` with Python lists and ``controller.step`` every step. The real-time factor is
simulated time over wall time.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.cosim import fastpath
from vco_cosim.cosim.config import RigConfig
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
            unzipDirectory=extract(str(slave.path)),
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


def measure(duration: float, repeat: int = 3) -> dict[str, Any]:
    """Run the three loops (each ``repeat`` times, fastest counts) and return the figures."""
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
    agree = float(np.max(np.abs(fast.data["acceleration"] - python.data["acceleration"])))
    wall = fast.wall_time_s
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
    }


def format_table(r: dict[str, Any]) -> str:
    rows = [
        (
            "master" + (" (compiled loop)" if r["fast_path"] else " (Python loop)"),
            r["steps_per_s"],
            r["rtf"],
        ),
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
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from vco_cosim.errors import ConfigError

    if not args.duration > 0:
        raise ConfigError(f"--duration must be > 0, got {args.duration}")
    if args.repeat < 1:
        raise ConfigError(f"--repeat must be >= 1, got {args.repeat}")
    result = measure(args.duration, args.repeat)
    print(json.dumps(result, indent=2) if args.json else format_table(result))
    return 0
