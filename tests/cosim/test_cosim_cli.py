"""`vco-cosim run` and `vco-cosim bench`: outputs, atomic writes, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cosim_helpers import RIG_EXAMPLES, max_rel_error, replay

from vco_cosim.cli import main
from vco_cosim.control.base import DiscreteStateSpaceController

ROOT = Path(__file__).resolve().parents[2]

VENDOR_PORTS = """
[structure.ports]
force_input = "{force}"
disturbance_input = "shaker.F"
displacement = "sensor.s"
velocity = "sensor.v"
acceleration = "sensor.a"
"""


def write(tmp_path: Path, body: str, name: str = "rig.toml") -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


def rco(duration: float = 0.1, controller: str = 'kind = "lqr"', extra: str = "") -> str:
    return (
        f"[simulation]\nstep = 5e-5\nduration = {duration}\nseed = 3\n{extra}\n"
        '[structure]\npreset = "rco"\n[disturbance]\nkind = "white-noise"\n'
        f"[sensor]\nnoise_std = 0.01\n[controller]\n{controller}\n"
    )


def vendor(fmu: Path, force: str) -> str:
    return (
        f'[simulation]\nstep = 5e-5\nduration = 0.05\n[structure]\nfmu = "{fmu}"\n'
        + VENDOR_PORTS.format(force=force)
    )


def test_run_writes_timeseries_summary_and_plots(fmus, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["run", str(write(tmp_path, rco())), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        ".vco-cosim-output.json",
        "acceleration.png",
        "control.png",
        "summary.json",
        "timeseries.csv",
    ]
    df = pd.read_csv(out / "timeseries.csv")
    assert list(df.columns) == [
        "time",
        "disturbance",
        "control",
        "acceleration",
        "acceleration_true",
        "displacement",
        "velocity",
        "force",
    ]
    s = json.loads((out / "summary.json").read_text())
    assert s["stable"] is True and s["steps"] == 2000 and len(s["L"]) == 2
    assert s["L"][0] == pytest.approx(np.sum(df["acceleration"][:1000] ** 2) / 20000.0)
    assert s["rms_acceleration"] == pytest.approx(np.sqrt(np.mean(df["acceleration"] ** 2)))
    assert s["config"]["controller"]["kind"] == "lqr" and s["wall_time_s"] > 0
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_controller_json_replays_the_csv(fmus, tmp_path: Path) -> None:
    from vco_cosim.control.design import design_controller

    ctrl = design_controller("lqr", {}, 5e-5)
    ctrl_path = tmp_path / "controller.json"
    ctrl_path.write_text(json.dumps(ctrl.to_dict()))
    out = tmp_path / "out"
    cfg = write(tmp_path, rco(controller='kind = "none"'))
    assert (
        main(["run", str(cfg), "--out", str(out), "--controller", str(ctrl_path), "--no-plots"])
        == 0
    )
    df = pd.read_csv(out / "timeseries.csv")
    loaded = DiscreteStateSpaceController.from_dict(json.loads(ctrl_path.read_text()))
    u = replay(loaded, df["acceleration"].to_numpy())
    assert max_rel_error(u, df["control"].to_numpy()) < 1e-9


def test_rerun_replaces_the_folder_and_failure_leaves_it(fmus, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "stale.txt").write_text("old")
    cfg = write(tmp_path, rco(0.05))
    assert main(["run", str(cfg), "--out", str(out), "--no-plots"]) == 2  # not ours
    assert main(["run", str(cfg), "--out", str(out), "--no-plots", "--overwrite"]) == 0
    assert not (out / "stale.txt").exists() and (out / "summary.json").exists()
    before = (out / "summary.json").read_text()
    bad = write(tmp_path, rco(0.05, extra="divergence_bound = -1"), "bad.toml")
    assert main(["run", str(bad), "--out", str(out)]) == 2
    assert (out / "summary.json").read_text() == before


@pytest.mark.parametrize(
    ("force", "message"),
    [
        (
            "frame.F",
            "[structure.ports] force_input: variable 'frame.F' not found in vendor_frame.fmu",
        ),
        (
            "sensor.a",
            "force_input: variable 'sensor.a' of vendor_frame.fmu has causality 'output'",
        ),
    ],
)
def test_bad_port_map_is_one_line(vendor_fmus, tmp_path, capsys, force, message) -> None:
    out = tmp_path / "out"
    code = main(["run", str(write(tmp_path, vendor(vendor_fmus["cs"], force))), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1
    assert not out.exists()


def test_step_the_fmu_cannot_take_exits_cleanly(fmus, tmp_path, capsys) -> None:
    body = rco(0.05, controller='kind = "none"', extra="divergence_bound = 1e300")
    body = body.replace('preset = "rco"', 'preset = "rco"\nparameters = { k = 1e80 }')
    out = tmp_path / "out"
    assert main(["run", str(write(tmp_path, body)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "sdof.fmu (structure): fmi2DoStep(t=" in err and err.count("\n") == 1
    assert not out.exists()


def test_diverging_run_keeps_record_and_exits_nonzero(fmus, tmp_path, capsys) -> None:
    body = rco(1.0, controller='kind = "lqr"\ngain_scale = 1000.0', extra="divergence_bound = 1e4")
    out = tmp_path / "out"
    assert main(["run", str(write(tmp_path, body)), "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "unstable" in err and err.count("\n") == 1
    s = json.loads((out / "summary.json").read_text())
    df = pd.read_csv(out / "timeseries.csv")
    assert s["stable"] is False and len(df) == s["steps"] + 1
    first = np.flatnonzero(np.abs(df["acceleration_true"].to_numpy()) > 1e4)[0]
    assert df["time"].iloc[-1] - df["time"].iloc[first] <= 0.01


def test_errors_reach_the_shell_without_traceback(vendor_fmus, tmp_path) -> None:
    cfg = write(tmp_path, vendor(vendor_fmus["cs"], "frame.F"))
    proc = subprocess.run(
        [sys.executable, "-m", "vco_cosim", "run", str(cfg), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().endswith("variable 'frame.F' not found in vendor_frame.fmu")


def test_bench_json_reports_both_loops(fmus, capsys) -> None:
    assert main(["bench", "--json", "--duration", "0.02", "--variant-wall", "0"]) == 0
    r = json.loads(capsys.readouterr().out)
    for key in ("rtf", "naive_rtf", "speedup", "steps_per_s", "naive_steps_per_s"):
        assert r[key] > 0
    assert r["speedup"] == pytest.approx(r["rtf"] / r["naive_rtf"])
    assert r["steps"] == 400 and r["fast_vs_python_max_abs_diff"] < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("name", RIG_EXAMPLES)
def test_examples_run(fmus, tmp_path, name) -> None:
    out = tmp_path / name
    assert (
        main(["run", str(ROOT / "examples" / f"{name}.toml"), "--out", str(out), "--no-plots"]) == 0
    )
    assert json.loads((out / "summary.json").read_text())["stable"] is True


def test_adaptive_run_writes_its_theta_history(fmus, tmp_path) -> None:
    # a fresh interpreter, as a user runs it: the worker has not imported pandas, so the
    # tables must be written all the same (they once were skipped when pandas went lazy)
    out = tmp_path / "adaptive"
    cfg = ROOT / "examples" / "s2_adaptive.toml"
    cmd = [sys.executable, "-m", "vco_cosim", "run", str(cfg), "--out", str(out), "--no-plots"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    hist = pd.read_csv(out / "adaptation_history.csv")
    evals = pd.read_csv(out / "adaptation_evaluations.csv")
    assert len(hist) == 40000 // 2000 and len(evals) == 40000 // 1000
    summary = json.loads((out / "summary.json").read_text())
    last = hist.iloc[-1][[f"theta_next_{i}" for i in range(4)]].to_numpy(dtype=float)
    assert summary["theta_final"] == pytest.approx(list(last), abs=0.0)
    assert np.any(last != 0.0)


@pytest.mark.parametrize(
    ("case", "needle"),
    [
        ("config", "folder: is a folder, not a configuration file"),
        ("controller", "folder: is a folder, not a controller file"),
        ("fmu", "[structure] fmu: is a folder, not a file"),
        ("csv", "[disturbance] path: is a folder, not a file"),
        ("ssp", "folder: is a folder, not an SSP/SSD file"),
    ],
)
def test_folder_given_as_a_file_is_called_a_folder(tmp_path, capsys, case, needle) -> None:
    folder = tmp_path / "folder"
    folder.mkdir()
    rig = write(tmp_path, rco(controller='kind = "none"'))
    bodies = {
        "fmu": f'[structure]\nfmu = "{folder}"\n',
        "csv": f'[structure]\npreset = "rco"\n[disturbance]\nkind = "csv"\npath = "{folder}"\n',
        "ssp": f'ssp = "{folder.name}"\n',
    }
    argv = ["run", str(rig), "--out", str(tmp_path / "out")]
    if case == "config":
        argv[1] = str(folder)
    elif case == "controller":
        argv += ["--controller", str(folder)]
    else:
        argv[1] = str(write(tmp_path, bodies[case], name=f"{case}.toml"))
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert "no such" not in err[0]


def test_inspect_of_a_folder_says_it_is_a_folder(tmp_path, capsys) -> None:
    assert main(["inspect", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "is a folder, not a file" in err and "unpacked" in err and "no such" not in err


def test_report_of_a_folder_says_it_is_a_folder(tmp_path, capsys) -> None:
    out = tmp_path / "r.md"
    assert main(["report", str(tmp_path), "--format", "md", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "is a folder, not a controller file" in err and not out.exists()


# --- the record streamed to disk ------------------------------------------------------------


def test_parquet_record_holds_the_csv_record(fmus, tmp_path: Path) -> None:
    cfg = write(tmp_path, rco(0.3))
    for fmt in ("csv", "parquet"):
        out = tmp_path / fmt
        assert main(["run", str(cfg), "--out", str(out), "--format", fmt, "--no-plots"]) == 0
    csv = pd.read_csv(tmp_path / "csv" / "timeseries.csv")
    parquet = pd.read_parquet(tmp_path / "parquet" / "timeseries.parquet")
    pd.testing.assert_frame_equal(parquet, csv, check_exact=True)
    assert sorted(p.name for p in (tmp_path / "parquet").iterdir()) == [
        ".vco-cosim-output.json",
        "summary.json",
        "timeseries.parquet",
    ]
    summary = json.loads((tmp_path / "parquet" / "summary.json").read_text())
    assert summary["record_files"] == ["timeseries.parquet"] and summary["record_write_s"] >= 0


def test_a_record_larger_than_the_disk_is_refused_up_front(fmus, tmp_path, capsys) -> None:
    """duration = 1e6 s: 2e10 rows; one line naming size, free space and the remedies."""
    out = tmp_path / "out"
    cfg = write(tmp_path, rco(1e6))
    assert main(["run", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "20,000,000,000 steps needs about" in err
    assert "free" in err and "--format parquet" in err and "larger step" in err
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["rig.toml"]


def test_free_space_decides_and_parquet_is_not_suggested_twice(
    fmus, tmp_path, capsys, monkeypatch
) -> None:
    from vco_cosim.commands import run as run_command

    monkeypatch.setattr(run_command, "_free_bytes", lambda out: 10_000)
    cfg = write(tmp_path, rco(0.05))
    assert main(["run", str(cfg), "--out", str(tmp_path / "o"), "--format", "parquet"]) == 2
    err = capsys.readouterr().err
    assert "1e+04 B free" in err or "10 kB free" in err
    assert "--format parquet" not in err and not (tmp_path / "o").exists()


def test_a_large_record_is_announced_before_the_run(fmus, tmp_path, capsys, monkeypatch) -> None:
    from vco_cosim.commands import run as run_command

    monkeypatch.setattr(run_command, "ANNOUNCE_BYTES", 1000)
    cfg = write(tmp_path, rco(0.05))
    assert main(["run", str(cfg), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "the record of 1,000 steps will take about 169 kB (csv)" in err[0]


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_interrupt_during_the_run_leaves_nothing(fmus, tmp_path, capsys, monkeypatch, fmt) -> None:
    """Ctrl-C while the record streams: no output folder, no hidden temporary, old one kept."""
    from vco_cosim.cosim import record

    out = tmp_path / "out"
    # in-process, so the patched RecordStats raises here (a worker's Ctrl-C: tests/test_cli.py)
    cfg = write(tmp_path, rco(0.5, extra="isolate = false"))
    assert main(["run", str(cfg), "--out", str(out), "--no-plots"]) == 0
    before = (out / "summary.json").read_text()
    calls = []
    add = record.RecordStats.add

    def interrupted(self, k0, k1, arrays):
        calls.append(k0)
        if len(calls) == 2:  # the second of two chunks (4000 steps, then 6000)
            raise KeyboardInterrupt
        add(self, k0, k1, arrays)

    monkeypatch.setattr(record.RecordStats, "add", interrupted)
    assert main(["run", str(cfg), "--out", str(out), "--format", fmt]) == 130
    assert len(calls) == 2 and (out / "summary.json").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "rig.toml"]


def test_a_growing_run_is_unstable_with_its_whole_record(fmus, tmp_path, capsys) -> None:
    """gain_scale = -1: L grows ~100x per interval but stays below the bound."""
    body = rco(0.2, controller='kind = "lqr"\ngain_scale = -1.0')
    out = tmp_path / "out"
    assert main(["run", str(write(tmp_path, body)), "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sustained growth of L (3.57)" in err
    s = json.loads((out / "summary.json").read_text())
    df = pd.read_csv(out / "timeseries.csv")
    assert s["stable"] is False and len(df) == s["steps"] == 4000
    assert np.all(np.abs(df["acceleration_true"]) < 1e6)  # below the divergence bound
