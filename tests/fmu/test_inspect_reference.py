"""`vco-cosim inspect` on every Modelica Association Reference FMU (FMI 2.0 and 3.0).

The FMUs are the BSD-2-Clause fixtures of ``tests/cosim/data/reference_fmus{2,3}`` (see
their LICENSE.txt and README.md). Each gives exit 0 and a table, or, for what cannot be a
structure at all (Clocks: Scheduled Execution only), exit 2 and one line; never a traceback.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vco_cosim.cli import main

DATA = Path(__file__).resolve().parents[1] / "cosim" / "data"
REFERENCE = sorted((DATA / "reference_fmus2").glob("*.fmu")) + sorted(
    (DATA / "reference_fmus3").glob("*.fmu")
)
UNUSABLE = {"Clocks"}


def _id(path: Path) -> str:
    return f"{path.parent.name[-1]}-{path.stem}"


def test_every_reference_fmu_is_here() -> None:
    assert len(REFERENCE) == 15


@pytest.mark.parametrize("fmu", REFERENCE, ids=_id)
def test_inspect_reference_fmu(fmu: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["inspect", str(fmu)])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    if fmu.stem in UNUSABLE and fmu.parent.name.endswith("3"):
        assert status == 2
        assert len(err.strip().splitlines()) == 1 and "Scheduled Execution" in err
        return
    assert status == 0, err
    assert out.startswith("FMU ") and "vr=" in out
    assert main(["inspect", "--json", str(fmu)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["variables"] and info["fmi_version"] in ("2.0", "3.0")


def test_inspect_json_keeps_numbers_and_array_shapes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", "--json", str(DATA / "reference_fmus3" / "StateSpace.fmu")]) == 0
    info = json.loads(capsys.readouterr().out)
    by_name = {v["name"]: v for v in info["variables"]}
    assert by_name["A"]["dimensions"] == [3, 3]
    assert by_name["A"]["start_value"] == [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    assert by_name["u"]["start_value"] == [1.0, 2.0, 3.0]
    assert by_name["m"]["start_value"] == 3 and by_name["m"]["type"] == "UInt64"
    assert info["number_of_states"] == 3
    assert float(info["fixed_internal_step"]) == 1.0


def test_inspect_text_shows_dimensions(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", str(DATA / "reference_fmus3" / "StateSpace.fmu")]) == 0
    out = capsys.readouterr().out
    assert "A[3, 3]" in out and "u[3]" in out and "UInt64" in out
