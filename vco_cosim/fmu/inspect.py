"""Open any FMU (ours or a vendor's) and describe it well enough to write a port map.

`open_fmu_description` is the one gate every FMU passes before the project uses it: it
checks that the file is a zip, holds a modelDescription.xml, is FMI 2.0 or 3.0 and carries
a binary for this platform, and raises :class:`FmuError` naming the file and the problem.
"""

from __future__ import annotations

import platform
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmpy import read_model_description
from fmpy.model_description import ModelDescription

from vco_cosim.errors import FmuError
from vco_cosim.tomlfile import file_problem


def platform_folder() -> str:
    """The FMI 2.0 binaries folder for this machine (``linux64`` here)."""
    bits = "64" if sys.maxsize > 2**32 else "32"
    system = {"Linux": "linux", "Darwin": "darwin", "Windows": "win"}.get(platform.system())
    if system is None:
        raise FmuError(f"unsupported platform {platform.system()!r}")
    return f"{system}{bits}"


def platform_folder3() -> str:
    """The FMI 3.0 binaries folder for this machine (``x86_64-linux`` here)."""
    from fmpy import platform_tuple

    return platform_tuple


def _fmi_version(path: Path, archive: zipfile.ZipFile) -> str:
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    except ET.ParseError as exc:
        raise FmuError(f"{path}: modelDescription.xml is not valid XML ({exc})") from None
    return root.get("fmiVersion", "")


def _check_archive(path: Path) -> None:
    problem = file_problem(path)
    if path.is_dir():
        problem += " (an FMU is the zip archive, not its unpacked folder)"
    if problem:
        raise FmuError(f"{path}: {problem}")
    if not zipfile.is_zipfile(path):
        raise FmuError(f"{path}: not an FMU (not a zip archive)")
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
        if "modelDescription.xml" not in names:
            raise FmuError(f"{path}: not an FMU (no modelDescription.xml in the archive)")
        version = _fmi_version(path, archive)
        if version != "2.0" and not version.startswith("3."):
            label = f"FMI {version}" if version else "an unknown FMI version"
            raise FmuError(f"{path}: {label} FMU; vco-cosim supports FMI 2.0 and 3.0")
        folder = platform_folder() if version == "2.0" else platform_folder3()
        if not any(n.startswith(f"binaries/{folder}/") and not n.endswith("/") for n in names):
            has_sources = any(n.startswith("sources/") for n in names)
            hint = " (it has sources/: rebuild with `python -m fmpy.cli compile`)" * has_sources
            raise FmuError(f"{path}: no binary for {folder} in binaries/{folder}/{hint}")


def open_fmu_description(path: str | Path) -> ModelDescription:
    """Validate the archive and return fmpy's parsed model description."""
    path = Path(path)
    _check_archive(path)
    try:
        return read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises plain Exceptions with a message
        raise FmuError(f"{path}: cannot read modelDescription.xml ({exc})") from None


@dataclass(frozen=True)
class VariableInfo:
    """One scalar variable as a port map needs it."""

    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    start: str | None
    unit: str | None
    description: str | None
    #: FMI 3.0 array dimensions: sizes, or a structural parameter's name if unknown
    dimensions: list[int | str] | None = None
    #: start value as a number (bool for Boolean, list for an array) where it parses
    start_value: Any = None


def variables(md: ModelDescription) -> list[VariableInfo]:
    """All model variables in modelDescription order."""
    from vco_cosim.cosim.slaves_fmi3 import dimension_labels

    by_vr = {int(v.valueReference): v for v in md.modelVariables}
    out = []
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        dims = dimension_labels(v, by_vr) if getattr(v, "dimensions", None) else None
        dimensions = [int(d) if d.isdigit() else d for d in dims] if dims else None
        out.append(
            VariableInfo(
                name=v.name,
                value_reference=int(v.valueReference),
                type=v.type,
                causality=v.causality,
                variability=v.variability,
                start=None if v.start is None else str(v.start),
                unit=unit,
                description=v.description,
                dimensions=dimensions,
                start_value=typed_start(v.type, v.start, dimensions),
            )
        )
    return out


def typed_start(type_: str, start: Any, dimensions: list[int | str] | None) -> Any:
    """The start value as JSON wants it: numbers as numbers, an array as (nested) lists."""
    if start is None:
        return None
    words = str(start).split()
    if type_ in ("String", "Binary") or not words:
        return str(start)
    try:
        if type_ == "Boolean":
            values: list[Any] = [w in ("true", "1") for w in words]
        elif type_.startswith(("Float", "Real")):
            values = [float(w) for w in words]
        else:
            values = [int(w) for w in words]
    except ValueError:
        return str(start)
    if not dimensions:
        return values[0] if len(values) == 1 else values
    return _nest(values, dimensions)


def _nest(values: list[Any], dimensions: list[int | str]) -> list[Any]:
    sizes = [d for d in dimensions if isinstance(d, int)]
    if len(sizes) != len(dimensions) or len(values) != _product(sizes) or len(sizes) < 2:
        return values
    inner = _product(sizes[1:])
    return [_nest(values[i : i + inner], sizes[1:]) for i in range(0, len(values), inner)]


def _product(sizes: list[int]) -> int:
    out = 1
    for n in sizes:
        out *= n
    return out


def number_of_states(md: ModelDescription) -> int:
    """Continuous states: derivatives, FMI 3.0 arrays counted by their size."""
    from vco_cosim.cosim.slaves_fmi3 import shape_of

    by_vr = {int(v.valueReference): v for v in md.modelVariables}
    total = 0
    for d in md.derivatives:
        try:
            shape = shape_of(d.variable, by_vr) if getattr(d.variable, "dimensions", None) else ()
        except FmuError:
            shape = ()
        total += _product(list(shape))
    return total


def fmi_types(md: ModelDescription) -> list[str]:
    types = []
    if md.coSimulation is not None:
        types.append("CoSimulation")
    if md.modelExchange is not None:
        types.append("ModelExchange")
    return types


def describe(path: str | Path) -> dict[str, Any]:
    """A JSON-friendly description: identity, FMI types, default experiment, variables."""
    md = open_fmu_description(path)
    if md.coSimulation is None and md.modelExchange is None:
        raise FmuError(
            f"{path}: no Co-Simulation or Model Exchange interface (Scheduled Execution "
            "only); vco-cosim cannot run it as a structure"
        )
    experiment = md.defaultExperiment
    cs = md.coSimulation
    return {
        "path": str(path),
        "model_name": md.modelName,
        "fmi_version": md.fmiVersion,
        "generation_tool": md.generationTool,
        "description": md.description,
        "fmi_types": fmi_types(md),
        "fixed_internal_step": getattr(cs, "fixedInternalStepSize", None) if cs else None,
        "can_interpolate_inputs": bool(cs.canInterpolateInputs) if cs else False,
        "number_of_states": number_of_states(md),
        "default_experiment": None
        if experiment is None
        else {
            "start_time": experiment.startTime,
            "stop_time": experiment.stopTime,
            "step_size": experiment.stepSize,
            "tolerance": experiment.tolerance,
        },
        "variables": [vars(v) for v in variables(md)],
    }


_CAUSALITY_ORDER = ("input", "output", "parameter", "calculatedParameter", "local", "independent")


def format_description(info: dict[str, Any]) -> str:
    """Human-readable text: inputs and outputs first (what a port map binds), then the rest."""
    lines = [
        f"FMU            {info['path']}",
        f"model          {info['model_name']}  (FMI {info['fmi_version']}, "
        f"{info['generation_tool'] or 'unknown tool'})",
        f"interfaces     {', '.join(info['fmi_types'])}"
        + ("  [CS interpolates inputs]" if info["can_interpolate_inputs"] else ""),
        f"states         {info['number_of_states']}",
    ]
    exp = info["default_experiment"]
    if exp:
        lines.append(
            "experiment     " + ", ".join(f"{k}={v}" for k, v in exp.items() if v is not None)
        )
    by_causality: dict[str, list[dict[str, Any]]] = {}
    for v in info["variables"]:
        by_causality.setdefault(v["causality"], []).append(v)
    order = [c for c in _CAUSALITY_ORDER if c in by_causality]
    order += [c for c in by_causality if c not in order]
    for causality in order:
        rows = by_causality[causality]
        lines.append("")
        lines.append(f"{causality} ({len(rows)})")
        width = max(len(r["name"]) + 2 + 4 * len(r.get("dimensions") or ()) for r in rows)
        for r in rows:
            unit = f"[{r['unit']}]" if r["unit"] else ""
            start = f"start={r['start']}" if r["start"] is not None else ""
            dims = r.get("dimensions")
            name = f"{r['name']}[{', '.join(map(str, dims))}]" if dims else r["name"]
            lines.append(
                f"  {name:<{width}}  vr={r['value_reference']:<5} {r['type']:<8}"
                f" {r['variability']:<10} {unit:<8} {start:<16} {r['description'] or ''}".rstrip()
            )
    return "\n".join(lines)
