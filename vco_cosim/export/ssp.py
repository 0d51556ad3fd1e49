"""The whole rig as an SSP 1.0 archive that other co-simulation engines run.

Members: ``SystemStructure.ssd`` at the root and the FMUs under ``resources/``: the
structure and the actuator (as configured, with their parameters as component
ParameterBindings), the controller designed from ``[controller]`` (FMI 2.0 CS,
:mod:`.fmu`) and the disturbance record d_0 .. d_N as a source FMU (:mod:`.disturbance`).
The loop is closed inside the archive (component-to-component connections only): libcosim
0.11 reads this layout (literal ``ssd:``/``ssc:``/``ssv:`` prefixes, typed connectors, FMI
2.0 CS) and :mod:`vco_cosim.cosim.ssp` reads it back for ``vco-cosim run rig.ssp``. The
run settings (step, duration, coupling) travel in a vco-cosim annotation of the SSD.
"""

from __future__ import annotations

import argparse
import io
import zipfile
from dataclasses import dataclass
from typing import Any
from xml.sax.saxutils import quoteattr

from vco_cosim.errors import ConfigError

SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
ANNOTATION_TYPE = "org.vco-cosim.run"
ANNOTATION_NS = "https://vco-cosim.org/ssp/run"
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
UNITS = {"N": {"kg": 1, "m": 1, "s": -2}, "m": {"m": 1}, "m/s": {"m": 1, "s": -1},
         "m/s2": {"m": 1, "s": -2}}  # fmt: skip
#: port role -> (connector kind on its component, unit)
PORT_UNITS = {
    "force_input": ("input", "N"),
    "disturbance_input": ("input", "N"),
    "displacement": ("output", "m"),
    "velocity": ("output", "m/s"),
    "acceleration": ("output", "m/s2"),
    "command_input": ("input", "N"),
    "host_displacement": ("input", "m"),
    "host_velocity": ("input", "m/s"),
    "force_output": ("output", "N"),
}
#: (source component, port/connector) -> (sink component, port/connector), ports by role
LOOP = (
    (("disturbance", "disturbance"), ("structure", "disturbance_input")),
    (("structure", "acceleration"), ("controller", "acceleration")),
    (("controller", "u"), ("actuator", "command_input")),
    (("actuator", "force_output"), ("structure", "force_input")),
    (("structure", "displacement"), ("actuator", "host_displacement")),
    (("structure", "velocity"), ("actuator", "host_velocity")),
)
OWN_CONNECTORS = {
    "controller": {"acceleration": ("input", "m/s2"), "u": ("output", "N")},
    "disturbance": {"disturbance": ("output", "N")},
}


@dataclass
class RigParts:
    """What the archive holds: FMU bytes, port maps (role -> variable), parameters."""

    fmus: dict[str, bytes]
    ports: dict[str, dict[str, str]]
    parameters: dict[str, dict[str, float]]
    step: float
    duration: float
    coupling: str


def check_exportable(cfg: Any) -> None:
    """ConfigError for what an SSP rig cannot carry (one line naming the key)."""
    if cfg.rig is not None:
        raise ConfigError(
            f"{cfg.source}: [rig]: --ssp exports a structure and an actuator; a monolithic "
            "rig FMU is not supported"
        )
    if cfg.sensor_noise_std != 0.0:
        raise ConfigError(
            f"{cfg.source}: [sensor] noise_std: an SSP rig carries no sensor noise; set it to 0"
        )


def check_engine_fmu(path: Any, section: str) -> None:
    """ConfigError unless ``path`` is an FMI 2.0 Co-Simulation FMU (what libcosim runs)."""
    from fmpy import read_model_description

    md = read_model_description(str(path))
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise ConfigError(
            f"[{section}] {path}: FMI {md.fmiVersion} without FMI 2.0 Co-Simulation; an SSP rig "
            "for other engines needs FMI 2.0 CS FMUs"
        )


def rig_parts(cfg: Any) -> RigParts:
    """Design the controller and collect the rig's FMUs (run in the isolated worker)."""
    import numpy as np

    from vco_cosim.cosim.master import steps_of
    from vco_cosim.cosim.rig import _resolve, build_rig
    from vco_cosim.cosim.runner import design_from_config
    from vco_cosim.cosim.signals import DisturbanceStream, rng_streams
    from vco_cosim.export.disturbance import disturbance_fmu_bytes
    from vco_cosim.export.fmu import controller_fmu_bytes

    check_exportable(cfg)
    with build_rig(cfg) as rig:
        controller = design_from_config(cfg, rig)
        ports = {
            "structure": {r: v.name for r, v in rig.structure_ports.variables.items()},
            "actuator": {r: v.name for r, v in rig.actuator_ports.variables.items()},
        }
        parameters = {
            "structure": dict(rig.structure_parameters),
            "actuator": dict(rig.actuator_parameters),
        }
    n = steps_of(cfg.duration, cfg.step)
    d_rng, _ = rng_streams(cfg.seed)
    samples = DisturbanceStream(cfg.disturbance, n, cfg.step, d_rng, cfg.band).window(0, n)
    paths = {s: _resolve(cfg, getattr(cfg, s)).path for s in ("structure", "actuator")}
    for section, path in paths.items():
        check_engine_fmu(path, section)
    fmus = {
        "structure": paths["structure"].read_bytes(),
        "actuator": paths["actuator"].read_bytes(),
        "controller": controller_fmu_bytes(controller, "2"),
        "disturbance": disturbance_fmu_bytes(np.asarray(samples), cfg.step),
    }
    return RigParts(fmus, ports, parameters, cfg.step, cfg.duration, cfg.coupling)


# --- the SSD ---------------------------------------------------------------------------------


def _connector(name: str, kind: str, unit: str) -> str:
    return (
        f'          <ssd:Connector name={quoteattr(name)} kind="{kind}">'
        f'<ssc:Real unit="{unit}"/></ssd:Connector>\n'
    )


def _connectors(component: str, parts: RigParts) -> str:
    if component in OWN_CONNECTORS:
        items = [(n, k, u) for n, (k, u) in OWN_CONNECTORS[component].items()]
    else:
        items = [(var, *PORT_UNITS[role]) for role, var in parts.ports[component].items()]
    return "".join(_connector(*item) for item in items)


def _bindings(component: str, parameters: dict[str, float]) -> str:
    if not parameters:
        return ""
    rows = "".join(
        f"                <ssv:Parameter name={quoteattr(name)}>"
        f'<ssv:Real value="{float(value)!r}"/></ssv:Parameter>\n'
        for name, value in sorted(parameters.items())
    )
    return (
        "        <ssd:ParameterBindings>\n          <ssd:ParameterBinding>\n"
        "            <ssd:ParameterValues>\n"
        f'              <ssv:ParameterSet version="1.0" name="{component}">\n'
        f"                <ssv:Parameters>\n{rows}                </ssv:Parameters>\n"
        "              </ssv:ParameterSet>\n            </ssd:ParameterValues>\n"
        "          </ssd:ParameterBinding>\n        </ssd:ParameterBindings>\n"
    )


def _component(component: str, parts: RigParts) -> str:
    return (
        f'      <ssd:Component name="{component}" type="{FMU_TYPE}" '
        f'source="resources/{component}.fmu">\n'
        f"        <ssd:Connectors>\n{_connectors(component, parts)}        </ssd:Connectors>\n"
        f"{_bindings(component, parts.parameters.get(component, {}))}"
        "      </ssd:Component>\n"
    )


def _end(component: str, port: str, parts: RigParts) -> tuple[str, str]:
    """(component, connector): a port role of an FMU as its variable, else the name itself."""
    return component, parts.ports[component][port] if component in parts.ports else port


def _connections(parts: RigParts) -> str:
    out = ""
    for (c0, p0), (c1, p1) in LOOP:
        (e0, n0), (e1, n1) = _end(c0, p0, parts), _end(c1, p1, parts)
        out += (
            f'      <ssd:Connection startElement="{e0}" startConnector={quoteattr(n0)} '
            f'endElement="{e1}" endConnector={quoteattr(n1)}/>\n'
        )
    return out


def _units() -> str:
    rows = "".join(
        f'    <ssc:Unit name="{name}"><ssc:BaseUnit '
        + " ".join(f'{k}="{v}"' for k, v in dims.items())
        + "/></ssc:Unit>\n"
        for name, dims in UNITS.items()
    )
    return f"  <ssd:Units>\n{rows}  </ssd:Units>\n"


def system_structure(parts: RigParts) -> str:
    """SystemStructure.ssd of the closed rig (SSP 1.0)."""
    components = "".join(_component(c, parts) for c in ("structure", "actuator", "controller",
                                                        "disturbance"))  # fmt: skip
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"\n'
        '  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"\n'
        '  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"\n'
        '  version="1.0" name="vco-cosim-rig" generationTool="vco-cosim export">\n'
        '  <ssd:System name="rig">\n'
        f"    <ssd:Elements>\n{components}    </ssd:Elements>\n"
        f"    <ssd:Connections>\n{_connections(parts)}    </ssd:Connections>\n"
        "  </ssd:System>\n"
        f"{_units()}"
        f'  <ssd:DefaultExperiment startTime="0" stopTime="{parts.duration!r}">\n'
        "    <ssd:Annotations>\n"
        f'      <ssc:Annotation type="{ANNOTATION_TYPE}">\n'
        f'        <vco:Run xmlns:vco="{ANNOTATION_NS}" step="{parts.step!r}" '
        f'duration="{parts.duration!r}" coupling="{parts.coupling}"/>\n'
        "      </ssc:Annotation>\n    </ssd:Annotations>\n  </ssd:DefaultExperiment>\n"
        "</ssd:SystemStructureDescription>\n"
    )


def archive_bytes(parts: RigParts) -> bytes:
    """The .ssp zip: the SSD at the root, the FMUs as resources/<name>.fmu."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        members = {SSD_NAME: system_structure(parts).encode()}
        members.update({f"resources/{n}.fmu": data for n, data in sorted(parts.fmus.items())})
        for name, data in members.items():
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)
    return buf.getvalue()


def rig_archive(cfg: Any) -> bytes:
    """The SSP archive of ``cfg`` (designs the controller; FMU work: run isolated)."""
    return archive_bytes(rig_parts(cfg))


def export_ssp(args: argparse.Namespace, command: str) -> int:
    """`vco-cosim export CONFIG --ssp rig.ssp`."""
    from vco_cosim.commands._common import config_inputs, load_run_config, overwrite_allowed
    from vco_cosim.cosim.isolation import call_isolated, isolation_options
    from vco_cosim.export.fmu import marked
    from vco_cosim.outputs import output_file

    args.config = args.source
    cfg = load_run_config(args)
    check_exportable(cfg)
    inputs = config_inputs(cfg, args.source)
    with output_file(
        args.ssp,
        inputs=inputs,
        overwrite=overwrite_allowed(args),
        example="rig.ssp",
        suffixes=(".ssp",),
        option="--ssp",
    ) as tmp:
        data = call_isolated(rig_archive, cfg, **isolation_options(cfg))
        tmp.write_bytes(marked(data, command))
    print(f"{args.source}: rig of 4 FMUs (structure, actuator, controller, disturbance)")
    print(f"written: {args.ssp} (SSP 1.0)")
    return 0
