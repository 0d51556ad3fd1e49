"""`vco-cosim build-fmus` of an installed package: never into the package, --check works."""

from __future__ import annotations

from vco_cosim.cli import main
from vco_cosim.commands import build_fmus


def test_installed_package_without_out_is_refused_in_one_line(monkeypatch, capsys) -> None:
    monkeypatch.setattr(build_fmus, "is_installed_copy", lambda: True)
    assert main(["build-fmus", "--only", "sdof"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out DIR" in err[0] and "installed package" in err[0]


def test_check_still_runs_without_out_when_installed(monkeypatch, capsys) -> None:
    monkeypatch.setattr(build_fmus, "is_installed_copy", lambda: True)
    assert main(["build-fmus", "--check", "--only", "sdof"]) == 0
    assert "up to date" in capsys.readouterr().out
