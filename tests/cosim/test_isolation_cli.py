"""Commands with FMUs that crash, abort or hang: one line, exit 2 (130 on Ctrl-C), no
temporary folder left behind (defect 5 of issue 10)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pytest
from fault_fmus import FAULTS, build_fault_fmu

from vco_cosim.cli import main

ROOT = Path(__file__).resolve().parents[2]
STEP_CRASH = "crash.fmu (structure) crashed (SIGSEGV) in fmi2DoStep at t = 0.0100 s"
LINEARIZE_CRASH = (
    "crash_linearize.fmu (linearisation) crashed (SIGSEGV) in fmi2GetDerivatives at t = 0.0000 s"
)


@pytest.fixture(scope="session")
def faulty(fmus: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with every FMU of fault_fmus.FAULTS (needs gcc)."""
    folder = tmp_path_factory.mktemp("fault_fmus")
    try:
        for name in FAULTS:
            build_fault_fmu(name, folder)
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"cannot build the test FMUs ({exc})")
    return folder


@pytest.fixture()
def fresh_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The temporary folder of this test's commands (must be empty afterwards)."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    monkeypatch.setenv("TMPDIR", str(folder))  # for spawned campaign workers
    return folder


def rig(faulty: Path, tmp_path: Path, fmu: str, simulation: str = "", name: str = "rig") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(
        f"[simulation]\nstep = 5e-5\nduration = 0.05\n{simulation}\n"
        f'[structure]\nfmu = "{faulty / fmu}"\n[controller]\nkind = "lqr"\n'
    )
    return path


def one_line(capsys: pytest.CaptureFixture) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.parametrize(
    ("fmu", "simulation", "message"),
    [
        ("crash.fmu", "", STEP_CRASH),
        ("abort.fmu", "", "abort.fmu (structure) crashed (SIGABRT) in fmi2DoStep at t = 0.0100 s"),
        (
            "crash_instantiate.fmu",
            "",
            "crash_instantiate.fmu (structure) crashed (SIGSEGV) in fmi2Instantiate",
        ),
        (
            "crash_init.fmu",
            "",
            "crash_init.fmu (structure) crashed (SIGSEGV) in fmi2ExitInitializationMode "
            "at t = 0.0000 s",
        ),
        (
            "crash_get.fmu",
            "fast_path = false",
            "crash_get.fmu (structure) crashed (SIGSEGV) in fmi2GetReal at t = 0.0100 s",
        ),
        (
            "hang.fmu",
            "fmu_timeout = 1",
            "hang.fmu (structure) did not return from fmi2DoStep within 1 s (t = 0.0100 s)",
        ),
    ],
    ids=["segfault-in-step", "abort", "instantiate", "exit-init", "get-real", "hang-timeout"],
)
def test_run_reports_the_fault_in_one_line(
    faulty, tmp_path, fresh_tmp, capsys, fmu, simulation, message
) -> None:
    out = tmp_path / "out"
    assert main(["run", str(rig(faulty, tmp_path, fmu, simulation)), "--out", str(out)]) == 2
    assert one_line(capsys) == f"vco-cosim run: error: {message}"
    assert not out.exists() and leftovers(fresh_tmp) == []


def test_the_same_rig_with_a_healthy_fmu_runs(faulty, tmp_path, fresh_tmp) -> None:
    out = tmp_path / "out"
    assert main(["run", str(rig(faulty, tmp_path, "healthy.fmu")), "--out", str(out)]) == 0
    assert len(pd.read_csv(out / "timeseries.csv")) == 1000
    assert leftovers(fresh_tmp) == []


@pytest.mark.parametrize(
    ("fmu", "args", "simulation", "message"),
    [
        ("crash_linearize.fmu", [], "", LINEARIZE_CRASH),  # the exact FRF's linearisation
        ("crash.fmu", [], "", STEP_CRASH),  # the estimate's co-simulation
        (
            "hang_linearize.fmu",
            [],
            "fmu_timeout = 1",
            "hang_linearize.fmu (linearisation) did not return from fmi2GetDerivatives "
            "within 1 s (t = 0.0000 s)",
        ),
    ],
    ids=["linearisation", "estimate", "linearisation-hang"],
)
def test_frf_reports_the_fault(
    faulty, tmp_path, fresh_tmp, capsys, fmu, args, simulation, message
) -> None:
    out = tmp_path / "frf"
    cfg = rig(faulty, tmp_path, fmu, simulation)
    assert main(["frf", str(cfg), "--out", str(out), *args]) == 2
    assert one_line(capsys) == f"vco-cosim frf: error: {message}"
    assert not out.exists() and leftovers(fresh_tmp) == []


@pytest.mark.parametrize(
    ("fmu", "method", "message"),
    [("crash_linearize.fmu", "auto", LINEARIZE_CRASH), ("crash.fmu", "simulate", STEP_CRASH)],
    ids=["linearisation", "simulation"],
)
def test_robustness_reports_the_fault(
    faulty, tmp_path, fresh_tmp, capsys, fmu, method, message
) -> None:
    out = tmp_path / "map"
    cfg = rig(faulty, tmp_path, fmu)
    code = main(["robustness", str(cfg), "--erk", "0", "--erc", "0", "--method", method,
                 "--out", str(out), "--no-progress"])  # fmt: skip
    assert code == 2
    assert one_line(capsys) == f"vco-cosim robustness: error: {message}"
    assert not out.exists() and leftovers(fresh_tmp) == []


def test_design_survives_a_crash_in_instantiate(faulty, tmp_path, fresh_tmp, capsys) -> None:
    out = tmp_path / "controller.json"
    assert (
        main(["design", str(rig(faulty, tmp_path, "crash_instantiate.fmu")), "--out", str(out)])
        == 2
    )
    assert one_line(capsys).endswith(
        "crash_instantiate.fmu (structure) crashed (SIGSEGV) in fmi2Instantiate"
    )
    assert not out.exists() and leftovers(fresh_tmp) == []


@pytest.mark.slow
def test_campaign_records_the_crash_as_that_run_s_error(faulty, tmp_path, fresh_tmp) -> None:
    rig(faulty, tmp_path, "healthy.fmu", name="base")
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        'base = "base.toml"\n[[list]]\n"simulation.seed" = 1\n'
        f'[[list]]\n"structure.fmu" = "{faulty / "crash.fmu"}"\n'
        '[[list]]\n"simulation.seed" = 2\n'
    )
    out = tmp_path / "campaign"
    assert main(["campaign", str(sweep), "--out", str(out), "--workers", "1", "--no-progress"]) == 4
    table = pd.read_csv(out / "results.csv")
    assert table["status"].tolist() == ["ok", "error", "ok"]
    assert table["error"].iloc[1] == STEP_CRASH
    assert leftovers(fresh_tmp) == []


def test_campaign_check_survives_a_crash_in_instantiate(
    faulty, tmp_path, fresh_tmp, capsys
) -> None:
    rig(faulty, tmp_path, "healthy.fmu", name="base")
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        f'base = "base.toml"\n[[list]]\n"structure.fmu" = "{faulty / "crash_instantiate.fmu"}"\n'
    )
    assert main(["campaign", str(sweep), "--out", str(tmp_path / "c"), "--no-progress"]) == 2
    line = one_line(capsys)
    assert line.startswith("vco-cosim campaign: error: sweep.toml: ")
    assert line.endswith("crash_instantiate.fmu (structure) crashed (SIGSEGV) in fmi2Instantiate")
    assert leftovers(fresh_tmp) == []


def test_regress_names_the_crashing_case(faulty, tmp_path, fresh_tmp, capsys) -> None:
    suite = tmp_path / "suite.toml"
    suite.write_text(
        '[defaults]\nsignals = ["acceleration"]\n'
        "[defaults.config.simulation]\nstep = 5e-5\nduration = 0.05\n"
        f'[[case]]\nname = "crashing"\n'
        f'config = {{ structure = {{ fmu = "{faulty / "crash.fmu"}" }} }}\n'
    )
    assert main(["regress", "--update", "--suite", str(suite)]) == 2
    assert f"case 'crashing': FmuCrashError: {STEP_CRASH}" in capsys.readouterr().err
    assert leftovers(fresh_tmp) == []


@pytest.mark.slow
def test_tune_with_the_fmu_loss_reports_the_crash(faulty, tmp_path, fresh_tmp, capsys) -> None:
    cfg = rig(faulty, tmp_path, "crash.fmu")
    cfg.write_text(cfg.read_text() + '[tuning]\nloss = "fmu"\nduration = 0.05\n')
    out = tmp_path / "tuned"
    code = main(["tune", str(cfg), "--out", str(out), "--trials", "1", "--iterations", "2",
                 "--no-progress"])  # fmt: skip
    assert code == 2
    assert (
        capsys.readouterr().err.strip().splitlines()[-1] == f"vco-cosim tune: error: {STEP_CRASH}"
    )
    assert leftovers(fresh_tmp) == []


def _cli_on_a_hanging_fmu(faulty: Path, tmp_path: Path, stop: signal.Signals) -> tuple:
    """Start `vco-cosim run` on hang.fmu, wait until it hangs, send ``stop``."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    cfg = rig(faulty, tmp_path, "hang.fmu")
    hanging = tmp_path / "hanging"  # the FMU creates it as its endless fmi2DoStep begins
    env = {**os.environ, "TMPDIR": str(tmp), "FAULT_FMU_HANG_MARK": str(hanging)}
    cmd = [sys.executable, "-m", "vco_cosim", "run", str(cfg), "--out", str(tmp_path / "out")]
    proc = subprocess.Popen(cmd, env=env, cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        while not hanging.exists():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.1)
        assert list(tmp.glob("vco-cosim-run-*/vco-cosim-structure-*"))
        proc.send_signal(stop)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, err, leftovers(tmp)


def test_ctrl_c_stops_a_hanging_fmu(faulty, tmp_path) -> None:
    code, err, left = _cli_on_a_hanging_fmu(faulty, tmp_path, signal.SIGINT)
    assert (code, err.strip(), left) == (130, "vco-cosim run: interrupted", [])


@pytest.mark.slow
def test_sigterm_stops_a_hanging_fmu_and_cleans_up(faulty, tmp_path) -> None:
    """SIGTERM: the worker is killed, the CLI cleans up and exits 128 + 15 with one line."""
    code, err, left = _cli_on_a_hanging_fmu(faulty, tmp_path, signal.SIGTERM)
    assert code == 128 + signal.SIGTERM and left == []
    assert err.strip().count("\n") == 0 and err.startswith("vco-cosim run: ")


def test_bench_reports_the_fast_path_with_and_without_isolation(fmus, capsys) -> None:
    args = [
        "bench",
        "--json",
        "--duration",
        "0.02",
        "--repeat",
        "1",
        "--isolation-wall",
        "0.05",
        "--variant-wall",
        "0",
    ]
    assert main(args) == 0
    r = json.loads(capsys.readouterr().out)
    assert all(n >= 1 for n in r["isolation_runs"])
    assert all(wall >= 0.05 for wall in r["isolation_wall_s"])
    assert r["isolated_rtf"] > 0 and r["isolation_overhead_s"] > 0
    assert r["isolation_ratio"] == pytest.approx(r["isolated_rtf"] / r["in_process_rtf"])
    assert r["rtf"] >= r["in_process_rtf"]  # the best in-process run of all counts
