"""The loop variants `vco-cosim bench` times on one rig, in one process, one after another.

Each variant is a way to run the bench's 2 s RCO run: ``fast`` (the master's compiled loop
on the library FMUs), ``fast-rk4`` (the same on the FMUs built with RK4 stepping,
:func:`vco_cosim.fmu.build.library_variant_dir`), ``python`` (the master's generic loop),
``fmpy-naive`` (plain fmpy calls, the master's exact call sequence), ``smc`` and
``adaptive-lqr`` (the master with those controllers), ``me-compiled`` and ``me-cvode`` (the
structure as Model Exchange, ``[structure] me_solver``). A variant whose prerequisite does
not exist yet is reported with a ``note`` instead of figures.

Each variant runs until it has taken ``min_wall`` seconds and ``min_runs`` runs; its best
run counts (as with timeit: the run least disturbed by other processes).
"""

from __future__ import annotations

import contextlib
import copy
import os
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import Rig, build_rig
from vco_cosim.cosim.runner import design_from_config
from vco_cosim.errors import ConfigError

#: the bench's run: RCO + proof-mass actuator, white noise, LQR-Manual + Kalman, 20 kHz
BENCH_RUN: dict[str, Any] = {
    "simulation": {"step": 5e-5, "duration": 2.0, "seed": 1},
    "structure": {"preset": "rco"},
    "actuator": {"preset": "proof-mass"},
    "disturbance": {"kind": "white-noise", "variance": 1.0},
    "controller": {"kind": "lqr", "Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4},
}

#: runs per variant at least (besides its minimum wall time)
VARIANT_MIN_RUNS = 2

VARIANTS = (
    "fast",
    "fast-rk4",
    "python",
    "fmpy-naive",
    "smc",
    "adaptive-lqr",
    "me-compiled",
    "me-cvode",
)


@dataclass(frozen=True)
class Timing:
    """A variant's best run: wall seconds; how many runs and how much wall in all."""

    best_wall_s: float
    runs: int
    total_wall_s: float


def best_of(run_once: Callable[[], float], min_wall: float, min_runs: int) -> Timing:
    """Call ``run_once`` (it returns its timed wall seconds) until ``min_runs`` runs and
    ``min_wall`` seconds in all; the best run counts."""
    walls: list[float] = []
    while len(walls) < min_runs or sum(walls) < min_wall:
        walls.append(run_once())
    return Timing(min(walls), len(walls), sum(walls))


def bench_dict(duration: float) -> dict[str, Any]:
    """The bench run's configuration table, ``duration`` simulated seconds."""
    table = copy.deepcopy(BENCH_RUN)
    table["simulation"]["duration"] = duration
    return table


def variant_dict(name: str, duration: float) -> dict[str, Any]:
    """The configuration table of variant ``name`` (the bench run, one thing changed)."""
    table = bench_dict(duration)
    if name in ("smc", "adaptive-lqr"):
        table["controller"] = {"kind": name}
    elif name.startswith("me-"):
        table["structure"] |= {"interface": "me", "me_solver": name.removeprefix("me-")}
    return table


def naive_loop(rig: Rig, controller: Any, d: np.ndarray, h: float) -> tuple[float, np.ndarray]:
    """Wall seconds and acceleration record of a plain fmpy loop over ``d.size - 1`` steps
    (fresh instances of the rig's FMUs, disturbance samples d_0 .. d_n)."""
    with tempfile.TemporaryDirectory(prefix="vco-cosim-naive-") as tmp:
        slaves = [_naive_slave(rig, role, Path(tmp)) for role in ("structure", "actuator")]
        try:
            return _naive_steps(rig, slaves, controller, d, h)
        finally:
            for fmu in slaves:
                fmu.terminate()
                fmu.freeInstance()


def _naive_slave(rig: Rig, role: str, tmp: Path) -> Any:
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    slave = getattr(rig, role)
    md = slave.md
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(slave.path), str(tmp / slave.name)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=f"naive-{slave.name}",
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    for name, value in getattr(rig, f"{role}_parameters").items():
        fmu.setReal([slave.variables[name].vr], [value])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu


def _naive_steps(
    rig: Rig, slaves: list[Any], controller: Any, d: np.ndarray, h: float
) -> tuple[float, np.ndarray]:
    """The master's step order and FMI calls (vco_cosim.cosim.master), in plain fmpy."""
    s, a = slaves
    sp, ap = rig.structure_ports, rig.actuator_ports
    s_out = [sp.vr("displacement"), sp.vr("velocity"), sp.vr("acceleration")]
    s_in = [sp.vr("force_input"), sp.vr("disturbance_input")]
    a_in = [ap.vr("command_input"), ap.vr("host_displacement"), ap.vr("host_velocity")]
    a_host, a_out = a_in[1:], [ap.vr("force_output")]
    flags = rig.coupling_flags()
    interp_d, predict, host = bool(flags & 1), bool(flags & 2), bool(flags & 4)
    slopes_s = interp_d or predict
    n = d.size - 1
    acc = np.empty(n)
    controller.reset()
    t0 = time.perf_counter()
    for k in range(n):
        x, v, acc[k] = s.getReal(s_out)
        u = controller.step(acc[k])
        a.setReal(a_in, [u, x, v])
        if host:
            a.setRealInputDerivatives(a_host, [1, 1], [v, acc[k]])
        (force,) = a.getReal(a_out)
        a.doStep(k * h, h)
        f_slope = (a.getReal(a_out)[0] - force) / h if predict else 0.0
        s.setReal(s_in, [force, d[k]])
        if slopes_s:
            d_slope = (d[k + 1] - d[k]) / h if interp_d else 0.0
            s.setRealInputDerivatives(s_in, [1, 1], [f_slope, d_slope])
        s.doStep(k * h, h)
    return time.perf_counter() - t0, acc


def naive_disturbance(reference: Any) -> np.ndarray:
    """d_0 .. d_n for the naive loop: the master's recorded d_0 .. d_(n-1) and d_n = d_(n-1)
    (d_n only shapes the last step's slope, which no recorded sample sees)."""
    d = np.asarray(reference.data["disturbance"], dtype=float)
    return np.append(d, d[-1])


@contextlib.contextmanager
def library_fmus_from(folder: Path) -> Iterator[None]:
    """Presets resolve to the FMUs (and manifest) in ``folder`` while inside."""
    from vco_cosim.paths import modelica_dir

    with tempfile.TemporaryDirectory(prefix="vco-cosim-bench-home-") as home:
        (Path(home) / "fmus").symlink_to(Path(folder).resolve())
        (Path(home) / "modelica").symlink_to(modelica_dir())
        before = os.environ.get("VCO_COSIM_HOME")
        os.environ["VCO_COSIM_HOME"] = home
        try:
            yield
        finally:
            if before is None:
                del os.environ["VCO_COSIM_HOME"]
            else:
                os.environ["VCO_COSIM_HOME"] = before


def rk4_folder() -> Path | str:
    """The RK4-stepped library FMUs, or a note why there are none."""
    from vco_cosim.fmu import build

    variant_dir = getattr(build, "library_variant_dir", None)
    if variant_dir is None:
        return "skipped: vco_cosim.fmu.build.library_variant_dir does not exist yet"
    return Path(variant_dir("rk4"))


def _master_timing(table: dict[str, Any], min_wall: float, min_runs: int, **kw: Any) -> Timing:
    cfg = RigConfig.from_dict(table, source="bench")
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        return best_of(lambda: simulate(rig, ctrl, **kw).wall_time_s, min_wall, min_runs)


def time_variant(name: str, duration: float, min_wall: float, min_runs: int) -> Timing | str:
    """The timing of variant ``name``, or a note why it was skipped."""
    table = variant_dict(name, duration)
    if name == "fast-rk4":
        folder = rk4_folder()
        if isinstance(folder, str):
            return folder
        with library_fmus_from(folder):
            return _master_timing(table, min_wall, min_runs)
    if name == "fmpy-naive":
        return _naive_timing(table, min_wall, min_runs)
    try:
        RigConfig.from_dict(table, source="bench")
    except ConfigError as exc:
        return f"skipped: {exc}"
    return _master_timing(table, min_wall, min_runs, fast_path=name != "python")


def _naive_timing(table: dict[str, Any], min_wall: float, min_runs: int) -> Timing:
    cfg = RigConfig.from_dict(table, source="bench")
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        d = naive_disturbance(simulate(rig, ctrl))
        return best_of(lambda: naive_loop(rig, ctrl, d, cfg.step)[0], min_wall, min_runs)


def variant_rows(
    duration: float, min_wall: float, min_runs: int, names: tuple[str, ...] = VARIANTS
) -> list[dict[str, Any]]:
    """``{name, us_per_step, rtf, runs, wall_s}`` per variant (``{name, note}`` if skipped)."""
    steps = int(round(duration / BENCH_RUN["simulation"]["step"]))
    rows: list[dict[str, Any]] = []
    for name in names:
        timing = time_variant(name, duration, min_wall, min_runs)
        if isinstance(timing, str):
            rows.append({"name": name, "note": timing})
            continue
        rows.append(
            {
                "name": name,
                "us_per_step": 1e6 * timing.best_wall_s / steps,
                "rtf": duration / timing.best_wall_s,
                "runs": timing.runs,
                "wall_s": timing.total_wall_s,
            }
        )
    return rows


def baseline(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The row the table's ratios refer to: ``fast-rk4``, else ``fast``."""
    timed = {r["name"]: r for r in rows if "rtf" in r}
    return timed.get("fast-rk4") or timed["fast"]


def format_variants(rows: list[dict[str, Any]]) -> str:
    """The variants as a table with each one's speed relative to the baseline."""
    base = baseline(rows)
    lines = [f"{'variant':14s} {'us/step':>9s} {'RTF':>8s} {'vs ' + base['name']:>12s}  runs"]
    for r in rows:
        if "rtf" not in r:
            lines.append(f"{r['name']:14s} {r['note']}")
            continue
        ratio = base["us_per_step"] / r["us_per_step"]
        lines.append(
            f"{r['name']:14s} {r['us_per_step']:9.2f} {r['rtf']:8.1f} {ratio:11.2f}x"
            f"  {r['runs']} ({r['wall_s']:.1f} s)"
        )
    return "\n".join(lines)
