"""`vco-cosim report` of an smc / adaptive-lqr controller.json (a law stored as C-kernel
parameters, no state-space)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vco_cosim.cli import main
from vco_cosim.report.controller_report import build_controller_report

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _designed(tmp_path: Path, kind: str) -> Path:
    head = (EXAMPLES / "rco_lqr.toml").read_text().split("[controller]")[0]
    cfg = tmp_path / f"{kind}.toml"
    cfg.write_text(f'{head}[controller]\nkind = "{kind}"\n')
    out = tmp_path / f"{kind}.json"
    assert main(["design", str(cfg), "--out", str(out)]) == 0
    return out


def _tables(report) -> dict[str, object]:
    return {t.name: t.frame for s in report.sections for t in s.tables}


@pytest.mark.parametrize("kind", ["smc", "adaptive-lqr"])
def test_report_shows_every_kernel_word_exactly(tmp_path: Path, kind: str) -> None:
    path = _designed(tmp_path, kind)
    words = json.loads(path.read_text())["kernel"]["params"]
    report = build_controller_report(path)
    names = [s.name for s in report.sections]
    assert "kernel" in names and "state_space" not in names
    frame = _tables(report)["kernel"]
    assert list(frame["value"]) == words  # full precision, every word in order
    assert "sampled_design_loop" not in _tables(report)  # no linear loop for a nonlinear law


def test_smc_report_lists_its_surface_and_law(tmp_path: Path) -> None:
    path = _designed(tmp_path, "smc")
    doc = json.loads(path.read_text())
    tables = _tables(build_controller_report(path))
    assert list(tables["S"].iloc[0, 1:]) == doc["S"][0]
    law = dict(zip(tables["law"]["entry"], tables["law"]["value"], strict=True))
    assert law == doc["law"]
    assert "sliding_poles" in tables


def test_a_broken_kernel_is_named(tmp_path: Path, capsys) -> None:
    path = _designed(tmp_path, "smc")
    doc = json.loads(path.read_text())
    doc["kernel"]["params"] = doc["kernel"]["params"][:-1]
    path.write_text(json.dumps(doc))
    assert main(["report", str(path), "--out", str(tmp_path / "r.md")]) == 2
    err = capsys.readouterr().err
    assert f"{path}: key 'kernel'" in err and "words" in err
    assert not (tmp_path / "r.md").exists()
