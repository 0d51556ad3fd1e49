"""`vco-cosim fmus`: every library FMU with role, FMI types, ports and parameters."""

from __future__ import annotations

import json

from vco_cosim.cli import main
from vco_cosim.fmu.inspect import open_fmu_description

PORT_ROLES = {
    "structure": {"force_input", "disturbance_input", "displacement", "velocity", "acceleration"},
    "actuator": {"command_input", "host_displacement", "host_velocity", "force_output"},
    "rig": {"command_input", "disturbance_input", "displacement", "velocity", "acceleration"},
}
CAUSALITY = {
    "force_input": "input",
    "disturbance_input": "input",
    "command_input": "input",
    "host_displacement": "input",
    "host_velocity": "input",
    "displacement": "output",
    "velocity": "output",
    "acceleration": "output",
    "force_output": "output",
}


def _listing(capsys) -> list[dict]:
    assert main(["fmus", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_listing_has_the_contract_keys(capsys):
    listing = _listing(capsys)
    assert listing, "no FMUs listed"
    roles = {item["role"] for item in listing}
    assert roles == {"structure", "actuator", "rig"}
    for item in listing:
        for key in ("name", "path", "role", "fmi_types", "ports", "parameters"):
            assert key in item, (item["name"], key)
        assert set(item["ports"]) == PORT_ROLES[item["role"]], item["name"]


def test_ports_and_parameters_match_the_fmu(capsys):
    for item in _listing(capsys):
        md = open_fmu_description(item["path"])
        by_name = {v.name: v for v in md.modelVariables}
        for role, var in item["ports"].items():
            assert by_name[var].causality == CAUSALITY[role], (item["name"], role)
        for name, default in item["parameters"].items():
            assert by_name[name].causality == "parameter"
            assert float(by_name[name].start) == default


def test_text_listing_names_every_fmu(capsys):
    names = [item["name"] for item in _listing(capsys)]
    assert main(["fmus"]) == 0
    text = capsys.readouterr().out
    for name in names:
        assert name in text
