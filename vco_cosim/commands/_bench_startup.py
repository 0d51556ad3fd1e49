"""`vco-cosim bench --startup`: what a user waits for before a command does its work.

Each case runs the CLI in a fresh interpreter, ``repeat`` times; the best run counts (CPU
and wall): ``--help`` (the command table, no command imported), ``inspect`` of a library
FMU, and a whole small run (the bench's 2 s RCO LQR run, with and without plots).

With a ``baseline`` (the python of another installation, e.g. a checkout of main), each
run is followed by the same run of the baseline's CLI: on a loaded machine the ratio of
the two means something where either time alone does not.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from vco_cosim.commands._bench_variants import bench_dict


def toml_text(table: dict[str, dict[str, Any]]) -> str:
    """A configuration of sections of numbers, strings and lists of them as TOML."""

    def value(v: Any) -> str:
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return f'"{v}"' if isinstance(v, str) else repr(v)

    lines = []
    for section, keys in table.items():
        lines += [f"[{section}]", *(f"{k} = {value(v)}" for k, v in keys.items()), ""]
    return "\n".join(lines)


def timed_cli(args: list[str], cwd: Path, python: str = sys.executable) -> tuple[float, float]:
    """(CPU, wall) seconds of ``vco-cosim ARGS`` in a fresh interpreter (``python``), its
    children's CPU included; a failing run raises RuntimeError."""
    import subprocess

    before = os.times()
    t0 = time.perf_counter()
    proc = subprocess.run(
        [python, "-m", "vco_cosim.cli", *args], cwd=cwd, capture_output=True, text=True
    )
    wall = time.perf_counter() - t0
    after = os.times()
    if proc.returncode != 0:
        raise RuntimeError(f"vco-cosim {' '.join(args)}: exit {proc.returncode}: {proc.stderr}")
    cpu = (after.children_user - before.children_user) + (
        after.children_system - before.children_system
    )
    return cpu, wall


def startup_cases(folder: Path) -> dict[str, list[str]]:
    """Case name -> CLI arguments (a run's config and outputs go into ``folder``)."""
    from vco_cosim.paths import fmus_dir

    config = folder / "rco_lqr.toml"
    config.write_text(toml_text(bench_dict(2.0)))
    run = ["run", str(config), "--no-progress", "--out"]
    return {
        "help": ["--help"],
        "inspect": ["inspect", str(fmus_dir() / "sdof.fmu")],
        "run": [*run, str(folder / "run")],
        "run --no-plots": [*run, str(folder / "run-no-plots"), "--no-plots"],
    }


def measure_startup(repeat: int, baseline: str | None = None) -> list[dict[str, Any]]:
    """``{case, args, cpu_s, wall_s, runs}`` per case: the best CPU and the best wall of
    ``repeat`` runs; with ``baseline`` also ``baseline_cpu_s``, ``baseline_wall_s`` (its
    runs alternate with ours) and ``cpu_ratio``, ``wall_ratio`` (ours over the baseline's)."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="vco-cosim-startup-") as tmp:
        folder = Path(tmp)
        (folder / "baseline").mkdir()
        base_cases = startup_cases(folder / "baseline")
        for case, args in startup_cases(folder).items():
            ours, theirs = [], []
            for _ in range(repeat):
                ours.append(timed_cli(args, folder))
                if baseline is not None:
                    theirs.append(timed_cli(base_cases[case], folder, baseline))
            row = {
                "case": case,
                "args": ["vco-cosim", *(a.replace(tmp, "TMP") for a in args)],
                **_best(ours),
                "runs": repeat,
            }
            if theirs:
                base = _best(theirs)
                row |= {f"baseline_{k}": v for k, v in base.items()}
                row |= {"cpu_ratio": row["cpu_s"] / base["cpu_s"]}
                row |= {"wall_ratio": row["wall_s"] / base["wall_s"]}
            rows.append(row)
    return rows


def _best(times: list[tuple[float, float]]) -> dict[str, float]:
    return {"cpu_s": min(c for c, _ in times), "wall_s": min(w for _, w in times)}


def format_startup(rows: list[dict[str, Any]]) -> str:
    title = f"start-up (best of {rows[0]['runs']})"
    with_base = "wall_ratio" in rows[0]
    head = f"{title:32s} {'CPU s':>7s} {'wall s':>7s}"
    if with_base:
        head += f" {'base CPU':>9s} {'base wall':>9s} {'CPU x':>6s} {'wall x':>6s}"
    lines = [head]
    for r in rows:
        line = f"{r['case']:32s} {r['cpu_s']:7.2f} {r['wall_s']:7.2f}"
        if with_base:
            line += f" {r['baseline_cpu_s']:9.2f} {r['baseline_wall_s']:9.2f}"
            line += f" {r['cpu_ratio']:6.2f} {r['wall_ratio']:6.2f}"
        lines.append(line)
    return "\n".join(lines)
