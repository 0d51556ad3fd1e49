"""The disturbance as an FMU source: a record of d_0 .. d_N played at the master's step.

The FMU (FMI 2.0 CS, ``c/dist_fmi2.c``) reads ``resources/disturbance.csv`` (header
``disturbance``, one sample per row, 17 significant digits: strtod gives the double back)
and outputs d_k at t_k = k h, the last row held beyond the record.
"""

from __future__ import annotations

import hashlib
import shutil
import tempfile
from pathlib import Path

import numpy as np

from vco_cosim.errors import BuildError
from vco_cosim.export.fmu import (
    C_DIR,
    FMI2_HEADERS,
    STEP_RTOL,
    UNSUPPORTED_FMI2,
    check_fmu,
    run_gcc,
)
from vco_cosim.fmu.build import _zip_folder

MODEL_IDENTIFIER = "vco_disturbance"
CSV_NAME = "disturbance.csv"
COLUMN = "disturbance"


def samples_csv(samples: np.ndarray) -> str:
    """The record as CSV text: header, then each sample with 17 significant digits (exact)."""
    return COLUMN + "\n" + "".join(f"{float(v):.17g}\n" for v in samples)


def _guid(csv: str, step: float) -> str:
    h = hashlib.sha256(csv.encode() + float(step).hex().encode()).hexdigest()
    return f"{{{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}}}"


def model_description(guid: str, step: float, rows: int) -> str:
    """modelDescription.xml of the source (FMI 2.0 CS)."""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="vco_disturbance" guid="{guid}"
  description="vco-cosim disturbance record: {rows} samples at h = {step!r} s"
  generationTool="vco-cosim export" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false">
    <SourceFiles>
      <File name="dist_fmi2.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stepSize="{step!r}"/>
  <ModelVariables>
    <ScalarVariable name="disturbance" valueReference="0" causality="output"
      variability="discrete" initial="exact" description="d_k at t_k = k h">
      <Real unit="N" start="0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


def disturbance_fmu_bytes(samples: np.ndarray, step: float) -> bytes:
    """The source FMU playing ``samples`` (d_0 .. d_N) at step ``step``, validated."""
    samples = np.asarray(samples, dtype=float)
    if samples.size == 0 or not np.all(np.isfinite(samples)):
        raise BuildError("disturbance source: the record is empty or not finite")
    csv = samples_csv(samples)
    guid = _guid(csv, step)
    with tempfile.TemporaryDirectory(prefix="vco-dist-fmu-") as tmp:
        root = Path(tmp) / "fmu"
        sources = root / "sources"
        sources.mkdir(parents=True)
        for name in ("dist_fmi2.c", UNSUPPORTED_FMI2):
            shutil.copy2(C_DIR / name, sources / name)
        for header in sorted(FMI2_HEADERS.glob("fmi2*.h")):
            shutil.copy2(header, sources / header.name)
        (sources / "dist_config.h").write_text(
            "/* Written by vco-cosim export: the record's step (exact), rows and GUID. */\n"
            f"#define VCO_DIST_H {float(step).hex()}\n"
            f"#define VCO_DIST_RTOL {STEP_RTOL!r}\n"
            f"#define VCO_DIST_ROWS {samples.size}L\n"
            f'#define VCO_DIST_GUID "{guid}"\n'
        )
        (root / "resources").mkdir()
        (root / "resources" / CSV_NAME).write_text(csv)
        md = model_description(guid, step, samples.size)
        (root / "modelDescription.xml").write_text(md, encoding="utf-8")
        lib_dir = root / "binaries" / "linux64"
        run_gcc(sources, ["dist_fmi2.c"], lib_dir / f"{MODEL_IDENTIFIER}.so", "disturbance FMU")
        data = _zip_folder(root)
        check_fmu(data, Path(tmp) / "disturbance.fmu", "disturbance FMU")
    return data
