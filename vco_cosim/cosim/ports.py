"""Port roles and port maps: which FMU variable plays which part in the coupling.

The roles are a contract (docs/architecture.md): a structure takes force and gives motion,
an actuator takes motion and gives force, a rig takes the coil command and the
disturbance and gives motion. A port map binds each role to a variable name of one FMU.
:func:`bind_ports` is the one place every config, SSP rig and command binds through: it
checks that the variable exists and can carry the signal, i.e. causality input (or
output), type Real, variability continuous. The master sets every input and reads every
output at each communication step, so a discrete, tunable or constant variable, or an
Integer/Boolean/String/Enumeration one, is refused before anything runs.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass

from vco_cosim.cosim.slaves import Variable
from vco_cosim.errors import ConfigError

#: FMI types a port may have: FMI 2.0 ``Real`` (and FMI 3.0 ``Float64``)
REAL_TYPES = ("Real", "Float64")

#: what each port carries, for messages
PORT_SIGNALS: dict[str, str] = {
    "force_input": "force input",
    "disturbance_input": "disturbance force input",
    "command_input": "coil command input",
    "host_displacement": "host displacement input",
    "host_velocity": "host velocity input",
    "displacement": "displacement output",
    "velocity": "velocity output",
    "acceleration": "acceleration output",
    "force_output": "force output",
}

#: role -> (required roles as (name, direction)); direction "in" = FMU input
ROLE_PORTS: dict[str, dict[str, str]] = {
    "structure": {
        "force_input": "in",
        "disturbance_input": "in",
        "displacement": "out",
        "velocity": "out",
        "acceleration": "out",
    },
    "actuator": {
        "command_input": "in",
        "host_displacement": "in",
        "host_velocity": "in",
        "force_output": "out",
    },
    "rig": {
        "command_input": "in",
        "disturbance_input": "in",
        "displacement": "out",
        "velocity": "out",
        "acceleration": "out",
    },
}

#: optional ports per role (not required, used when mapped)
OPTIONAL_PORTS: dict[str, dict[str, str]] = {
    "structure": {},
    "actuator": {},
    "rig": {"force_output": "out"},
}

#: the library's variable names of each role (docs/architecture.md)
LIBRARY_PORTS: dict[str, dict[str, str]] = {
    "structure": {
        "force_input": "F_actuator",
        "disturbance_input": "F_disturbance",
        "displacement": "x",
        "velocity": "v",
        "acceleration": "a",
    },
    "actuator": {
        "command_input": "u",
        "host_displacement": "x_host",
        "host_velocity": "v_host",
        "force_output": "F",
    },
    "rig": {
        "command_input": "u",
        "disturbance_input": "F_disturbance",
        "displacement": "x",
        "velocity": "v",
        "acceleration": "a",
    },
}


@dataclass(frozen=True)
class BoundPorts:
    """A validated port map: role -> variable, for one FMU."""

    role: str
    variables: dict[str, Variable]

    def vr(self, port: str) -> int:
        return self.variables[port].vr

    def has(self, port: str) -> bool:
        return port in self.variables


def bind_ports(
    role: str,
    ports: dict[str, str],
    variables: dict[str, Variable],
    *,
    where: str,
    fmu_name: str,
) -> BoundPorts:
    """Check ``ports`` against the FMU's ``variables``; errors name ``where`` and the key.

    ``where`` is the config location, e.g. ``"rig.toml: [structure.ports]"``.
    """
    required = ROLE_PORTS[role]
    allowed = {**required, **OPTIONAL_PORTS[role]}
    for key in ports:
        if key not in allowed:
            raise ConfigError(
                f"{where} {key}: unknown port role for a {role} (expected one of "
                f"{', '.join(allowed)})"
            )
    bound = {}
    for key, direction in allowed.items():
        if key not in ports:
            if key in required:
                raise ConfigError(f"{where} {key}: missing (a {role} needs this port)")
            continue
        bound[key] = _check_variable(key, ports[key], direction, variables, where, fmu_name)
    _check_distinct(bound, where)
    return BoundPorts(role=role, variables=bound)


def _check_variable(
    key: str,
    name: object,
    direction: str,
    variables: dict[str, Variable],
    where: str,
    fmu_name: str,
) -> Variable:
    if not isinstance(name, str):
        raise ConfigError(f"{where} {key}: must be a variable name (string), got {name!r}")
    var = variables.get(name)
    if var is None:
        var = array_element(name, variables, f"{where} {key}", fmu_name)
    if var.shape:
        raise ConfigError(
            f"{where} {key}: variable '{name}' of {fmu_name} is an array "
            f"[{', '.join(map(str, var.shape))}]; map one element, e.g. '{name}[1]'"
        )
    problem = port_problem(var, direction)
    if problem:
        signal = PORT_SIGNALS.get(key, "port")
        expected = "input" if direction == "in" else "output"
        raise ConfigError(
            f"{where} {key}: variable '{name}' of {fmu_name} {problem}; the {signal} "
            f"needs a continuous Real {expected}"
        )
    return var


_ELEMENT = re.compile(r"^(?P<base>.+)\[(?P<index>\s*\d+\s*(?:,\s*\d+\s*)*)\]$")


def array_element(name: str, variables: dict[str, Variable], where: str, fmu_name: str) -> Variable:
    """The element ``name`` = ``base[i, j, ...]`` (1-based) of an FMI 3.0 array variable,
    with the virtual value reference of :func:`~vco_cosim.cosim.slaves_fmi3.element_vr`."""
    from vco_cosim.cosim.slaves_fmi3 import element_vr

    match = _ELEMENT.match(name)
    base = variables.get(match["base"]) if match else None
    if match is None or base is None or not base.shape:
        raise ConfigError(f"{where}: variable '{name}' not found in {fmu_name}")
    index = [int(i) for i in match["index"].split(",")]
    shape = base.shape
    dims = f"[{', '.join(map(str, shape))}]"
    if len(index) != len(shape) or any(not 1 <= i <= n for i, n in zip(index, shape, strict=False)):
        raise ConfigError(
            f"{where}: '{name}' is outside the array '{base.name}' {dims} of {fmu_name} "
            f"(indices are 1-based)"
        )
    flat = 0
    for i, n in zip(index, shape, strict=True):
        flat = flat * n + (i - 1)
    assert flat < math.prod(shape)
    return dataclasses.replace(base, name=name, vr=element_vr(base.vr, flat), shape=())


def port_problem(var: Variable, direction: str) -> str:
    """What keeps ``var`` from being a port of ``direction`` ("in"/"out"), or ""."""
    expected = "input" if direction == "in" else "output"
    if var.type not in REAL_TYPES:
        return f"is {var.type}, not Real"
    if var.causality != expected:
        return f"has causality '{var.causality}'"
    if var.variability != "continuous":
        return f"has variability '{var.variability}' (it changes only at events)"
    return ""


def _check_distinct(bound: dict[str, Variable], where: str) -> None:
    seen: dict[str, str] = {}
    for key, var in bound.items():
        if var.causality == "input" and var.name in seen:
            raise ConfigError(
                f"{where} {key}: variable '{var.name}' is already mapped to {seen[var.name]}"
            )
        seen[var.name] = key
