"""`vco-cosim bench --startup`: what a user waits for before a command does its work.

Each case runs the CLI in a fresh interpreter, ``repeat`` times; the best run counts (CPU
and wall): ``--help`` (the command table, no command imported), ``inspect`` of a library
FMU, and a whole small run (the bench's 2 s RCO LQR run, with and without plots).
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


def timed_cli(args: list[str], cwd: Path) -> tuple[float, float]:
    """(CPU, wall) seconds of ``vco-cosim ARGS`` in a fresh interpreter, its children's CPU
    included; a failing run raises RuntimeError."""
    import subprocess

    before = os.times()
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "vco_cosim.cli", *args], cwd=cwd, capture_output=True, text=True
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


def measure_startup(repeat: int) -> list[dict[str, Any]]:
    """``{case, args, cpu_s, wall_s, runs}`` per case: the best CPU and the best wall of
    ``repeat`` runs."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="vco-cosim-startup-") as tmp:
        folder = Path(tmp)
        for case, args in startup_cases(folder).items():
            times = [timed_cli(args, folder) for _ in range(repeat)]
            rows.append(
                {
                    "case": case,
                    "args": ["vco-cosim", *(a.replace(tmp, "TMP") for a in args)],
                    "cpu_s": min(c for c, _ in times),
                    "wall_s": min(w for _, w in times),
                    "runs": repeat,
                }
            )
    return rows


def format_startup(rows: list[dict[str, Any]]) -> str:
    title = f"start-up (best of {rows[0]['runs']})"
    lines = [f"{title:32s} {'CPU s':>7s} {'wall s':>7s}"]
    lines += [f"{r['case']:32s} {r['cpu_s']:7.2f} {r['wall_s']:7.2f}" for r in rows]
    return "\n".join(lines)
