"""`vco-cosim report`: sections, full precision in every format, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import openpyxl
import pandas as pd
import pytest

from vco_cosim.cli import main
from vco_cosim.control import design_controller, save_controller
from vco_cosim.errors import ConfigError
from vco_cosim.report.controller_report import (
    build_controller_report,
    controllability,
    sampled_design_loop_poles,
)
from vco_cosim.report.tables import write_report
from vco_cosim.vco import ActuatorParams, VCOParams, design_plant

TS = 5e-5


@pytest.fixture(scope="module")
def controller_json(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ctrl") / "controller.json"
    save_controller(design_controller("lqr", {}, TS), path)
    return path


def _nonzero_entries(doc: dict) -> list[float]:
    return [x for key in "ABCD" for row in doc[key] for x in row if x != 0.0]


def test_xlsx_holds_every_nonzero_entry_at_full_precision(
    controller_json: Path, tmp_path: Path
) -> None:
    out = tmp_path / "report.xlsx"
    assert main(["report", str(controller_json), "--format", "xlsx", "--out", str(out)]) == 0
    doc = json.loads(controller_json.read_text())
    wb = openpyxl.load_workbook(out)
    ws = wb["state_space"]
    cells = [c.value for row in ws.iter_rows() for c in row]
    numbers = [v for v in cells if isinstance(v, float)]
    wanted = _nonzero_entries(doc)
    assert len(wanted) == 25
    missing = [x for x in wanted if x not in numbers]  # == comparison, no tolerance
    assert missing == []
    assert not any(
        isinstance(v, str) and v.strip().lstrip("-").replace(".", "").isdigit() for v in cells
    )
    assert {
        "design_inputs",
        "design_checks",
        "continuous_design",
        "state_space",
        "gains",
        "poles",
    } <= set(wb.sheetnames)


def test_gains_and_inputs_from_design(controller_json: Path) -> None:
    doc = json.loads(controller_json.read_text())
    report = build_controller_report(controller_json)
    k = report.section("gains").tables[0]
    assert k.name == "K"
    assert k.frame["value"].tolist() == doc["design"]["K"]
    models = report.section("design_inputs").tables[0].frame
    assert models.loc[models.parameter == "k0", "value"].item() == 3518.0
    assert models.loc[models.parameter == "mv", "value"].item() == 1e-5
    settings = report.section("design_inputs").tables[1].frame
    assert settings.loc[settings.parameter == "Q[2]", "value"].item() == 1.5
    notes = " ".join(report.section("continuous_design").notes)
    assert "not recorded" in notes


def test_smc_like_design_shows_surface_and_law_parameters(tmp_path: Path) -> None:
    doc = design_controller("lqr", {}, TS).to_dict()
    doc["kind"] = "smc"
    doc["design"] = {
        "S": [1.0, 2.0, 3.0, 4.0],
        "k''": 2.5,
        "alpha": 0.5,
        "delta": 0.01,
        "Q": [1.0, 1.0, 1.0, 1.0],
    }
    path = tmp_path / "smc.json"
    path.write_text(json.dumps(doc))
    report = build_controller_report(path)
    gains = {t.name: t.frame for t in report.section("gains").tables}
    assert set(gains) == {"S", "k__", "alpha", "delta"}
    assert gains["S"]["value"].tolist() == [1.0, 2.0, 3.0, 4.0]
    settings = report.section("design_inputs").tables[1].frame
    assert settings["parameter"].tolist() == ["Q[0]", "Q[1]", "Q[2]", "Q[3]"]
    assert any("not recorded" in n for n in report.section("design_inputs").notes)


def test_checks_section_fails_a_bad_vco(tmp_path: Path) -> None:
    """A stiff, heavy VCO violates (2.18)/(2.20): the report says so (no design refusal)."""
    doc = design_controller("lqr", {}, TS).to_dict()
    doc["design"]["vco"] = {"mv": 1.0, "kv": 1e3, "cv": 0.0}
    path = tmp_path / "c.json"
    path.write_text(json.dumps(doc))
    table = build_controller_report(path).section("design_checks").tables[0].frame
    passed = dict(zip(table["condition"], table["passed"], strict=True))
    assert passed["2.20"] is False
    notes = build_controller_report(path).section("design_checks").notes
    assert notes == ["a check FAILS"]


def test_controllability_scaled_and_detects_loss() -> None:
    p = design_plant()
    modal, fig = controllability(p.A, p.B2)
    assert fig["rank"] == 4
    assert fig["condition_scaled"] < 1e10  # raw Krylov matrix: ~1e21
    assert modal["pbh_modal_measure"].min() > 1e-3
    b = np.array([[1.0], [0.0], [0.0], [0.0]])
    a = np.diag([-1.0, -2.0, -3.0, -4.0])
    _, fig2 = controllability(a, b)
    assert fig2["rank"] == 1


def test_sampled_design_loop_matches_an_independent_closure(controller_json: Path) -> None:
    """The recomputed poles equal an explicit build of the delayed-feedthrough loop."""
    from scipy.linalg import expm

    doc = json.loads(controller_json.read_text())
    ad, bd, cd, dd = (np.array(doc[k]) for k in "ABCD")
    act, vco = ActuatorParams(), VCOParams()
    p = design_plant(act, vco)
    n = 4
    big = np.zeros((n + 1, n + 1))
    big[:n, :n], big[:n, n:] = p.A, p.B2
    e = expm(big * TS)
    phi, gam = e[:n, :n], e[:n, n:]
    # state [x; u_{k-1}; xi]; y_k = Cy x_k + Du u_{k-1}; u_k = Cd xi + Dd y_k
    cy = np.hstack([p.Cy, [[p.Du]], np.zeros((1, 4))])
    ku = np.hstack([np.zeros((1, n + 1)), cd]) + dd @ cy
    a_cl = np.zeros((n + 5, n + 5))
    a_cl[:n, :n] = phi
    a_cl[:n] += gam @ ku
    a_cl[n] = ku
    a_cl[n + 1 :, n + 1 :] = ad
    a_cl[n + 1 :] += bd @ cy
    got = np.sort_complex(sampled_design_loop_poles(design_controller("lqr", {}, TS), act, vco))
    want = np.linalg.eigvals(a_cl)
    # the wanted model has no disturbance-delay state (a pole at 0 in the library's one)
    got = got[np.abs(got) > 1e-12]
    want = np.sort_complex(want[np.abs(want) > 1e-12])
    assert np.allclose(got, want, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("fmt", ["md", "html", "csv"])
def test_text_formats_are_readable_and_exact(
    controller_json: Path, tmp_path: Path, fmt: str
) -> None:
    out = tmp_path / f"report.{fmt}"
    write_report(build_controller_report(controller_json), fmt, out)
    doc = json.loads(controller_json.read_text())
    if fmt == "csv":
        a = pd.read_csv(out / "state_space__A.csv").drop(columns="row").to_numpy()
        assert (a == np.array(doc["A"])).all()
        assert (out / "README.md").is_file()
        return
    text = out.read_text()
    for x in _nonzero_entries(doc):
        assert repr(x) in text
    assert "Design checks" in text and "Closed-loop poles" in text


def test_results_folder_peak_tables(controller_json: Path, tmp_path: Path) -> None:
    res = tmp_path / "frf_out"
    res.mkdir()
    pd.DataFrame(
        {"peak_hz": [146.2], "open_db": [10.0], "closed_db": [-21.3], "reduction_db": [-31.3]}
    ).to_csv(res / "peaks.csv", index=False)
    (res / "summary.json").write_text(json.dumps({"rms_acceleration": 0.5, "L": [1.0, 2.0]}))
    out = tmp_path / "r.xlsx"
    assert main(["report", str(controller_json), "--out", str(out), "--results", str(res)]) == 0
    ws = openpyxl.load_workbook(out)["results"]
    values = [c.value for row in ws.iter_rows() for c in row]
    assert -31.3 in values and 146.2 in values and 3.0 in values  # sum of L


@pytest.mark.parametrize(
    ("content", "needle"),
    [(None, "no such"), ("{not json", "not valid JSON"), ("[1, 2]", "JSON object")],
)
def test_bad_file_is_named(tmp_path: Path, content: str | None, needle: str) -> None:
    path = tmp_path / "bad.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(ConfigError, match=needle) as info:
        build_controller_report(path)
    assert "bad.json" in str(info.value)


@pytest.mark.parametrize("key", ["A", "B", "C", "D"])
def test_missing_matrix_names_file_and_key(tmp_path: Path, key: str, capsys) -> None:
    doc = design_controller("lqr", {}, TS).to_dict()
    del doc[key]
    path = tmp_path / "ctrl.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "r.md"
    assert main(["report", str(path), "--format", "md", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "ctrl.json" in err and f"'{key}'" in err
    assert not out.exists()


def test_bad_shape_is_reported(tmp_path: Path) -> None:
    doc = design_controller("lqr", {}, TS).to_dict()
    doc["B"] = [[1.0], [2.0]]
    path = tmp_path / "ctrl.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match=r"ctrl\.json.*B"):
        build_controller_report(path)
