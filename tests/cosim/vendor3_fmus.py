"""Build vendor-style FMI 3.0 FMUs from ``data/vendor3_fmu.c``: array ports and parameters.

A two-mass chain (see the C file): ``F_act[2]``, ``F_dist[2]`` in; ``pos[2]``, ``vel[2]``,
``acc[2]`` out; ``mass[2]``, ``stiffness[2]``, ``damping[2]`` parameters; CS + ME, or ME
only. Compiled by gcc (tests needing it skip without a C compiler).
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

from fmpy import platform_tuple

DATA = Path(__file__).resolve().parent / "data"
TOKEN = "{6f1c0a52-3b0e-4c9e-9d57-vendor3}"
NAME = "vendor3"

#: the damping point's ports (mass 1)
PORTS = {
    "force_input": "F_act[1]",
    "disturbance_input": "F_dist[1]",
    "displacement": "pos[1]",
    "velocity": "vel[1]",
    "acceleration": "acc[1]",
}


def _array(kind: str, name: str, vr: int, attrs: str) -> str:
    return (
        f'    <{kind} name="{name}" valueReference="{vr}" {attrs}>\n'
        f'      <Dimension start="2"/>\n    </{kind}>'
    )


def model_description(me_only: bool) -> str:
    cs = "" if me_only else f'  <CoSimulation modelIdentifier="{NAME}"/>\n'
    fixed = 'causality="parameter" variability="fixed"'
    variables = [
        '    <Float64 name="time" valueReference="0" causality="independent"/>',
        _array("Float64", "mass", 1, f'{fixed} start="1.2 0.3"'),
        _array("Float64", "stiffness", 2, f'{fixed} start="1e6 2e5"'),
        _array("Float64", "damping", 3, f'{fixed} start="10.95 2"'),
        _array("Float64", "F_act", 4, 'causality="input" start="0 0"'),
        _array("Float64", "F_dist", 5, 'causality="input" start="0 0"'),
        _array("Float64", "pos", 6, 'causality="output" initial="exact" start="0 0"'),
        _array("Float64", "vel", 7, 'causality="output" initial="exact" start="0 0"'),
        _array("Float64", "acc", 8, 'causality="output"'),
        _array("Float64", "der(pos)", 9, 'causality="local" derivative="6"'),
        _array("Float64", "der(vel)", 10, 'causality="local" derivative="7"'),
    ]
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="3.0" modelName="Vendor3Chain" '
        f'instantiationToken="{TOKEN}" generationTool="VendorTool 7.1">\n'
        f'  <ModelExchange modelIdentifier="{NAME}"/>\n{cs}'
        '  <DefaultExperiment startTime="0" stopTime="1" stepSize="5e-5"/>\n'
        "  <ModelVariables>\n" + "\n".join(variables) + "\n  </ModelVariables>\n"
        "  <ModelStructure>\n"
        '    <Output valueReference="6"/>\n    <Output valueReference="7"/>\n'
        '    <Output valueReference="8"/>\n'
        '    <ContinuousStateDerivative valueReference="9"/>\n'
        '    <ContinuousStateDerivative valueReference="10"/>\n'
        '    <InitialUnknown valueReference="8"/>\n'
        "  </ModelStructure>\n</fmiModelDescription>\n"
    )


def build_vendor3_fmu(out: Path, me_only: bool = False) -> Path:
    """``out`` (an .fmu path), compiled from data/vendor3_fmu.c."""
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        raise OSError("no C compiler")
    work = out.with_suffix(".build")
    binary = work / f"{NAME}.so"
    work.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        [gcc, "-O1", "-shared", "-fPIC", "-fvisibility=hidden", "-o", str(binary),
         str(DATA / "vendor3_fmu.c"), "-lm"],
        check=True, capture_output=True,
    )  # fmt: skip
    with zipfile.ZipFile(out, "w") as archive:
        archive.writestr("modelDescription.xml", model_description(me_only))
        archive.write(binary, f"binaries/{platform_tuple}/{NAME}.so")
    shutil.rmtree(work)
    return out
