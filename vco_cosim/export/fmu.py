"""A designed controller as a Co-Simulation FMU (FMI 2.0 or 3.0) built with gcc.

The FMU carries its C sources (the shared kernel ``vco_ctl.[ch]`` of
:mod:`vco_cosim.control.cexport`, the parameters as exact hex-float literals, and the FMI
wrapper ``c/ctl_fmi2.c`` or ``c/ctl_fmi3.c``) and a binary for this platform. Input
``acceleration`` [m/s2], output ``u`` [N] with a direct dependency on it; ``doStep`` over
h = k Ts advances k samples (the input held), any other h is an error.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from vco_cosim.errors import BuildError
from vco_cosim.fmu.build import CFLAGS, _zip_folder

C_DIR = Path(__file__).parent / "c"
#: the FMI 2.0 stubs both exported FMI 2 wrappers include
UNSUPPORTED_FMI2 = "fmi2_unsupported.h"
FMI2_HEADERS = Path(__file__).parents[1] / "fmu" / "c"
#: |h - k Ts| <= RTOL h: k Ts and the importer's h each carry a few ulps (~1e-16 relative)
#: of rounding; 1e-9 leaves a wide margin and still rejects any real mismatch of steps.
STEP_RTOL = 1e-9
MODEL_IDENTIFIER = "vco_controller"
PLATFORM = {"2": "linux64", "3": "x86_64-linux"}
KERNEL_FILES = ("vco_ctl.h", "vco_ctl.c", "vco_ctl_params.c")


def fmi3_headers() -> Path:
    """The FMI 3 standard headers that ship with fmpy."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def controller_guid(params: Any, sample_time: float) -> str:
    """A GUID / instantiation token from the law's parameters and Ts (same law, same id)."""
    digest = hashlib.sha256(bytes(memoryview(params)) + float(sample_time).hex().encode())
    h = digest.hexdigest()
    return f"{{{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}}}"


def write_sources(controller: Any, sources: Path, fmi: str) -> str:
    """Write the FMU's C sources into ``sources``; returns the GUID."""
    from vco_cosim.control import cexport

    with tempfile.TemporaryDirectory(prefix="vco-ctl-c-") as tmp:
        cexport.write_c(controller, Path(tmp))
        sources.mkdir(parents=True, exist_ok=True)
        for name in KERNEL_FILES:
            shutil.copy2(Path(tmp) / name, sources / name)
    guid = controller_guid(cexport.controller_params(controller), controller.sample_time)
    (sources / "ctl_config.h").write_text(_config_header(controller.sample_time, guid))
    wrapper = f"ctl_fmi{fmi}.c"
    shutil.copy2(C_DIR / wrapper, sources / wrapper)
    if fmi == "2":
        shutil.copy2(C_DIR / UNSUPPORTED_FMI2, sources / UNSUPPORTED_FMI2)
    headers = FMI2_HEADERS if fmi == "2" else fmi3_headers()
    for header in sorted(headers.glob(f"fmi{fmi}*.h")):
        shutil.copy2(header, sources / header.name)
    return guid


def _config_header(sample_time: float, guid: str) -> str:
    return (
        "/* Written by vco-cosim export: the controller's sample time (exact) and GUID. */\n"
        f"#define VCO_CTL_TS {float(sample_time).hex()}\n"
        f"#define VCO_CTL_RTOL {STEP_RTOL!r}\n"
        f'#define VCO_CTL_GUID "{guid}"\n'
    )


def source_files(fmi: str) -> list[str]:
    """The C files compiled into the binary (the order of the build description)."""
    return [f"ctl_fmi{fmi}.c", "vco_ctl.c", "vco_ctl_params.c"]


def compile_sources(sources: Path, fmi: str, out_dir: Path) -> Path:
    """gcc the FMU's sources into ``out_dir/<model identifier>.so``."""
    lib = out_dir / f"{MODEL_IDENTIFIER}.so"
    return run_gcc(sources, source_files(fmi), lib, "controller FMU")


def run_gcc(sources: Path, files: list[str], lib: Path, what: str) -> Path:
    """Compile ``files`` of ``sources`` into the shared library ``lib``."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    cmd = ["gcc", *CFLAGS, f"-I{sources}", "-o", str(lib)]
    cmd += [str(sources / f) for f in files] + ["-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        raise BuildError(f"{what}: cannot run gcc: {exc}") from None
    if proc.returncode != 0:
        first = next((ln for ln in proc.stderr.splitlines() if "error" in ln), proc.stderr)
        raise BuildError(f"{what}: gcc failed: {first.strip()[:300]}")
    return lib


def _description(controller: Any) -> str:
    return f"vco-cosim {controller.kind} controller, Ts = {controller.sample_time!r} s"


def model_description_fmi2(controller: Any, guid: str) -> str:
    """modelDescription.xml (FMI 2.0 CS; sources listed under SourceFiles)."""
    files = "".join(f'      <File name="{f}"/>\n' for f in source_files("2"))
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="vco_controller" guid="{guid}"
  description={quoteattr(_description(controller))} generationTool="vco-cosim export"
  variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false">
    <SourceFiles>
{files}    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stepSize="{controller.sample_time!r}"/>
  <ModelVariables>
    <ScalarVariable name="acceleration" valueReference="0" causality="input"
      variability="continuous" description="measured acceleration y_k">
      <Real unit="m/s2" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="output" variability="continuous"
      initial="calculated" description="control force u_k = output(state_k, y_k)">
      <Real unit="N"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1" dependenciesKind="dependent"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies="1"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def model_description_fmi3(controller: Any, guid: str) -> str:
    """modelDescription.xml (FMI 3.0 CS)."""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="vco_controller" instantiationToken="{guid}"
  description={quoteattr(_description(controller))} generationTool="vco-cosim export"
  variableNamingConvention="flat">
  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stepSize="{controller.sample_time!r}"/>
  <ModelVariables>
    <Float64 name="time" valueReference="2" causality="independent" variability="continuous"
      unit="s" description="simulation time"/>
    <Float64 name="acceleration" valueReference="0" causality="input" variability="continuous"
      unit="m/s2" start="0" description="measured acceleration y_k"/>
    <Float64 name="u" valueReference="1" causality="output" variability="continuous"
      initial="calculated" unit="N" description="control force u_k = output(state_k, y_k)"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies="0" dependenciesKind="dependent"/>
    <InitialUnknown valueReference="1" dependencies="0"/>
  </ModelStructure>
</fmiModelDescription>
"""


def build_description_fmi3() -> str:
    """sources/buildDescription.xml (FMI 3.0)."""
    files = "".join(f'      <SourceFile name="{f}"/>\n' for f in source_files("3"))
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}">
    <SourceFileSet language="C99">
{files}    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
"""


def controller_fmu_bytes(controller: Any, fmi: str = "2") -> bytes:
    """The controller FMU (zip content), built and validated with fmpy."""
    if fmi not in PLATFORM:
        raise BuildError(f"--fmi {fmi}: FMI version must be 2 or 3")
    with tempfile.TemporaryDirectory(prefix="vco-ctl-fmu-") as tmp:
        root = Path(tmp) / "fmu"
        sources = root / "sources"
        guid = write_sources(controller, sources, fmi)
        if fmi == "2":
            md = model_description_fmi2(controller, guid)
        else:
            md = model_description_fmi3(controller, guid)
            (sources / "buildDescription.xml").write_text(build_description_fmi3())
        (root / "modelDescription.xml").write_text(md, encoding="utf-8")
        compile_sources(sources, fmi, root / "binaries" / PLATFORM[fmi])
        data = _zip_folder(root)
        check_fmu(data, Path(tmp) / "controller.fmu", "controller FMU")
    return data


def check_fmu(data: bytes, staged: Path, what: str) -> None:
    """BuildError unless fmpy's validate_fmu finds the FMU clean."""
    from fmpy.validation import validate_fmu

    staged.write_bytes(data)
    problems = validate_fmu(str(staged))
    if problems:
        raise BuildError(f"{what} fails validation: {'; '.join(map(str, problems))}")


def marked(data: bytes, command: str) -> bytes:
    """The zip ``data`` with the vco-cosim output marker as its archive comment."""
    import io
    import zipfile

    from vco_cosim.outputs import MARK_KEY, _version

    buf = io.BytesIO(data)
    with zipfile.ZipFile(buf, "a") as zf:
        zf.comment = f"{MARK_KEY}: {command} {_version()}".encode()
    return buf.getvalue()
