"""Every command with an output path, given hostile or mistaken outputs (issue 10, defects
1-3): refused with one line and exit 2, before anything is computed, and nothing changed."""

from __future__ import annotations

import errno
import functools
import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pytest

from vco_cosim.cli import main
from vco_cosim.outputs import MARKER_NAME, write_marker

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def data_home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the project's data (FMUs, Modelica, suite, examples): VCO_COSIM_HOME."""
    home = tmp_path_factory.mktemp("data_home")
    for name in ("fmus", "modelica", "regress", "examples", "tests/cosim/data/ssp"):
        shutil.copytree(ROOT / name, home / name)
    return home


class Sandbox:
    """Inputs in ``inputs/``, the current folder ``work/``, HOME ``home/``, all in ``root``."""

    def __init__(self, root: Path, data: Path) -> None:
        self.root, self.data = root, data
        self.inputs = root / "inputs"
        self.inputs.mkdir()
        rco = (data / "examples" / "rco_lqr.toml").read_text()
        self.cfg = self.inputs / "cfg.toml"
        self.cfg.write_text(_short(rco))
        (self.inputs / "rco_lqr.toml").write_text(_short(rco))
        self.sweep = self.inputs / "sweep.toml"
        self.sweep.write_text('base = "rco_lqr.toml"\n[grid]\n"simulation.seed" = [1]\n')
        self.tune_cfg = self.inputs / "tune.toml"
        self.tune_cfg.write_text((data / "examples" / "tune_rco.toml").read_text())
        self.controller = self.inputs / "controller.json"
        self.controller.write_text(json.dumps(_controller_doc()))
        self.suite = data / "regress" / "suite.toml"
        self.manifest = data / "modelica" / "build.toml"
        self.victim = root / "victim"
        self.victim.mkdir()
        (self.victim / "thesis.tex").write_text("years of work")
        self.plain = root / "plain.txt"
        self.plain.write_text("keep me")
        self.other = root / "other"
        self.other.mkdir()
        (self.other / "x.csv").write_text("1")
        write_marker(self.other, "no-such-command")
        (root / "home").mkdir()
        self.work = root / "work"
        self.work.mkdir()


def _short(toml: str) -> str:
    return toml.replace("duration = 2.0", "duration = 0.05")


@functools.cache
def _controller_doc() -> dict:
    from vco_cosim.control.design import design_controller

    return design_controller("lqr", {}, 5e-5).to_dict()


@pytest.fixture
def box(tmp_path: Path, data_home: Path, monkeypatch: pytest.MonkeyPatch) -> Sandbox:
    box = Sandbox(tmp_path, data_home)
    monkeypatch.setenv("VCO_COSIM_HOME", str(data_home))
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.chdir(box.work)
    return box


# command -> (argv for an output path, the folder holding one of its inputs)
FolderCommand = tuple[Callable[[Sandbox, str], list[str]], Callable[[Sandbox], Path]]
FOLDER_COMMANDS: dict[str, FolderCommand] = {
    "run": (lambda b, o: ["run", str(b.cfg), "--out", o, "--no-plots"], lambda b: b.inputs),
    "frf": (lambda b, o: ["frf", str(b.cfg), "--out", o, "--no-estimate"], lambda b: b.inputs),
    "demo": (lambda b, o: ["demo", "--out", o, "--duration", "0.1"], lambda b: b.data / "fmus"),
    "robustness": (
        lambda b, o: ["robustness", str(b.cfg), "--out", o, "--erk", "0", "--erc", "0"],
        lambda b: b.inputs,
    ),
    "report": (
        lambda b, o: ["report", str(b.controller), "--format", "csv", "--out", o],
        lambda b: b.inputs,
    ),
    "regress": (
        lambda b, o: ["regress", "--suite", str(b.suite), "--report", o],
        lambda b: b.data / "regress",
    ),
    "reproduce": (lambda b, o: ["reproduce", "fig2.4", "--out", o], lambda b: b.data / "fmus"),
    "tune": (
        lambda b, o: ["tune", str(b.tune_cfg), "--out", o, "--trials", "1", "--no-progress"],
        lambda b: b.inputs,
    ),
    "campaign": (
        lambda b, o: ["campaign", str(b.sweep), "--out", o, "--workers", "1"],
        lambda b: b.inputs,
    ),
    "build-fmus": (
        lambda b, o: ["build-fmus", "--manifest", str(b.manifest), "--out", o],
        lambda b: b.data / "modelica",
    ),
}

# case -> (the --out given, the reason in the message)
HOSTILE_FOLDERS: dict[str, tuple[Callable[[Sandbox], str], str]] = {
    "current folder": (lambda b: ".", "is the current folder"),
    "its parent": (lambda b: "..", "contains the current folder"),
    "root": (lambda b: "/", "is the root folder"),
    "home": (lambda b: "~", "is the home folder"),
    "folder of an input": (lambda b: "INPUTS", "an input of this command"),
    "regular file": (lambda b: str(b.plain), "is a file, not a folder"),
    "parent is a file": (lambda b: str(b.plain / "out"), "plain.txt is a file, not a folder"),
    "invalid path": (lambda b: "bad\0name", "invalid path"),
}


def tree(root: Path) -> dict[str, tuple[int, int]]:
    """Every file (size, mtime) and folder under root; not the caches libraries keep in HOME."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            key = str(p.relative_to(root))
            if key.startswith("home/."):
                continue
            st = p.lstat()
            out[key] = (0, 0) if p.is_dir() else (st.st_size, st.st_mtime_ns)
    return out


def refused(box: Sandbox, argv: list[str], capsys: pytest.CaptureFixture, reason: str) -> str:
    """Run argv, expect exit 2 with one line naming the reason and no change anywhere."""
    before = tree(box.root)
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = [ln for ln in captured.err.splitlines() if ln.strip()]
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"vco-cosim {argv[0]}: error: "), lines[0]
    assert reason in lines[0], lines[0]
    assert "Traceback" not in captured.err
    assert tree(box.root) == before
    return lines[0]


@pytest.mark.parametrize("case", list(HOSTILE_FOLDERS))
@pytest.mark.parametrize("command", list(FOLDER_COMMANDS))
@pytest.mark.parametrize("force", [None, "--force", "--overwrite"])
def test_protected_outputs_are_refused_by_every_folder_command(
    box: Sandbox, capsys, command: str, case: str, force: str | None
) -> None:
    argv_of, holder = FOLDER_COMMANDS[command]
    out_of, reason = HOSTILE_FOLDERS[case]
    out = str(holder(box)) if out_of(box) == "INPUTS" else out_of(box)
    argv = argv_of(box, out) + ([force] if force else [])
    refused(box, argv, capsys, reason)


@pytest.mark.parametrize("command", list(FOLDER_COMMANDS))
def test_a_foreign_folder_needs_overwrite(box: Sandbox, capsys, command: str) -> None:
    argv_of, _ = FOLDER_COMMANDS[command]
    line = refused(box, argv_of(box, str(box.victim)), capsys, "not written by vco-cosim")
    assert "--overwrite" in line and "'thesis.tex'" in line
    line = refused(box, argv_of(box, str(box.other)), capsys, "is an output of vco-cosim")
    assert "no-such-command" in line


@pytest.mark.parametrize(
    "command", ["run", "frf", "report", "reproduce", "robustness", "campaign", "demo"]
)
def test_new_empty_and_own_folders_are_written_and_marked(box: Sandbox, command: str) -> None:
    argv_of, _ = FOLDER_COMMANDS[command]
    (box.work / "empty").mkdir()
    for out in ("new/out", "empty", "new/out"):  # the last: a previous output of the command
        assert main(argv_of(box, out)) in (0, 1), (command, out)
        folder = box.work / out
        marker = json.loads((folder / MARKER_NAME).read_text())
        assert marker["command"] == command and marker["tool"] == "vco-cosim"
    leftovers = [p.name for p in box.work.rglob(".*") if p.name != MARKER_NAME]
    assert leftovers == []


def test_overwrite_replaces_a_foreign_folder_whole(box: Sandbox) -> None:
    argv = FOLDER_COMMANDS["run"][0](box, str(box.victim))
    assert main([*argv, "--overwrite"]) == 0
    assert not (box.victim / "thesis.tex").exists() and (box.victim / "summary.json").is_file()
    assert sorted(p.name for p in box.root.iterdir() if p.name.startswith(".")) == []


def test_force_vco_alone_does_not_overwrite(box: Sandbox, capsys) -> None:
    argv = FOLDER_COMMANDS["run"][0](box, str(box.victim))
    refused(box, [*argv, "--force-vco"], capsys, "not written by vco-cosim run")


def test_overwrite_alone_does_not_force_the_vco(box: Sandbox, capsys) -> None:
    bad = box.inputs / "bad_vco.toml"
    bad.write_text(box.cfg.read_text() + "\n[vco]\nmv = 1.0\n")
    assert main(["run", str(bad), "--out", "o", "--overwrite", "--no-plots"]) == 2
    assert "VCO unsuitable" in capsys.readouterr().err
    assert not (box.work / "o").exists()


# --- checked before computing; disk full during the write --------------------------------------


def _must_not_compute(*args: object, **kwargs: object) -> None:
    raise AssertionError("computed before the output was checked")


def test_unwritable_location_fails_before_the_simulation(
    box: Sandbox, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    import vco_cosim.outputs as outputs

    def refuse(*args: object, **kwargs: object) -> str:
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr("vco_cosim.commands.run.record_run", _must_not_compute)
    monkeypatch.setattr("vco_cosim.commands.frf.frf_study", _must_not_compute)
    monkeypatch.setattr(outputs.tempfile, "mkdtemp", refuse)
    monkeypatch.setattr(outputs.tempfile, "mkstemp", refuse)
    for argv in (
        FOLDER_COMMANDS["run"][0](box, "out"),
        FOLDER_COMMANDS["frf"][0](box, "out"),
        ["design", str(box.cfg), "--out", "c.json"],
        ["vco-check", "--out", "v.png"],
    ):
        refused(box, argv, capsys, "(Permission denied)")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_parent_fails_before_the_simulation(
    box: Sandbox, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("vco_cosim.commands.run.record_run", _must_not_compute)
    ro = box.root / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        refused(box, FOLDER_COMMANDS["run"][0](box, str(ro / "out")), capsys, "cannot write in")
    finally:
        ro.chmod(0o700)


def test_full_disk_during_the_write_keeps_the_old_output(
    box: Sandbox, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    argv = FOLDER_COMMANDS["frf"][0](box, "out")
    assert main(argv) == 0
    old = (box.work / "out" / "frf.csv").read_text()
    real = pd.DataFrame.to_csv

    def full(self: pd.DataFrame, path: object = None, *args: object, **kwargs: object) -> object:
        if isinstance(path, str | Path):
            Path(path).write_text("half a tab")
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(self, path, *args, **kwargs)

    monkeypatch.setattr(pd.DataFrame, "to_csv", full)
    line = refused(box, argv, capsys, "no space left on the device")
    assert "nothing was replaced" in line
    assert (box.work / "out" / "frf.csv").read_text() == old


# --- file outputs ----------------------------------------------------------------------------

FILE_COMMANDS: dict[str, tuple[Callable[[Sandbox, str], list[str]], str]] = {
    "design": (lambda b, o: ["design", str(b.cfg), "--out", o], "controller.json"),
    "report md": (lambda b, o: ["report", str(b.controller), "--format", "md", "--out", o], "r.md"),
    "report html": (
        lambda b, o: ["report", str(b.controller), "--format", "html", "--out", o],
        "r.html",
    ),
    "report xlsx": (
        lambda b, o: ["report", str(b.controller), "--format", "xlsx", "--out", o],
        "r.xlsx",
    ),
    "vco-check": (lambda b, o: ["vco-check", "--out", o], "t.png"),
}


@pytest.mark.parametrize("command", list(FILE_COMMANDS))
def test_file_outputs_replace_only_their_own_files(box: Sandbox, capsys, command: str) -> None:
    argv_of, name = FILE_COMMANDS[command]
    assert main(argv_of(box, name)) == 0
    first = (box.work / name).stat().st_mtime_ns
    assert main(argv_of(box, name)) == 0  # ours: replaced
    assert (box.work / name).stat().st_mtime_ns >= first
    foreign = box.work / f"mine{Path(name).suffix}"
    foreign.write_text("my own file")
    capsys.readouterr()
    line = refused(box, argv_of(box, str(foreign)), capsys, "not written by vco-cosim")
    assert "--overwrite" in line
    assert main([*argv_of(box, str(foreign)), "--overwrite"]) == 0
    assert foreign.read_text(errors="replace") != "my own file"
    assert [p.name for p in box.work.iterdir() if p.name.startswith(".")] == []


@pytest.mark.parametrize("command", list(FILE_COMMANDS))
@pytest.mark.parametrize("force", [None, "--force"])
def test_file_outputs_refuse_folders_and_inputs(
    box: Sandbox, capsys, command: str, force: str | None
) -> None:
    argv_of, name = FILE_COMMANDS[command]
    extra = [force] if force else []
    line = refused(box, argv_of(box, str(box.victim)) + extra, capsys, "is a folder")
    assert f"e.g. {box.victim}/" in line
    refused(box, argv_of(box, ".") + extra, capsys, "is a folder")
    refused(box, argv_of(box, "newdir/") + extra, capsys, "is a folder")
    refused(box, argv_of(box, str(box.plain / name)) + extra, capsys, "is a file, not a folder")
    if command != "vco-check":
        source = box.cfg if command == "design" else box.controller
        refused(box, argv_of(box, str(source)) + extra, capsys, "is an input of this command")


def test_vco_check_writes_and_prints_exactly_the_name_given(box: Sandbox, capsys) -> None:
    assert main(["vco-check", "--out", "plots/t.png"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("written: plots/t.png")
    assert sorted(p.name for p in (box.work / "plots").iterdir()) == ["t.png"]
    refused(box, ["vco-check", "--out", "DIR"], capsys, "must end in .png")


def test_report_csv_into_a_result_folder_it_reads_is_refused(box: Sandbox, capsys) -> None:
    assert main(FOLDER_COMMANDS["frf"][0](box, "res")) == 0
    argv = ["report", str(box.controller), "--format", "csv", "--out", "res", "--results", "res"]
    refused(box, [*argv, "--force"], capsys, "an input of this command")


# --- tune: built aside, renamed at the end; interrupted -> partial folder ---------------------


def _previous_tune(box: Sandbox) -> Path:
    out = box.work / "T"
    out.mkdir()
    (out / "history.csv").write_text("trial,iteration,J\n0,0,1.0\n")
    (out / "summary.json").write_text("{}\n")
    write_marker(out, "tune")
    return out


def test_tune_with_zero_trials_leaves_the_previous_tune_untouched(box: Sandbox, capsys) -> None:
    out = _previous_tune(box)
    refused(box, ["tune", str(box.tune_cfg), "--out", str(out), "--trials", "0"], capsys, "trials")


def test_interrupted_tune_keeps_the_old_folder_and_names_the_partial_one(
    box: Sandbox, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = _previous_tune(box)
    before = tree(out)

    def interrupted(loss, settings, trials, workers, seed, trial_dir, **kw) -> None:  # noqa: ANN001
        pd.DataFrame({"trial": [0], "iteration": [0], "J": [2.0]}).to_csv(
            trial_dir / "trial_000.csv", index=False
        )
        raise KeyboardInterrupt

    monkeypatch.setattr("vco_cosim.commands.tune.build_loss", lambda *a, **k: (None, None))
    monkeypatch.setattr("vco_cosim.tuning.rco.tune", interrupted)
    assert main(["tune", str(box.tune_cfg), "--out", "T", "--trials", "2"]) == 130
    err = capsys.readouterr().err.strip()
    assert err.startswith("vco-cosim tune: interrupted; partial results in ") and "\n" not in err
    partial = Path(err.split("partial results in ", 1)[1].rstrip("/"))
    assert partial.parent == box.work and partial.name.startswith("T.partial-")
    assert pd.read_csv(partial / "history.csv")["J"].tolist() == [2.0]
    assert not (partial / ".trials").exists()
    assert tree(out) == before
    assert sorted(p.name for p in box.work.iterdir()) == ["T", partial.name]
