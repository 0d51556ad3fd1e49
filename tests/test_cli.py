"""The CLI entry point: Ctrl-C (exit 130) and SIGTERM (exit 143) at any moment, one line and
no traceback, temporaries removed; warnings as one line (issue 10, defects 8 and 10)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from vco_cosim.cli import COMMANDS, command_module, main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SIGNALS = [(signal.SIGINT, 130), (signal.SIGTERM, 143)]

# Runs the CLI like the console script does; PAUSE_AT (a module, or "write") makes the
# process print "PAUSED" and sleep at that point, so that the test can signal it there.
DRIVER = textwrap.dedent(
    """
    import importlib.abc, os, sys, time

    def pause():
        print("PAUSED", flush=True)
        time.sleep(120)

    class PauseOnImport(importlib.abc.MetaPathFinder):
        def __init__(self, where):
            self.where = where

        def find_spec(self, name, path=None, target=None):
            if name == self.where:
                pause()
            return None

    def slow_writes():
        import vco_cosim.outputs as outputs

        real = outputs.write_marker

        def slow_marker(folder, command, **extra):
            (folder / "half-written.csv").write_text("x" * 100000)
            pause()
            return real(folder, command, **extra)

        outputs.write_marker = slow_marker

    if __name__ == "__main__":  # worker processes (spawn) import this file too
        where = os.environ.get("PAUSE_AT", "")
        sys.meta_path.insert(0, PauseOnImport(where))
        if where == "write":
            slow_writes()
        from vco_cosim.cli import main

        sys.exit(main(sys.argv[1:]))
    """
)


def start(
    tmp_path: Path, args: list[str], pause_at: str = "", session: bool = False
) -> subprocess.Popen:
    """The CLI in a child process with Ctrl-C enabled (a parent may have it ignored); with
    ``session``, in a process group of its own, as a terminal runs it."""
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    env = {**os.environ, "PAUSE_AT": pause_at, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, str(driver), *args],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        start_new_session=session,
    )


def wait_for_pause(proc: subprocess.Popen) -> None:
    line = proc.stdout.readline()
    assert line.strip() == "PAUSED", line + proc.stderr.read()


def finish(proc: subprocess.Popen) -> tuple[int, str]:
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err


def hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def short_config(tmp_path: Path, duration: float) -> Path:
    cfg = tmp_path / "cfg.toml"
    text = (EXAMPLES / "rco_lqr.toml").read_text()
    cfg.write_text(text.replace("duration = 2.0", f"duration = {duration}"))
    return cfg


@pytest.mark.parametrize(("signum", "code"), SIGNALS)
@pytest.mark.parametrize("module", ["vco_cosim.commands.run", "numpy"])
def test_signal_while_the_commands_load_is_one_line(tmp_path, signum, code, module) -> None:
    proc = start(tmp_path, ["run", "--help"], pause_at=module)
    wait_for_pause(proc)
    proc.send_signal(signum)
    rc, err = finish(proc)
    assert rc == code
    assert err == "vco-cosim: interrupted\n"


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "code"), SIGNALS)
def test_signal_during_a_run_leaves_no_temporary(fmus, tmp_path, signum, code) -> None:
    cfg = short_config(tmp_path, 30.0)
    proc = start(tmp_path, ["run", str(cfg), "--out", "out", "--no-plots", "--no-progress"])
    while not [p for p in tmp_path.glob(".out.*")]:  # the temporary: the run has started
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.005)
    proc.send_signal(signum)
    rc, err = finish(proc)
    assert rc == code
    assert err == "vco-cosim run: interrupted\n"
    assert hidden(tmp_path) == [] and not (tmp_path / "out").exists()


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "code"), SIGNALS)
def test_signal_during_the_write_keeps_the_old_output(fmus, tmp_path, signum, code) -> None:
    cfg = short_config(tmp_path, 0.05)
    args = ["run", str(cfg), "--out", "out", "--no-plots", "--no-progress"]
    assert finish(start(tmp_path, args))[0] == 0
    before = (tmp_path / "out" / "summary.json").read_text()
    proc = start(tmp_path, args, pause_at="write")
    wait_for_pause(proc)
    proc.send_signal(signum)
    rc, err = finish(proc)
    assert rc == code
    assert err == "vco-cosim run: interrupted\n"
    assert (tmp_path / "out" / "summary.json").read_text() == before
    assert not (tmp_path / "out" / "half-written.csv").exists()
    assert hidden(tmp_path) == []


def test_warnings_are_one_line_without_a_source_path(tmp_path) -> None:
    cfg = tmp_path / "bad_vco.toml"
    cfg.write_text((EXAMPLES / "rco_lqr.toml").read_text() + "\n[vco]\nmv = 1.0\n")
    proc = start(tmp_path, ["design", str(cfg), "--out", "c.json", "--force-vco"])
    rc, err = finish(proc)
    assert rc == 0
    lines = err.splitlines()
    assert lines and lines[0].startswith("vco-cosim design: warning: VCO unsuitable")
    assert all(ln.startswith("vco-cosim design: warning: ") for ln in lines), err
    assert ".py" not in err and "warnings.warn" not in err
    assert json.loads((tmp_path / "c.json").read_text())["design"]["written_by"]["tool"]


def test_the_handlers_of_the_caller_come_back_after_main(tmp_path) -> None:
    before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    assert main(["presets", "--json"]) == 0
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_the_entry_point_imports_nothing_heavy_before_its_handlers() -> None:
    """The window in which Ctrl-C could still print a traceback stays milliseconds long."""
    code = (
        "import sys, vco_cosim.cli; "
        "print(sorted(m for m in ('numpy', 'pandas', 'matplotlib', 'fmpy', 'scipy') "
        "if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    assert out.stdout.strip() == "[]"


@pytest.mark.slow
def test_ctrl_c_to_a_parallel_tune_keeps_the_old_folder_and_no_worker_complains(
    tmp_path,
) -> None:
    """A terminal's Ctrl-C reaches the tune and its worker processes (one process group)."""
    from vco_cosim.outputs import write_marker

    old = tmp_path / "T"
    old.mkdir()
    (old / "history.csv").write_text("trial,iteration,J\n0,0,1.0\n")
    write_marker(old, "tune")
    cfg = tmp_path / "tune.toml"
    text = (EXAMPLES / "tune_rco.toml").read_text()
    cfg.write_text(text.replace("duration = 2.56", "duration = 0.05"))
    args = ["tune", str(cfg), "--out", "T", "--trials", "2", "--workers", "2"]
    proc = start(tmp_path, [*args, "--iterations", "100000", "--no-progress"], session=True)
    while not list(tmp_path.glob(".T.*/.trials/trial_*.csv")):  # a trial is running
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    rc, err = finish(proc)
    assert rc == 130
    assert (
        err.startswith("vco-cosim tune: interrupted; partial results in ") and "\n" not in err[:-1]
    )
    partial = Path(err.strip().split("partial results in ", 1)[1].rstrip("/"))
    assert partial.name.startswith("T.partial-") and (partial / "history.csv").is_file()
    assert (old / "history.csv").read_text() == "trial,iteration,J\n0,0,1.0\n"
    assert hidden(tmp_path) == []


HEAVY = ("numpy", "pandas", "scipy", "matplotlib", "fmpy", "control", "cvxpy", "pyarrow")


def modules_after(argv: list[str]) -> set[str]:
    """The modules a fresh interpreter holds after ``main(argv)`` (issue 12 item 3)."""
    code = (
        "import sys\n"
        "from vco_cosim.cli import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(' '.join(sorted(sys.modules)), file=sys.stderr)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    return set(out.stderr.split())


def test_help_imports_no_command_and_nothing_heavy() -> None:
    loaded = modules_after(["--help"])
    assert not {m.split(".")[0] for m in loaded} & set(HEAVY)
    assert not [m for m in loaded if m.startswith("vco_cosim.commands.")]


def test_a_command_loads_its_own_module_only() -> None:
    loaded = modules_after(["presets", "--json"])
    commands = {m for m in loaded if m.startswith("vco_cosim.commands.")}
    assert commands <= {"vco_cosim.commands.presets", "vco_cosim.commands._common"}
    assert "vco_cosim.commands.presets" in commands
    assert not {m.split(".")[0] for m in loaded} & {"pandas", "scipy", "matplotlib"}


@pytest.mark.parametrize("command", COMMANDS, ids=[c.name for c in COMMANDS])
def test_the_command_table_matches_each_module_and_its_help_works(command, capsys) -> None:
    module = command_module(command)
    assert (command.name, command.help) == (module.NAME, module.HELP)
    with pytest.raises(SystemExit) as exit_:
        main([command.name, "--help"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: vco-cosim {command.name} ")


@pytest.mark.parametrize(("preset", "expected"), [(None, "1"), ("2", "2")])
def test_every_command_starts_numpy_with_one_blas_thread_unless_told(preset, expected) -> None:
    """`reproduce` (no id: the list) does linear algebra and gets one BLAS thread too; a
    user's own OPENBLAS_NUM_THREADS stands."""
    code = (
        "import os\nfrom vco_cosim.cli import main\nmain(['reproduce'])\n"
        "print(os.environ['OPENBLAS_NUM_THREADS'])"
    )
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if preset is not None:
        env["OPENBLAS_NUM_THREADS"] = preset
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    )
    assert proc.stdout.splitlines()[-1] == expected
