"""FMI 3.0 FMUs through the commands: frf's exact path, one-line refusals (issue 11).

Reference FMUs of ``data/reference_fmus3`` (BSD-2-Clause, see LICENSE.txt there).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from test_fmi3_slaves import PORTS, REF3, STATE_SPACE, rco_state_space

from vco_cosim.cli import main

FEEDTHROUGH = REF3 / "Feedthrough.fmu"
FT_PORTS = {
    "force_input": "Float64_continuous_input",
    "disturbance_input": "Float64_discrete_input",
    "displacement": "Float64_continuous_output",
    "velocity": "Float64_continuous_output",
    "acceleration": "Float64_continuous_output",
}


def _toml_value(value: object) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(float(value)) if isinstance(value, float | int) else f'"{value}"'


def write_config(
    folder: Path, fmu: Path, ports: dict, parameters: dict | None = None, **extra: str
) -> Path:
    structure = "\n".join(f"{k} = {v}" for k, v in {"interface": '"me"', **extra}.items())
    lines = [
        "[simulation]\nstep = 5e-5\nduration = 2.0\nseed = 1\n",
        f'[structure]\nfmu = "{fmu}"\n{structure}\n',
        "[structure.ports]",
        *(f'{k} = "{v}"' for k, v in ports.items()),
        "\n[structure.parameters]",
        *(f"{k} = {_toml_value(v)}" for k, v in (parameters or {}).items()),
        '\n[actuator]\npreset = "proof-mass"\n',
        '[disturbance]\nkind = "white-noise"\n',
        '[controller]\nkind = "lqr"\nQ = [1.0, 1.0, 1.5, 1.0]\nR = 1e-4\n',
    ]
    path = folder / "rig.toml"
    path.write_text("\n".join(lines))
    return path


def test_frf_of_the_state_space_rco_gives_table_4_4s_peak(fmus, tmp_path: Path) -> None:
    params = {**rco_state_space(), "u": [0.0, 0.0, 0.0]}
    path = write_config(tmp_path, STATE_SPACE, PORTS, params)
    out = tmp_path / "frf"
    assert main(["frf", str(path), "--out", str(out), "--no-estimate"]) == 0
    peaks = pd.read_csv(out / "peaks.csv")
    assert len(peaks) == 1
    assert peaks.peak_hz[0] == pytest.approx(146.0, abs=1.5)
    assert peaks.reduction_db[0] == pytest.approx(-21.3, abs=0.1)  # the rco preset's


@pytest.mark.parametrize(
    ("command", "interface"), [("run", "cs"), ("run", "me"), ("frf", "me"), ("robustness", "cs")]
)
def test_discrete_fmi3_input_as_force_is_one_line(
    fmus, tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, interface: str
) -> None:
    path = write_config(tmp_path, FEEDTHROUGH, FT_PORTS, interface=f'"{interface}"')
    out = tmp_path / "out"
    assert main([command, str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Float64_discrete_input" in err[0] and "variability 'discrete'" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("variable", ["Int32_input", "Boolean_input", "Float32_continuous_input"])
def test_non_float64_fmi3_port_names_its_type(
    fmus, tmp_path: Path, capsys: pytest.CaptureFixture[str], variable: str
) -> None:
    ports = {**FT_PORTS, "disturbance_input": variable}
    path = write_config(tmp_path, FEEDTHROUGH, ports)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and variable in err[0]
    assert f"is {variable.split('_')[0]}, not Real" in err[0]


@pytest.mark.parametrize("command", ["run", "frf", "robustness"])
def test_scheduled_execution_only_fmu_is_one_line(
    fmus, tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    path = write_config(tmp_path, REF3 / "Clocks.fmu", PORTS, interface='"auto"')
    assert main([command, str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Clocks.fmu" in err[0] and "Scheduled Execution" in err[0], err
