"""`vco-cosim run`: peak memory does not grow with the duration (the record streams to disk)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: runs `vco-cosim run` as its only child and prints the child's peak RSS [kB]
MEASURE = """
import resource, subprocess, sys
subprocess.run([sys.executable, "-m", "vco_cosim", "run", *sys.argv[1:]], check=True,
               stdout=subprocess.DEVNULL)
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
"""


def config(tmp_path: Path, duration: float) -> Path:
    path = tmp_path / f"run{duration:g}.toml"
    path.write_text(
        f"[simulation]\nstep = 5e-5\nduration = {duration}\nseed = 1\n"
        '[structure]\npreset = "rco"\n[disturbance]\nkind = "white-noise"\n'
        '[controller]\nkind = "lqr"\n'
    )
    return path


def peak_rss_kb(tmp_path: Path, duration: float, fmt: str) -> int:
    cfg, out = config(tmp_path, duration), tmp_path / f"out{duration:g}{fmt}"
    args = [str(cfg), "--out", str(out), "--format", fmt, "--no-progress"]
    proc = subprocess.run(
        [sys.executable, "-c", MEASURE, *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    )
    return int(proc.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_a_ten_times_longer_run_needs_no_more_memory(fmus, tmp_path, fmt) -> None:
    """5 s vs 50 s at 20 kHz (the bound of 1.3x is for 20 s vs 200 s; this pair keeps the
    ratio of 10 and the test short). Before streaming, the whole record, its table and
    its plots were held: 323 vs 590 MB peak (20 s vs 200 s: 427 vs 1173 MB); streamed,
    the two peak alike."""
    short, long = peak_rss_kb(tmp_path, 5.0, fmt), peak_rss_kb(tmp_path, 50.0, fmt)
    assert long <= 1.3 * short, (short, long)
    assert (tmp_path / f"out50{fmt}" / f"timeseries.{fmt}").stat().st_size > 40 * 10**6
