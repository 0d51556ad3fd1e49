"""`vco-cosim inspect`: a readable description of good FMUs, one clear error for bad ones."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest

from vco_cosim.cli import main
from vco_cosim.errors import FmuError
from vco_cosim.fmu.inspect import describe, open_fmu_description

MD_TEMPLATE = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="{version}" modelName="M" guid="{{0}}" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="M"/>
  <ModelVariables/>
  <ModelStructure/>
</fmiModelDescription>
"""


def _zip(path: Path, files: dict[str, str]) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        for name, text in files.items():
            z.writestr(name, text)
    return path


@pytest.fixture
def bad_fmus(tmp_path: Path) -> dict[str, Path]:
    text = tmp_path / "not_a_zip.fmu"
    text.write_text("this is not an FMU")
    return {
        "not a zip": text,
        "no modelDescription": _zip(tmp_path / "empty.fmu", {"readme.txt": "x"}),
        "FMI 1.0": _zip(
            tmp_path / "fmi1.fmu", {"modelDescription.xml": MD_TEMPLATE.format(version="1.0")}
        ),
        "FMI 3.0": _zip(
            tmp_path / "fmi3.fmu", {"modelDescription.xml": MD_TEMPLATE.format(version="3.0")}
        ),
        "no linux64": _zip(
            tmp_path / "nobin.fmu",
            {
                "modelDescription.xml": MD_TEMPLATE.format(version="2.0"),
                "binaries/win64/M.dll": "x",
            },
        ),
        "missing": tmp_path / "does_not_exist.fmu",
    }


EXPECTED = {
    "not a zip": "not a zip",
    "no modelDescription": "no modelDescription.xml",
    "FMI 1.0": "FMI 1.0",
    "FMI 3.0": "no binary for x86_64-linux",
    "no linux64": "no binary for linux64",
    "missing": "no such file",
}


@pytest.mark.parametrize("case", list(EXPECTED))
def test_bad_fmu_is_one_clear_error(bad_fmus, case, capsys):
    with pytest.raises(FmuError, match=EXPECTED[case]):
        open_fmu_description(bad_fmus[case])
    status = main(["inspect", str(bad_fmus[case])])
    err = capsys.readouterr().err
    assert status != 0
    assert EXPECTED[case] in err
    assert str(bad_fmus[case]) in err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_inspect_library_fmu_lists_ports_and_parameters(fmus, capsys):
    info = describe(fmus / "sdof.fmu")
    by_name = {v["name"]: v for v in info["variables"]}
    assert by_name["F_actuator"]["causality"] == "input"
    assert by_name["a"]["causality"] == "output"
    assert by_name["m"]["causality"] == "parameter"
    assert set(info["fmi_types"]) == {"CoSimulation", "ModelExchange"}
    assert main(["inspect", str(fmus / "sdof.fmu")]) == 0
    text = capsys.readouterr().out
    for word in ("input (2)", "output", "parameter", "F_disturbance", "vr="):
        assert word in text
    assert main(["inspect", "--json", str(fmus / "sdof.fmu")]) == 0
    assert json.loads(capsys.readouterr().out)["model_name"]
