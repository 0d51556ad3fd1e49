"""`vco-cosim regress` on the shipped suite, and proof that it fails on real changes."""

from __future__ import annotations

from pathlib import Path

import pytest
from regress_helpers import edit

from vco_cosim.cli import main
from vco_cosim.control import design
from vco_cosim.paths import repo_root
from vco_cosim.regress import check_suite, load_suite

SDOF = 'config = { structure = { preset = "sdof" } }'


def run_cli(*args: str) -> int:
    return main(["regress", *args])


def test_shipped_suite_passes_quickly(tmp_path, library, capsys):
    assert run_cli("--report", str(tmp_path / "rep")) == 0  # (no wall-time bound: load)
    out = capsys.readouterr().out
    assert "FAIL" not in out and "-> passed" in out
    assert (tmp_path / "rep" / "report.md").is_file()
    assert (tmp_path / "rep" / "report.html").is_file()


def test_shipped_suite_covers_every_library_fmu_and_kind(library):
    import json

    suite = load_suite(repo_root() / "regress" / "suite.toml")
    used = set()
    for case in suite.cases:
        for section in ("structure", "rig", "actuator"):
            preset = case.doc.get(section, {}).get("preset")
            if preset:
                used.add(preset)
    manifest = json.loads((library / "manifest.json").read_text())
    presets = manifest["presets"]
    fmus_used = {presets[p]["fmu"] if p in presets else p for p in used}
    assert {f["name"] for f in manifest["fmus"]} <= fmus_used
    kinds_ref = repo_root() / "regress" / "references" / "kinds"
    recorded = {p.stem for p in kinds_ref.glob("*.csv")}
    assert {"none", "lqr"} <= recorded <= set(design.available_kinds())


def test_stiffness_change_of_5_percent_fails_with_a_readable_report(suite_copy, tmp_path, capsys):
    edit(
        suite_copy,
        SDOF,
        'config = { structure = { preset = "sdof", parameters = { k = 1.05e6 } } }',
    )
    report = tmp_path / "rep"
    assert run_cli("--suite", str(suite_copy), "--report", str(report)) == 1
    out = capsys.readouterr().out
    failing = [line for line in out.splitlines() if line.endswith("FAIL")]
    assert failing and all(line.startswith("sdof ") for line in failing)
    assert "-> FAILED" in out
    assert any(
        line.startswith("sdof ") and "displacement" in line and line.endswith("FAIL")
        for line in out.splitlines()
    )
    md = (report / "report.md").read_text()
    assert "## sdof: FAIL" in md
    assert "structure.parameters.k: <unset> -> 1050000.0" in md
    html = (report / "report.html").read_text()
    for signal in ("acceleration", "displacement"):
        png = report / "plots" / f"sdof__{signal}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"plots/sdof__{signal}.png" in md and f"plots/sdof__{signal}.png" in html


def test_controller_weight_change_fails(suite_copy, tmp_path, capsys):
    edit(
        suite_copy,
        SDOF,
        'config = { structure = { preset = "sdof" }, '
        'controller = { kind = "lqr", Q = [1.0, 1.0, 3.0, 1.0] } }',
    )
    report = tmp_path / "rep"
    assert run_cli("--suite", str(suite_copy), "--case", "sdof", "--report", str(report)) == 1
    out = capsys.readouterr().out
    assert any(
        line.startswith("sdof ") and " control " in line and line.endswith("FAIL")
        for line in out.splitlines()
    )
    md = (report / "report.md").read_text()
    assert "controller.Q: <unset> -> [1.0, 1.0, 3.0, 1.0]" in md
    assert (report / "plots" / "sdof__control.png").is_file()


def test_change_far_below_the_tube_passes(suite_copy, tmp_path):
    edit(
        suite_copy,
        SDOF,
        'config = { structure = { preset = "sdof", parameters = { k = 1.0000001e6 } } }',
    )
    assert (
        run_cli("--suite", str(suite_copy), "--case", "sdof", "--report", str(tmp_path / "r")) == 0
    )


def test_suite_naming_an_unknown_kind_fails_clearly(suite_copy, tmp_path, capsys):
    edit(suite_copy, 'controller_kinds = "all"', 'controller_kinds = ["lqr", "h9"]')
    assert run_cli("--suite", str(suite_copy), "--report", str(tmp_path / "r")) == 2
    err = capsys.readouterr().err
    assert "case 'kinds'" in err and "controller kind 'h9' does not exist" in err


def test_recorded_kind_that_no_longer_exists_fails(suite_copy, tmp_path, capsys):
    """Only the ghost's run is selected (a run-name glob): the exit status is its alone (the
    other kinds are simulated by test_shipped_suite_passes_quickly)."""
    kinds = suite_copy.parent / "references" / "kinds"
    (kinds / "ghost.csv").write_bytes((kinds / "lqr.csv").read_bytes())
    assert (
        run_cli(
            "--suite", str(suite_copy), "--case", "kinds/ghost", "--report", str(tmp_path / "r")
        )
        == 1
    )
    out = capsys.readouterr().out
    assert "kinds/ghost" in out and "controller kind 'ghost'" in out and "does not exist" in out


def test_new_kind_is_a_notice_strict_fails_update_records_it(
    suite_copy, tmp_path, capsys, monkeypatch
):
    """The kinds case narrowed to lqr and the new lqr-copy by a run-name glob: the notice,
    --strict and --update act on the new kind alone, so the other kinds need not be rerun
    four times (test_shipped_suite_passes_quickly runs them)."""
    monkeypatch.setitem(design._REGISTRY, "lqr-copy", design._REGISTRY["lqr"])
    runs = ["--suite", str(suite_copy), "--case", "kinds/lqr*"]
    args = [*runs, "--report", str(tmp_path / "r")]
    assert run_cli(*args) == 0
    out = capsys.readouterr().out
    assert "kinds/lqr-copy" in out and "kinds/lqr " in out
    assert run_cli(*args, "--strict") == 1
    assert run_cli(*runs, "--update") == 0
    new = suite_copy.parent / "references" / "kinds" / "lqr-copy.csv"
    assert new.is_file()
    assert run_cli(*args, "--strict") == 0


def test_missing_reference_fails(suite_copy, tmp_path, capsys):
    (suite_copy.parent / "references" / "plate2.csv").unlink()
    assert (
        run_cli("--suite", str(suite_copy), "--case", "plate2", "--report", str(tmp_path / "r"))
        == 1
    )
    assert "no reference" in capsys.readouterr().out


def user_suite(folder: Path, library: Path, extra: str = "") -> Path:
    """A user's own suite: their FMU (a copy of sdof.fmu), their controller, a file config."""
    (folder / "my_frame.fmu").write_bytes((library / "sdof.fmu").read_bytes())
    (folder / "rig.toml").write_text(
        "[simulation]\nstep = 5e-5\nduration = 0.05\n"
        '[structure]\nfmu = "my_frame.fmu"\n[structure.parameters]\nm = 1.5\n'
        '[disturbance]\nkind = "sine"\nfrequency = 120.0\n'
        '[controller]\nkind = "lqr"\nQ = [1.0, 1.0, 2.0, 1.0]\nR = 2e-4\n'
    )
    suite = folder / "suite.toml"
    suite.write_text(
        '[defaults]\nsignals = ["acceleration", "control"]\n\n'
        '[[case]]\nname = "mine"\nconfig = "rig.toml"\nreference = "refs/mine.csv"\n'
        "rel_tol = 2e-3\n" + extra
    )
    return suite


def test_user_suite_update_then_check(tmp_path, library, capsys):
    suite = user_suite(tmp_path, library)
    assert run_cli("--suite", str(suite), "--update") == 0
    ref = tmp_path / "refs" / "mine.csv"
    before = ref.read_text()
    assert "1 of 1 references written" in capsys.readouterr().out
    assert run_cli("--suite", str(suite), "--update") == 0  # same results: file untouched
    assert "0 of 1 references written" in capsys.readouterr().out
    assert ref.read_text() == before
    assert run_cli("--suite", str(suite), "--report", str(tmp_path / "r")) == 0
    (tmp_path / "rig.toml").write_text(
        (tmp_path / "rig.toml").read_text().replace("m = 1.5", "m = 1.6")
    )
    assert run_cli("--suite", str(suite), "--report", str(tmp_path / "r")) == 1
    md = (tmp_path / "r" / "report.md").read_text()
    assert "structure.parameters.m: 1.5 -> 1.6" in md


def test_update_writes_nothing_when_a_case_fails(tmp_path, library, capsys):
    extra = (
        '\n[[case]]\nname = "broken"\nconfig = { structure = { preset = "rco" }, '
        'controller = { kind = "lqr", R = -1.0 } }\n'
    )
    suite = user_suite(tmp_path, library, extra)
    assert run_cli("--suite", str(suite), "--update") == 2
    err = capsys.readouterr().err
    assert "no reference written" in err and "case 'broken'" in err and "'R'" in err
    assert not (tmp_path / "refs").exists()


def test_check_reports_a_case_that_errors(tmp_path, library):
    suite = user_suite(tmp_path, library)
    assert run_cli("--suite", str(suite), "--update") == 0
    cfg = tmp_path / "rig.toml"
    cfg.write_text(cfg.read_text().replace("R = 2e-4", "R = -2e-4"))
    outcome = check_suite(load_suite(suite))
    (case,) = outcome.cases
    assert case.status == "ERROR" and "DesignError" in case.messages[0]
    assert "controller.R: 0.0002 -> -0.0002" in case.changes


@pytest.mark.parametrize(
    "body, message",
    [
        ('[[case]]\nname = "a"\nconfig = {}\nsignals = ["jerk"]\n', "unknown signal 'jerk'"),
        ('[[case]]\nname = "a"\nconfig = {}\nspeed = 1\n', "case 'a' speed: unknown key"),
        ('[[case]]\nname = "a"\n', "case 'a' config: missing"),
        ('[[case]]\nname = "a"\nconfig = "nope.toml"\n', "no such file"),
        ('[[case]]\nname = "a b"\nconfig = {}\n', "name: must be a name"),
        (
            '[[case]]\nname = "a"\nconfig = {}\n[[case]]\nname = "a"\nconfig = {}\n',
            "duplicate case name",
        ),
        ('[[case]]\nname = "a"\nconfig = {}\nrel_tol = -1\n', "rel_tol: must be a number >= 0"),
        ('[[case]]\nname = "a"\nconfig = {}\ndecimate = 0\n', "decimate: must be an integer"),
        (
            "[defaults]\ncolour = 1\n[[case]]\nname = 'a'\nconfig = {}\n",
            "[defaults] colour: unknown key",
        ),
        ('[[case]]\nname = "a"\nconfig = {}\nexclude_kinds = ["lqr"]\n', "need controller_kinds"),
    ],
)
def test_bad_suite_files_name_file_case_and_key(tmp_path, capsys, body, message):
    suite = tmp_path / "s.toml"
    suite.write_text(body)
    assert run_cli("--suite", str(suite)) == 2
    err = capsys.readouterr().err
    assert "s.toml" in err and message in err


def test_corrupt_reference_fails_that_case_only(suite_copy, tmp_path, capsys):
    (suite_copy.parent / "references" / "plate3.csv").write_text("time,a\n0,1\n")
    args = ["--suite", str(suite_copy), "--case", "plate*", "--report", str(tmp_path / "r")]
    assert run_cli(*args) == 1
    out = capsys.readouterr().out
    assert "not a vco-cosim regression reference" in out
    rows = [line for line in out.splitlines() if line.startswith("plate")]
    failing = [line for line in rows if " FAIL" in line]
    assert len(rows) > 4 and failing and all(line.startswith("plate3") for line in failing)
