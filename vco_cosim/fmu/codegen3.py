"""FMI 3.0 sources of a library FMU: ``modelDescription.xml`` (3.0) and the wrapper files.

Shares the model code and value-reference layout of :mod:`vco_cosim.fmu.codegen` (the C
wrapper ``c/vco_fmi3.c`` sits on the same core as ``c/vco_fmi2.c``). FMI 3 additions: the
independent variable ``time`` and, per input ``u``, a Co-Simulation input ``der(u)`` (its
slope over the next doStep; FMI 3 has no fmi2SetRealInputDerivatives).
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

from vco_cosim.fmu import codegen
from vco_cosim.fmu.codegen import FmuSpec, _num, _Var
from vco_cosim.fmu.modelica_ode import ExplicitOde

TEMPLATE_VERSION = "vco-fmi3-5"
PLATFORM = "x86_64-linux"
OWN_C_FILES = ("vco_fmi3.c", "vco_core.c", "vco_core.h", "exact_step.c", "exact_step.h")
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
WRAPPER_FILES = OWN_C_FILES + FMI3_HEADERS
SOURCE_FILES = ("vco_fmi3.c", "vco_core.c", "exact_step.c")  # + codegen.CASADI_SOURCE: included
_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def variables3(ode: ExplicitOde) -> list[tuple[int, _Var]]:
    """(value reference, variable) of every FMI 3 variable, in value-reference order."""
    base = codegen.variables(ode)
    out = list(enumerate(base))
    vr = len(base)
    out.append((vr, _Var("time", "independent", "continuous", None, description="time")))
    first_input = 2 * len(ode.states)
    for i, u in enumerate(ode.inputs):
        var = _Var(
            f"der({u.name})",
            "input",
            "continuous",
            None,
            start=0.0,
            derivative=first_input + i + 1,  # 1-based like FMI 2; converted below
            description=f"slope of {u.name} over the next doStep (reset to 0 after it)",
        )
        out.append((vr + 1 + i, var))
    return out


def _var_xml(vr: int, var: _Var) -> str:
    tag = _TYPES[var.type]
    attrs = f'name={quoteattr(var.name)} valueReference="{vr}"'
    if var.description:
        attrs += f" description={quoteattr(var.description)}"
    attrs += f' causality="{var.causality}" variability="{var.variability}"'
    if var.initial:
        attrs += f' initial="{var.initial}"'
    if tag == "Float64":
        if var.unit:
            attrs += f" unit={quoteattr(var.unit)}"
        if var.nominal is not None:
            attrs += f' nominal="{_num(var.nominal)}"'
        if var.derivative is not None:
            attrs += f' derivative="{var.derivative - 1}"'
        if var.start is not None:
            attrs += f' start="{_num(var.start)}"'
    elif tag == "Int32":
        attrs += f' start="{int(var.start)}"'
    else:
        attrs += f' start="{"true" if var.start else "false"}"'
    return f"    <{tag} {attrs}/>\n"


def _structure_xml(ode: ExplicitOde) -> str:
    """ModelStructure with value references (FMI 2 indices are VR + 1)."""
    ms = codegen.model_structure(ode)
    rows = []
    for tag, key in (
        ("Output", "Outputs"),
        ("ContinuousStateDerivative", "Derivatives"),
        ("InitialUnknown", "InitialUnknowns"),
    ):
        for index, deps in ms[key]:
            dep = " ".join(str(d - 1) for d in deps)
            rows.append(f'    <{tag} valueReference="{index - 1}" dependencies="{dep}"/>\n')
    return "".join(rows)


def model_description3(
    ode: ExplicitOde, spec: FmuSpec, token: str, tools: dict[str, str], timestamp: str
) -> str:
    """The FMI 3.0 modelDescription.xml text."""
    ident = spec.model_identifier
    varlist = variables3(ode)
    units = sorted({v.unit for _, v in varlist if v.unit})
    desc = (
        f"{spec.description or ode.description or ode.class_name}. "
        f"Modelica class {ode.class_name}, built by vco-cosim build-fmus (FMI 3.0). "
        f"Co-Simulation: {codegen._stepping_text(spec)}; inputs held over the step, or "
        f"linear with the slope set through their der(u) inputs. Model Exchange: explicit "
        f"ODE, no events."
    )
    tool = (
        f"vco-cosim build-fmus {TEMPLATE_VERSION} (pymoca {tools.get('pymoca', '?')}, "
        f"CasADi {tools.get('casadi', '?')})"
    )
    caps = (
        'canGetAndSetFMUState="true" canSerializeFMUState="true" '
        'providesDirectionalDerivatives="true"'
    )
    parts = [
        '<?xml version="1.0" encoding="UTF-8"?>\n',
        "<fmiModelDescription\n",
        '  fmiVersion="3.0"\n',
        f"  modelName={quoteattr(ode.class_name)}\n",
        f'  instantiationToken="{token}"\n',
        f"  description={quoteattr(desc)}\n",
        f"  generationTool={quoteattr(tool)}\n",
        f'  generationDateAndTime="{timestamp}"\n',
        '  variableNamingConvention="structured">\n',
        f'  <ModelExchange modelIdentifier="{ident}" {caps}/>\n',
        f'  <CoSimulation modelIdentifier="{ident}" '
        f'canHandleVariableCommunicationStepSize="true" {caps}/>\n',
    ]
    if units:
        parts.append("  <UnitDefinitions>\n")
        parts += [f"    <Unit name={quoteattr(u)}/>\n" for u in units]
        parts.append("  </UnitDefinitions>\n")
    parts += [
        "  <LogCategories>\n",
        '    <Category name="logStatusError" description="Errors"/>\n',
        '    <Category name="logAll" description="Everything"/>\n',
        "  </LogCategories>\n",
        f'  <DefaultExperiment startTime="0.0" stopTime="{_num(spec.stop_time)}" '
        f'stepSize="{_num(spec.step_size)}"/>\n',
        "  <ModelVariables>\n",
    ]
    parts += [_var_xml(vr, var) for vr, var in varlist]
    parts += ["  </ModelVariables>\n  <ModelStructure>\n", _structure_xml(ode)]
    parts.append("  </ModelStructure>\n</fmiModelDescription>\n")
    return "".join(parts)


def write_sources3(
    ode: ExplicitOde, spec: FmuSpec, folder: Path, tools: dict[str, str]
) -> tuple[str, str]:
    """Write ``sources/*`` (FMI 3) into ``folder``; return (token, modelDescription text)."""
    folder.mkdir(parents=True, exist_ok=True)
    codegen.write_casadi(ode, spec.model_identifier, folder)
    for name in WRAPPER_FILES:
        (folder / name).write_bytes((codegen.C_DIR / name).read_bytes())
    placeholder = "{00000000-0000-0000-0000-000000000000}"
    token = codegen.content_guid(
        TEMPLATE_VERSION,
        model_description3(ode, spec, placeholder, tools, ""),
        (folder / codegen.CASADI_SOURCE).read_text(encoding="utf-8"),
        *((folder / name).read_text(encoding="utf-8") for name in OWN_C_FILES),
        _num(spec.max_step),
        spec.stepping,
    )
    codegen.write_model_header(ode, spec, token, folder)
    return token, model_description3(ode, spec, token, tools, codegen.utc_timestamp())


__all__ = ["PLATFORM", "SOURCE_FILES", "model_description3", "variables3", "write_sources3"]
