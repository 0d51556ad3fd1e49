"""Output safety (vco_cosim.outputs): checks, markers, whole-or-nothing writes, signals."""

from __future__ import annotations

import errno
import json
import os
import signal
import threading
from pathlib import Path

import pytest

from vco_cosim import outputs
from vco_cosim.outputs import (
    MARKER_NAME,
    OutputError,
    deferred_signals,
    file_is_ours,
    folder_owner,
    output_file,
    output_folder,
    prepare_folder_in_place,
    text_marker,
    write_marker,
)


@pytest.fixture
def work(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A current folder of its own, with HOME beside it."""
    (tmp_path / "home").mkdir()
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    cwd = tmp_path / "work"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    return cwd


def tree(root: Path) -> dict[str, tuple[int, int]]:
    """Every path under root with its size and mtime: a snapshot to compare."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = p.lstat()
            out[str(p.relative_to(root))] = (st.st_size, st.st_mtime_ns)
    return out


def write_folder(out: str | Path, command: str = "run", **kw: object) -> None:
    with output_folder(out, command, **kw) as tmp:
        (tmp / "result.csv").write_text("1\n")


def test_new_folder_appears_whole_with_its_marker(work: Path) -> None:
    write_folder("a/b/out")
    out = work / "a" / "b" / "out"
    assert sorted(p.name for p in out.iterdir()) == [MARKER_NAME, "result.csv"]
    doc = json.loads((out / MARKER_NAME).read_text())
    assert doc["tool"] == "vco-cosim" and doc["command"] == "run" and doc["created"]
    assert folder_owner(out) == "run"
    assert sorted(p.name for p in work.iterdir()) == ["a"]


def test_previous_output_of_the_command_is_replaced_whole(work: Path) -> None:
    write_folder("out")
    (work / "out" / "old.csv").write_text("old")
    write_folder("out")
    assert sorted(p.name for p in (work / "out").iterdir()) == [MARKER_NAME, "result.csv"]
    assert sorted(p.name for p in work.iterdir()) == ["out"]


def test_empty_folder_is_accepted(work: Path) -> None:
    (work / "out").mkdir()
    write_folder("out")
    assert (work / "out" / "result.csv").is_file()


@pytest.mark.parametrize("overwrite", [False, True])
def test_foreign_folder_is_refused_unless_overwrite(work: Path, overwrite: bool) -> None:
    (work / "victim").mkdir()
    (work / "victim" / "thesis.tex").write_text("x")
    if not overwrite:
        before = tree(work)
        with pytest.raises(OutputError, match=r"not written by vco-cosim run.*'thesis.tex'"):
            write_folder("victim")
        assert tree(work) == before
        return
    write_folder("victim", overwrite=True)
    assert not (work / "victim" / "thesis.tex").exists()


def test_another_commands_output_is_refused(work: Path) -> None:
    write_folder("out", "frf")
    with pytest.raises(OutputError, match="is an output of vco-cosim frf, not of run"):
        write_folder("out", "run")
    write_folder("out", "run", overwrite=True)
    assert folder_owner(work / "out") == "run"


@pytest.mark.parametrize(
    ("out", "reason"),
    [
        (".", "is the current folder"),
        ("..", "contains the current folder"),
        ("/", "is the root folder"),
        ("~", "is the home folder"),
        ("../home", "is the home folder"),
        ("inputs", "holds .*cfg.toml, an input of this command"),
        ("inputs/cfg.toml", "is .*cfg.toml, an input of this command"),
        ("plain.txt", "is a file, not a folder"),
        ("plain.txt/sub", "plain.txt is a file, not a folder"),
    ],
)
@pytest.mark.parametrize("overwrite", [False, True])
def test_protected_targets_are_refused_even_with_overwrite(
    work: Path, out: str, reason: str, overwrite: bool
) -> None:
    (work / "inputs").mkdir()
    cfg = work / "inputs" / "cfg.toml"
    cfg.write_text("[simulation]\n")
    (work / "plain.txt").write_text("keep")
    before = tree(work.parent)
    with pytest.raises(OutputError, match=reason) as info:
        write_folder(out, inputs=[cfg], overwrite=overwrite)
    assert "\n" not in str(info.value)
    assert tree(work.parent) == before


def test_error_or_interrupt_leaves_the_old_folder_and_no_temporary(work: Path) -> None:
    write_folder("out")
    before = tree(work)
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with pytest.raises(type(exc)), output_folder("out", "run") as tmp:
            (tmp / "half.csv").write_text("half")
            raise exc
        assert tree(work) == before
    with pytest.raises(ValueError), output_folder("new/deeper/out", "run"):
        raise ValueError
    assert sorted(p.name for p in work.iterdir()) == ["out"]  # created parents removed too


def test_full_device_while_writing_is_one_line_and_keeps_the_old_output(work: Path) -> None:
    write_folder("out")
    before = tree(work)
    with (
        pytest.raises(OutputError, match="no space left on the device") as info,
        output_folder("out", "run") as tmp,
    ):
        (tmp / "big.csv").write_text("partial")
        raise OSError(errno.ENOSPC, "No space left on device")
    assert "\n" not in str(info.value) and "nothing was replaced" in str(info.value)
    assert tree(work) == before


def test_unwritable_location_is_refused_before_the_body_runs(
    work: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse(*args: object, **kwargs: object) -> str:
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(outputs.tempfile, "mkdtemp", refuse)
    ran = []
    with (
        pytest.raises(OutputError, match=r"cannot write in .*work \(Permission denied\)"),
        output_folder("out", "run"),
    ):
        ran.append(1)
    assert ran == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder_is_refused_before_the_body_runs(work: Path) -> None:
    ro = work / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="cannot write in"), output_folder("ro/out", "run"):
            pytest.fail("the body must not run")
    finally:
        ro.chmod(0o700)


def test_reuse_previous_copies_the_old_files_into_the_new_output(work: Path) -> None:
    with output_folder("out", "reproduce") as tmp:
        (tmp / "cache.json").write_text("{}")
    with output_folder("out", "reproduce", reuse_previous=True) as tmp:
        assert (tmp / "cache.json").read_text() == "{}"
        (tmp / "table.csv").write_text("1")
    assert {p.name for p in (work / "out").iterdir()} == {MARKER_NAME, "cache.json", "table.csv"}


def test_keep_partial_moves_an_interrupted_temporary_to_a_visible_name(work: Path) -> None:
    write_folder("T", "tune")
    before = tree(work / "T")
    with (
        pytest.raises(KeyboardInterrupt, match=r"partial results in .*T\.partial-") as info,
        output_folder("T", "tune", keep_partial=lambda tmp: True) as tmp,
    ):
        (tmp / "history.csv").write_text("k\n0\n")
        raise KeyboardInterrupt
    assert tree(work / "T") == before
    partial = Path(str(info.value).split("partial results in ", 1)[1].rstrip("/"))
    assert partial.parent == work and partial.name.startswith("T.partial-")
    assert (partial / "history.csv").read_text() == "k\n0\n"
    assert folder_owner(partial) == "tune"
    assert sorted(p.name for p in work.iterdir()) == ["T", partial.name]


def test_keep_partial_declining_removes_the_temporary(work: Path) -> None:
    with pytest.raises(KeyboardInterrupt), output_folder("T", "tune", keep_partial=lambda t: False):
        raise KeyboardInterrupt
    assert list(work.iterdir()) == []


# --- files -------------------------------------------------------------------------------


def write_file(out: str | Path, text: str = "x", **kw: object) -> None:
    with output_file(out, example="controller.json", **kw) as tmp:
        tmp.write_text(text_marker("design") + "\n" + text)


def test_file_output_replaces_only_files_vco_cosim_wrote(work: Path) -> None:
    write_file("sub/r.md", "one")
    assert file_is_ours(work / "sub" / "r.md")
    write_file("sub/r.md", "two")
    assert (work / "sub" / "r.md").read_text().endswith("two")
    (work / "notes.md").write_text("mine")
    with pytest.raises(OutputError, match="exists and was not written by vco-cosim; choose"):
        write_file("notes.md")
    assert (work / "notes.md").read_text() == "mine"
    write_file("notes.md", "forced", overwrite=True)
    assert (work / "notes.md").read_text().endswith("forced")
    assert sorted(p.name for p in work.iterdir()) == ["notes.md", "sub"]


@pytest.mark.parametrize(
    ("out", "reason"),
    [
        ("folder", r"is a folder; give a file name, e.g. folder/controller.json"),
        ("new/", r"is a folder; give a file name, e.g. new/controller.json"),
        (".", r"is a folder"),
        ("~", r"is a folder"),
        ("cfg.toml", r"is an input of this command"),
        ("link.toml", r"is an input of this command"),
        ("plain.txt/c.json", r"plain.txt is a file, not a folder"),
    ],
)
def test_bad_file_targets_are_refused_even_with_overwrite(
    work: Path, out: str, reason: str
) -> None:
    (work / "folder").mkdir()
    (work / "cfg.toml").write_text("[simulation]\n")
    (work / "link.toml").symlink_to(work / "cfg.toml")
    (work / "plain.txt").write_text("keep")
    before = tree(work.parent)
    with pytest.raises(OutputError, match=reason):
        write_file(out, inputs=[work / "cfg.toml"], overwrite=True)
    assert tree(work.parent) == before


def test_file_suffix_is_enforced_when_asked(work: Path) -> None:
    with (
        pytest.raises(OutputError, match=r"must end in \.png \(e\.g\. plot\.png\)"),
        output_file("plot", suffixes=(".png",)),
    ):
        pytest.fail("the body must not run")
    assert list(work.iterdir()) == []


def test_file_error_leaves_the_old_file_and_no_temporary(work: Path) -> None:
    write_file("c.json", "old")
    with pytest.raises(OutputError, match="no space left"), output_file("c.json") as tmp:
        tmp.write_text("half")
        raise OSError(errno.EDQUOT, "Disk quota exceeded")
    assert (work / "c.json").read_text().endswith("old")
    assert [p.name for p in work.iterdir()] == ["c.json"]


def test_markers_are_recognised_in_every_format(work: Path) -> None:
    from matplotlib.figure import Figure
    from openpyxl import Workbook

    fig = Figure(figsize=(1, 1))
    fig.savefig(work / "ours.png", format="png", metadata=outputs.png_metadata("vco-check"))
    fig.savefig(work / "theirs.png", format="png")
    wb = Workbook()
    wb.properties.keywords = outputs.xlsx_keywords("report")
    wb.save(work / "ours.xlsx")
    Workbook().save(work / "theirs.xlsx")
    doc = {"kind": "lqr", "design": {"written_by": outputs.json_marker("design")}}
    (work / "ours.json").write_text(json.dumps(doc))
    (work / "theirs.json").write_text(json.dumps({"kind": "lqr", "design": {}}))
    (work / "ours.html").write_text(f"<!DOCTYPE html>\n{text_marker('report')}\n<html>")
    (work / "theirs.html").write_text("<!DOCTYPE html>\n<html>")
    (work / "empty").write_bytes(b"")
    for suffix in ("png", "xlsx", "json", "html"):
        assert file_is_ours(work / f"ours.{suffix}"), suffix
        assert not file_is_ours(work / f"theirs.{suffix}"), suffix
    assert not file_is_ours(work / "empty")
    assert not file_is_ours(work / "missing")


# --- folders updated in place ------------------------------------------------------------------


def test_in_place_folder_accepts_its_own_and_refuses_others(work: Path) -> None:
    assert prepare_folder_in_place("camp", "campaign") == work / "camp"
    assert not (work / "camp").exists()  # nothing created
    (work / "camp").mkdir()
    (work / "camp" / "campaign.json").write_text("{}")  # not a campaign's manifest
    with pytest.raises(OutputError, match="not written by vco-cosim campaign"):
        prepare_folder_in_place("camp", "campaign")
    doc = {"sweep_file": "s.toml", "base_hash": "0"}  # a campaign from before markers
    (work / "camp" / "campaign.json").write_text(json.dumps(doc))
    assert prepare_folder_in_place("camp", "campaign") == work / "camp"
    write_marker(work / "camp", "campaign")
    with pytest.raises(OutputError, match="is an output of vco-cosim campaign, not of build-fmus"):
        prepare_folder_in_place("camp", "build-fmus")
    with pytest.raises(OutputError, match="is the current folder"):
        prepare_folder_in_place(".", "campaign", overwrite=True)


# --- signals -------------------------------------------------------------------------------


def test_signals_are_held_until_the_block_ends() -> None:
    done = []
    with pytest.raises(KeyboardInterrupt), deferred_signals():
        signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)
        done.append("after the signal")
    assert done == ["after the signal"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def _sigint_is_ignored() -> bool:
    return signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def test_workers_started_in_the_block_leave_ctrl_c_to_the_parent() -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from vco_cosim.outputs import children_ignore_ctrl_c

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(1, mp_context=ctx) as pool:
        with children_ignore_ctrl_c():
            future = pool.submit(_sigint_is_ignored)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        assert future.result(timeout=120) is True


def test_system_folders_repositories_and_the_installation_are_refused(work: Path) -> None:
    """Checked with the pure check (nothing could be written even if it failed)."""
    import sys

    import vco_cosim
    from vco_cosim.outputs import refuse_protected

    (work / "repo" / ".git").mkdir(parents=True)
    cases = {
        Path("/no-such-top-level-folder"): "top-level folder",
        Path("/proc"): "top-level folder or a mount point",
        work / "repo": "is a git repository",
        Path(vco_cosim.__file__).parent / "no-such-output": "vco-cosim installation",
        Path(sys.prefix).resolve() / "no-such-output": "Python environment in use",
    }
    for target, reason in cases.items():
        with pytest.raises(OutputError, match=reason):
            refuse_protected(target, f"--out {target}", [])
    refuse_protected(work / "repo" / "results", "--out repo/results", [])  # inside: fine
