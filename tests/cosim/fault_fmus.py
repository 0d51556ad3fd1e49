"""Build misbehaving FMUs from ``data/fault_fmu.c``: crash, hang or abort in one FMI call.

Each FMU is a structure-shaped FMI 2.0 FMU (Co-Simulation and Model Exchange) with the
library SDOF's variables, compiled by gcc with the fault selected by macros.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

from vco_cosim.fmu.inspect import platform_folder

DATA = Path(__file__).resolve().parent / "data"
HEADERS = Path(__file__).resolve().parents[2] / "vco_cosim" / "fmu" / "c"
CALLS = {
    "none": 0,
    "instantiate": 1,
    "exit_init": 2,
    "get_real": 3,
    "do_step": 4,
    "derivatives": 5,
}
KINDS = {"segv": 1, "hang": 2, "abort": 3}

#: name -> (misbehaving call, how)
FAULTS = {
    "crash": ("do_step", "segv"),
    "hang": ("do_step", "hang"),
    "abort": ("do_step", "abort"),
    "crash_instantiate": ("instantiate", "segv"),
    "crash_init": ("exit_init", "segv"),
    "crash_get": ("get_real", "segv"),
    "crash_linearize": ("derivatives", "segv"),
    "hang_linearize": ("derivatives", "hang"),
    "healthy": ("none", "segv"),
}

VARIABLES = [
    ("x", "output", "continuous", 'initial="exact"', 'start="0.0"'),
    ("v", "output", "continuous", 'initial="exact"', 'start="0.0"'),
    ("der(x)", "local", "continuous", 'initial="calculated"', 'derivative="1"'),
    ("der(v)", "local", "continuous", 'initial="calculated"', 'derivative="2"'),
    ("F_actuator", "input", "continuous", "", 'start="0.0"'),
    ("F_disturbance", "input", "continuous", "", 'start="0.0"'),
    ("a", "output", "continuous", 'initial="calculated"', ""),
    ("m", "parameter", "fixed", 'initial="exact"', 'unit="kg" start="1.2"'),
    ("k", "parameter", "fixed", 'initial="exact"', 'start="1000000.0"'),
    ("c", "parameter", "fixed", 'initial="exact"', 'start="10.95"'),
]


def model_description(ident: str) -> str:
    """modelDescription.xml of the fault FMU ``ident`` (CS + ME, value references 0..9)."""
    rows = []
    for vr, (name, causality, variability, initial, real) in enumerate(VARIABLES):
        rows.append(
            f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}" '
            f'variability="{variability}" {initial}><Real {real}/></ScalarVariable>'
        )
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Fault.{ident}" guid="{{fault-{ident}}}"
  generationTool="tests/cosim/fault_fmus.py" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="{ident}"/>
  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="true"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="2" dependencies=""/>
      <Unknown index="7" dependencies="1 2 5 6"/>
    </Outputs>
    <Derivatives>
      <Unknown index="3" dependencies="2"/>
      <Unknown index="4" dependencies="1 2 5 6"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="7"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def build_fault_fmu(name: str, out_dir: Path) -> Path:
    """``out_dir/<name>.fmu`` with the fault of :data:`FAULTS` [name]."""
    call, kind = FAULTS[name]
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        raise OSError("no C compiler")
    work = out_dir / f"{name}.build"
    binary = work / "binaries" / platform_folder() / f"{name}.so"
    binary.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        [gcc, "-O1", "-shared", "-fPIC", f"-I{HEADERS}", f"-DFAULT_CALL={CALLS[call]}",
         f"-DFAULT_KIND={KINDS[kind]}", "-o", str(binary), str(DATA / "fault_fmu.c"), "-lm"],
        check=True, capture_output=True,
    )  # fmt: skip
    fmu = out_dir / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w") as archive:
        archive.writestr("modelDescription.xml", model_description(name))
        archive.write(binary, f"binaries/{platform_folder()}/{name}.so")
    shutil.rmtree(work)
    return fmu
