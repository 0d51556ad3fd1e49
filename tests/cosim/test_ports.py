"""Port binding: every port is a continuous Real input or output, checked in one place.

The Modelica Association's Feedthrough reference FMU (``data/reference``, BSD-2-Clause, see
its LICENSE.txt) has one variable of every FMI 2.0 type and variability; before the checks
of :mod:`vco_cosim.cosim.ports`, a discrete Real input passed the port map: Co-Simulation
ran silently, Model Exchange failed at the first set, frf/robustness ended in a traceback.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from vco_cosim.cli import main
from vco_cosim.cosim.config import load_config
from vco_cosim.cosim.ports import LIBRARY_PORTS, ROLE_PORTS, bind_ports, port_problem
from vco_cosim.cosim.rig import build_rig
from vco_cosim.cosim.slaves import Variable, read_description, variables_of
from vco_cosim.errors import ConfigError

FEEDTHROUGH = Path(__file__).resolve().parent / "data" / "reference" / "Feedthrough.fmu"

#: a structure port map on Feedthrough's only continuous Real input and output (each
#: variable fit for its port; the two inputs coincide, which a later check refuses)
BASE = {
    "force_input": "Float64_continuous_input",
    "disturbance_input": "Float64_continuous_input",
    "displacement": "Float64_continuous_output",
    "velocity": "Float64_continuous_output",
    "acceleration": "Float64_continuous_output",
}

#: (port, Feedthrough variable, what the message must say)
BAD = [
    ("disturbance_input", "Float64_discrete_input", "variability 'discrete'"),
    ("force_input", "Int32_input", "is Integer, not Real"),
    ("force_input", "Boolean_input", "is Boolean, not Real"),
    ("force_input", "String_input", "is String, not Real"),
    ("force_input", "Enumeration_input", "is Enumeration, not Real"),
    ("force_input", "Float64_tunable_parameter", "causality 'parameter'"),
    ("force_input", "Float64_continuous_output", "causality 'output'"),
    ("acceleration", "Float64_discrete_output", "variability 'discrete'"),
    ("displacement", "Int32_output", "is Integer, not Real"),
    ("velocity", "Float64_continuous_input", "causality 'input'"),
]


@pytest.fixture(scope="module")
def feedthrough() -> dict[str, Variable]:
    return variables_of(read_description(FEEDTHROUGH))


def test_port_problem_names_each_defect() -> None:
    def var(causality: str, type_: str = "Real", variability: str = "continuous") -> Variable:
        return Variable("v", 0, causality, variability, type_)

    assert port_problem(var("input"), "in") == ""
    assert port_problem(var("output"), "out") == ""
    assert port_problem(var("input", "Float64"), "in") == ""  # FMI 3.0 name of Real
    assert "causality 'local'" in port_problem(var("local"), "out")
    assert "Integer" in port_problem(var("input", "Integer", "discrete"), "in")
    for variability in ("discrete", "tunable", "fixed", "constant"):
        assert f"'{variability}'" in port_problem(var("output", variability=variability), "out")


@pytest.mark.parametrize(("port", "variable", "needle"), BAD)
def test_bind_ports_refuses_what_cannot_carry_the_signal(
    feedthrough: dict[str, Variable], port: str, variable: str, needle: str
) -> None:
    ports = {**BASE, port: variable}
    with pytest.raises(ConfigError) as info:
        bind_ports(
            "structure", ports, feedthrough, where="rig.toml: [structure.ports]", fmu_name="F.fmu"
        )
    message = str(info.value)
    assert message.startswith(f"rig.toml: [structure.ports] {port}: variable '{variable}'")
    assert needle in message and "F.fmu" in message and "continuous Real" in message


@pytest.mark.parametrize(("role", "fmu"), [("structure", "sdof"), ("actuator", "actuator")])
def test_library_fmus_bind(fmus: Path, role: str, fmu: str) -> None:
    variables = variables_of(read_description(fmus / f"{fmu}.fmu"))
    bound = bind_ports(role, LIBRARY_PORTS[role], variables, where="[x.ports]", fmu_name=fmu)
    assert set(bound.variables) == set(ROLE_PORTS[role])


@pytest.mark.parametrize("role", ["actuator", "rig"])
def test_every_role_is_checked(feedthrough: dict[str, Variable], role: str) -> None:
    inputs = [k for k, d in ROLE_PORTS[role].items() if d == "in"]
    ports = {
        key: "Float64_discrete_input" if direction == "in" else "Float64_continuous_output"
        for key, direction in ROLE_PORTS[role].items()
    }
    with pytest.raises(ConfigError, match=f"{inputs[0]}: .*variability 'discrete'"):
        bind_ports(role, ports, feedthrough, where=f"[{role}.ports]", fmu_name="F")


def _config(tmp_path: Path, ports: dict[str, str], interface: str = "auto") -> Path:
    lines = "\n".join(f'{k} = "{v}"' for k, v in ports.items())
    path = tmp_path / "feedthrough.toml"
    path.write_text(
        "[simulation]\nduration = 0.01\n"
        f'[structure]\nfmu = "{FEEDTHROUGH}"\ninterface = "{interface}"\n'
        f'[structure.ports]\n{lines}\n[controller]\nkind = "none"\n'
    )
    return path


@pytest.mark.parametrize("interface", ["cs", "me"])
def test_build_rig_refuses_a_discrete_input_before_anything_runs(
    tmp_path: Path, interface: str
) -> None:
    path = _config(tmp_path, {**BASE, "disturbance_input": "Float64_discrete_input"}, interface)
    cfg = load_config(path)
    with pytest.raises(ConfigError, match="disturbance_input: variable 'Float64_discrete_input'"):
        build_rig(cfg)


@pytest.mark.parametrize(
    ("command", "interface"),
    [("run", "cs"), ("run", "me"), ("frf", "cs"), ("frf", "me"), ("robustness", "cs")],
)
def test_commands_give_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, interface: str
) -> None:
    path = _config(tmp_path, {**BASE, "disturbance_input": "Float64_discrete_input"}, interface)
    out = tmp_path / "out"
    assert main([command, str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    for needle in ("feedthrough.toml", "disturbance_input", "Float64_discrete_input"):
        assert needle in err[0]
    assert "variability 'discrete'" in err[0]
    assert not out.exists()


def _feedthrough_rig_ssd(folder: Path) -> Path:
    """An SSD whose single rig FMU is Feedthrough, the disturbance on its discrete input."""
    ns = (
        'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"'
    )
    system = [("u", "input"), ("F_disturbance", "input"), ("a", "output")]
    fmu = [
        ("Float64_continuous_input", "input"),
        ("Float64_discrete_input", "input"),
        ("Float64_continuous_output", "output"),
    ]

    def connectors(items: list[tuple[str, str]]) -> str:
        return "".join(f'<ssd:Connector name="{n}" kind="{k}"/>' for n, k in items)

    links = (
        '<ssd:Connection startConnector="u" endElement="rig" '
        'endConnector="Float64_continuous_input"/>'
        '<ssd:Connection startConnector="F_disturbance" endElement="rig" '
        'endConnector="Float64_discrete_input"/>'
        '<ssd:Connection startElement="rig" startConnector="Float64_continuous_output" '
        'endConnector="a"/>'
    )
    for name in ("x", "v"):
        system.append((name, "output"))
        links += (
            '<ssd:Connection startElement="rig" startConnector="Float64_continuous_output" '
            f'endConnector="{name}"/>'
        )
    path = folder / "feedthrough.ssd"
    path.write_text(
        f'<?xml version="1.0"?><ssd:SystemStructureDescription version="1.0" name="r" {ns}>'
        f'<ssd:System name="s"><ssd:Connectors>{connectors(system)}</ssd:Connectors>'
        f'<ssd:Elements><ssd:Component name="rig" source="{FEEDTHROUGH}">'
        f"<ssd:Connectors>{connectors(fmu)}</ssd:Connectors></ssd:Component></ssd:Elements>"
        f"<ssd:Connections>{links}</ssd:Connections></ssd:System>"
        "</ssd:SystemStructureDescription>"
    )
    return path


def test_ssp_rig_is_bound_by_the_same_checks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _feedthrough_rig_ssd(tmp_path)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for needle in ("feedthrough.ssd", "disturbance_input", "Float64_discrete_input"):
        assert needle in err[0]
    assert "variability 'discrete'" in err[0]
