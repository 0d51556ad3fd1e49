"""`vco-cosim run` starts fast (issue 12 item 3) without changing what it writes: the
parent loads no simulation module, the record and summary are the in-memory run's."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from matplotlib.image import imread

from vco_cosim.cli import main
from vco_cosim.commands.run import RUN_PLOTS, write_run_plot
from vco_cosim.cosim.config import load_config
from vco_cosim.cosim.record import RecordedRun
from vco_cosim.cosim.runner import run_config
from vco_cosim.jsonutil import json_safe

#: summary figures that measure this machine, not the run
TIMING_KEYS = ("wall_time_s", "real_time_factor", "record_write_s")
#: modules the parent of a run has no use for (the worker loads them)
WORKER_MODULES = ("pandas", "scipy", "fmpy", "pyarrow", "vco_cosim.cosim.master")

CONFIG = """[simulation]
step = 5e-5
duration = 0.1
seed = 4

[structure]
preset = "rco"

[disturbance]
kind = "white-noise"

[sensor]
noise_std = 0.01

[controller]
kind = "lqr"
"""


def config_file(tmp_path: Path) -> Path:
    path = tmp_path / "rig.toml"
    path.write_text(CONFIG)
    return path


def test_the_record_and_summary_are_the_in_memory_run_s(fmus, tmp_path: Path) -> None:
    """The CSV is byte for byte what pandas writes of the record kept in memory."""
    cfg_path, out = config_file(tmp_path), tmp_path / "out"
    assert main(["run", str(cfg_path), "--out", str(out), "--no-plots"]) == 0
    kept = run_config(load_config(cfg_path))
    assert (out / "timeseries.csv").read_text() == kept.data.to_csv(index=False)
    written = json.loads((out / "summary.json").read_text())
    expected = json_safe(kept.summary())
    for key in TIMING_KEYS:
        assert written.pop(key) > 0
        expected.pop(key, None)
    assert written.pop("record_files") == ["timeseries.csv"]
    assert written.pop("config_file") == str(cfg_path)
    assert written.pop("config") == load_config(cfg_path).to_dict()
    assert written == expected


@pytest.mark.parametrize("plots", [True, False])
def test_the_parent_of_a_run_loads_no_simulation_module(fmus, tmp_path: Path, plots) -> None:
    """In a fresh interpreter: after `run`, pandas, scipy, fmpy ... were never imported
    here (the isolated worker imported them); matplotlib only for the plots."""
    args = ["run", str(config_file(tmp_path)), "--out", str(tmp_path / "out")]
    args += [] if plots else ["--no-plots"]
    code = (
        "import os, sys\nfrom vco_cosim.cli import main\n"
        f"assert main({args!r}) == 0\n"
        "print(os.environ['OPENBLAS_NUM_THREADS'])\n"
        "print(' '.join(m for m in sys.modules if '.' not in m or m.startswith('vco_cosim')))"
    )
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    )
    threads, modules = proc.stdout.splitlines()[-2:]  # after the run's own line
    loaded = set(modules.split())
    assert not loaded & set(WORKER_MODULES), proc.stdout
    assert threads == "1"  # small matrices only: no BLAS thread pool to start or spin
    assert ("matplotlib" in loaded) == plots
    assert sorted(p.name for p in (tmp_path / "out").glob("*.png")) == (
        ["acceleration.png", "control.png"] if plots else []
    )


def test_a_run_needs_no_pandas_in_either_process(fmus, tmp_path: Path) -> None:
    """With ``import pandas`` made to fail (a shadowing package first on the path), the
    LQR run still writes its record and summary: neither the parent nor the isolated
    worker imports pandas (~0.3 s of every run's start)."""
    shim = tmp_path / "shim" / "pandas"
    shim.mkdir(parents=True)
    (shim / "__init__.py").write_text("raise ImportError('pandas is blocked by the test')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(shim.parent), *sys.path])}
    out = tmp_path / "out"
    args = ["run", str(config_file(tmp_path)), "--out", str(out), "--no-plots"]
    code = f"from vco_cosim.cli import main\nraise SystemExit(main({args!r}))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    assert (out / "timeseries.csv").is_file() and (out / "summary.json").is_file()


def test_run_plots_in_two_processes_are_those_drawn_in_turn(
    fmus, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The same pixels whether the plot is rendered in the child or in this process."""
    from vco_cosim.report import plots

    monkeypatch.setattr(threading, "active_count", lambda: 1)  # threads of other tests
    child_runs = plots._child_runs

    def marked(jobs):  # runs in the forked child
        (tmp_path / "child").write_text(str(len(jobs)))
        child_runs(jobs)

    monkeypatch.setattr(plots, "_child_runs", marked)
    out = tmp_path / "out"
    assert main(["run", str(config_file(tmp_path)), "--out", str(out)]) == 0
    assert (tmp_path / "child").read_text() == "1"  # acceleration.png came from the child
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stable"]
    run = _recorded(tmp_path / "again", config_file(tmp_path))
    for name, lines, ylabel in RUN_PLOTS:
        write_run_plot(run, tmp_path / name, lines, ylabel)
        assert (imread(out / name) == imread(tmp_path / name)).all(), name


def _recorded(folder: Path, cfg_path: Path) -> RecordedRun:
    from vco_cosim.cosim.runner import record_run

    folder.mkdir()
    return record_run(load_config(cfg_path), None, folder)


def test_an_adaptive_run_plots_its_theta_beside_the_others(fmus, tmp_path: Path) -> None:
    cfg = tmp_path / "adaptive.toml"
    text = (Path(__file__).resolve().parents[2] / "examples" / "s2_adaptive.toml").read_text()
    cfg.write_text(text.replace("duration = 2.0", "duration = 0.3"))
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--no-progress"]) == 0
    for name in ("acceleration.png", "control.png", "theta.png"):
        image = imread(out / name)
        assert image.shape[0] > 300 and image[..., :3].std() > 0.05, name
    assert not [p.name for p in out.iterdir() if p.name.startswith(".") and "png" in p.name]
