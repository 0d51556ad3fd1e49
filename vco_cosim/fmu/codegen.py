"""Explicit ODE -> FMU sources: CasADi C code, ``model.h`` and ``modelDescription.xml``.

Value references are 0..n-1 in modelDescription order: the Real variables
``[x | der(x) | u | z | p | pc]`` (states, derivatives, inputs, algebraic variables and
outputs, free parameters, calculated parameters), then the Integer and Boolean constants
(structural parameters). The C wrapper (``c/vco_fmi2.c``) relies on this layout.
"""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from xml.sax.saxutils import quoteattr

import casadi as ca

from vco_cosim.fmu.modelica_ode import ExplicitOde

#: Version of the C wrapper and of the code layout; part of every FMU's source hash.
TEMPLATE_VERSION = "vco-fmi2-6"

C_DIR = Path(__file__).with_name("c")
#: the project's own C sources of the wrapper (hashed into every FMU's identity)
OWN_C_FILES = ("vco_fmi2.c", "vco_core.c", "vco_core.h", "exact_step.c", "exact_step.h")
FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
WRAPPER_FILES = OWN_C_FILES + FMI2_HEADERS
#: compiled (listed in <SourceFiles>); vco_core.c includes the generated model code, which
#: is shipped as CASADI_SOURCE, not a .c, so that an importer compiling every .c of
#: sources/ gets each symbol once
SOURCE_FILES = ("vco_fmi2.c", "vco_core.c", "exact_step.c")
CASADI_SOURCE = "model_casadi.inc"
#: CS doStep integrators: exact discretisation (LTI models only) or RK4 substeps
STEPPINGS = ("exact", "rk4")


@dataclass
class FmuSpec:
    """What the build manifest says about one FMU besides its Modelica class."""

    name: str
    model_identifier: str
    description: str
    max_step: float = 1e-5
    stop_time: float = 1.0
    step_size: float = 5e-5
    stepping: str = "rk4"


def model_identifier(name: str) -> str:
    """A C identifier for the FMU (``sdof``, ``plate_s4``)."""
    ident = re.sub(r"\W", "_", name)
    return ident if re.match(r"[A-Za-z_]", ident) else f"m_{ident}"


def is_linear_time_invariant(ode: ExplicitOde) -> bool:
    """True when der(x) = A x + B u + c with A, B, c free of t, x and u (parameters only).

    Proven symbolically: der(x) does not depend on t, and its Jacobian with respect to
    (x, u) depends on none of t, x, u (so f is affine in (x, u) for every parameter value).
    """
    xu = ca.vertcat(ode.x, ode.u)
    if ode.xdot.numel() == 0:
        return True
    if ca.depends_on(ode.xdot, ode.t):
        return False
    jac = ca.jacobian(ode.xdot, xu)
    return not ca.depends_on(jac, ca.vertcat(ode.t, xu))


def _num(value: float) -> str:
    return repr(float(value))


def _c_array(ctype: str, name: str, values: list, fmt) -> str:
    items = [fmt(v) for v in values] or [fmt(0)]
    return f"static const {ctype} {name}[{len(items)}] = {{{', '.join(items)}}};\n"


def time_split(ode: ExplicitOde, prefix: str = "") -> tuple[ca.Function, ...]:
    """The model split at its time part: ``tq``: q = g(t, p), the largest subexpressions
    of der(x), z and pc free of x and u (a time-varying mass or stiffness, parameter-only
    terms); ``rhsq``: der(x) = f(t, x, u, p, q); ``odeq``: (der(x), z, pc) likewise;
    ``zq``: z alone (an output read after a step or a set needs no der(x)).

    The same SX operations on the same operands, so ``rhsq(t, x, u, p, tq(t, p))`` is
    ``rhs(t, x, u, p)`` bit for bit (and ``odeq`` is ``ode``). The C core evaluates ``tq``
    once per distinct time: 2 per RK4 substep instead of 4, and not again for the
    outputs at the end of a step.
    """
    t, x, u, p = ode.t, ode.x, ode.u, ode.p
    exprs, symbols, parts = ca.extract_parametric([ode.xdot, ode.z, ode.pc], ca.vertcat(t, p))
    q_sym, q_val = ca.vertcat(*symbols), ca.vertcat(*parts)
    if not symbols:
        q_sym = q_val = ca.SX(0, 1)
    return (
        ca.Function(prefix + "tq", [t, p], [q_val]),
        ca.Function(prefix + "rhsq", [t, x, u, p, q_sym], [exprs[0]]),
        ca.Function(prefix + "odeq", [t, x, u, p, q_sym], exprs),
        ca.Function(prefix + "zq", [t, x, u, p, q_sym], [exprs[1]]),
    )


def write_casadi(ode: ExplicitOde, ident: str, folder: Path) -> list[Path]:
    """Generate ``model_casadi.inc``/``.h`` (CASADI_SOURCE, included by vco_core.c) with
    functions ``<ident>_rhs/_ode/_fwd/_start`` and the time split
    ``<ident>_tq/_rhsq/_odeq/_zq`` (:func:`time_split`)."""
    cg = ca.CodeGenerator("model_casadi.c", {"with_header": True, "with_export": False})
    for fun in ode.functions(prefix=f"{ident}_").values():
        cg.add(fun)
    for fun in time_split(ode, prefix=f"{ident}_"):
        cg.add(fun)
    cg.generate(str(folder) + "/")
    source = (folder / "model_casadi.c").replace(folder / CASADI_SOURCE)
    return [source, folder / "model_casadi.h"]


def write_model_header(ode: ExplicitOde, spec: FmuSpec, guid: str, folder: Path) -> Path:
    """``model.h``: sizes, GUID, RK4 max_step, start values and nominals for the wrapper."""
    ident = spec.model_identifier
    nx, nu, nz = len(ode.states), len(ode.inputs), len(ode.algebraics)
    npar, npc = len(ode.parameters), len(ode.calculated)
    starts = (
        [v.start or 0.0 for v in ode.states]
        + [0.0] * nx
        + [v.start or 0.0 for v in ode.inputs]
        + [0.0] * nz
        + [v.start for v in ode.parameters]
        + [0.0] * npc
    )
    nominals = [v.nominal or 1.0 for v in ode.states]
    lines = [
        f"/* Generated by vco-cosim build-fmus ({TEMPLATE_VERSION}) for {ode.class_name}. */\n",
        "#ifndef VCO_MODEL_H\n#define VCO_MODEL_H\n\n",
        '#include "model_casadi.h"\n\n',
        f'#define VCO_MODEL_IDENTIFIER "{ident}"\n',
        f'#define VCO_GUID "{guid}"\n',
        f"#define VCO_NX {nx}\n#define VCO_NU {nu}\n#define VCO_NZ {nz}\n",
        f"#define VCO_NP {npar}\n#define VCO_NPC {npc}\n",
        "/* size of the time part q = g(t, p) of der(x), z, pc (codegen.time_split) */\n",
        f"#define VCO_NQ {time_split(ode)[0].numel_out(0)}\n",
        f"#define VCO_NI {len(ode.integer_constants)}\n",
        f"#define VCO_NB {len(ode.boolean_constants)}\n",
        "/* largest internal RK4 step of fmi2DoStep [s] (VCO_STEPPING_EXACT 0) */\n",
        f"#define VCO_MAX_STEP {_num(spec.max_step)}\n",
        "/* 1: fmi2DoStep by the exact discretisation of the LTI model (exact_step.h) */\n",
        f"#define VCO_STEPPING_EXACT {int(spec.stepping == 'exact')}\n\n",
    ]
    for key in ("rhs", "ode", "fwd", "start", "tq", "rhsq", "odeq", "zq"):
        lines.append(f"#define VCO_{key.upper()} {ident}_{key}\n")
        lines.append(f"#define VCO_{key.upper()}_WORK {ident}_{key}_work\n")
    lines.append("\n")
    lines.append(_c_array("double", "VCO_REAL_START", starts, _num))
    lines.append(_c_array("double", "VCO_X_NOMINAL", nominals, _num))
    lines.append(_c_array("int", "VCO_INT_VALUES", [v for _, v in ode.integer_constants], str))
    lines.append(
        _c_array("int", "VCO_BOOL_VALUES", [int(v) for _, v in ode.boolean_constants], str)
    )
    lines.append("\n#endif\n")
    path = folder / "model.h"
    path.write_text("".join(lines), encoding="utf-8")
    return path


# --------------------------------------------------------------------------------------------
# modelDescription.xml


@dataclass
class _Var:
    name: str
    causality: str
    variability: str
    initial: str | None
    type: str = "Real"
    start: float | int | bool | None = None
    nominal: float | None = None
    unit: str | None = None
    derivative: int | None = None
    description: str = ""


def variables(ode: ExplicitOde) -> list[_Var]:
    """Model variables in value-reference order (index = value reference)."""
    out: list[_Var] = []
    for v in ode.states:
        out.append(
            _Var(
                v.name,
                "output" if v.is_output else "local",
                "continuous",
                "exact",
                start=v.start or 0.0,
                nominal=v.nominal,
                unit=v.unit,
                description=v.description,
            )
        )
    for i, v in enumerate(ode.states):
        out.append(
            _Var(
                f"der({v.name})",
                "local",
                "continuous",
                "calculated",
                derivative=i + 1,
                description=f"der({v.name})",
            )
        )
    for v in ode.inputs:
        out.append(
            _Var(
                v.name,
                "input",
                "continuous",
                None,
                start=v.start or 0.0,
                unit=v.unit,
                description=v.description,
            )
        )
    for v in ode.algebraics:
        out.append(
            _Var(
                v.name,
                "output" if v.is_output else "local",
                "continuous",
                "calculated",
                unit=v.unit,
                description=v.description,
            )
        )
    for v in ode.parameters:
        out.append(
            _Var(
                v.name,
                "parameter",
                "fixed",
                "exact",
                start=v.start,
                unit=v.unit,
                description=v.description,
            )
        )
    for v in ode.calculated:
        out.append(
            _Var(
                v.name,
                "calculatedParameter",
                "fixed",
                "calculated",
                unit=v.unit,
                description=v.description,
            )
        )
    constants = [(v, value, "Integer") for v, value in ode.integer_constants]
    constants += [(v, value, "Boolean") for v, value in ode.boolean_constants]
    for v, value, type_ in constants:
        desc = v.description or "structural parameter"
        out.append(_Var(v.name, "local", "constant", "exact", type_, value, description=desc))
    return out


def _deps(expr: ca.SX, wrt: ca.SX, index_of: list[int]) -> list[list[int]]:
    """Per row of ``expr``: sorted 1-based model-variable indices it structurally depends on."""
    if expr.numel() == 0:
        return []
    if wrt.numel() == 0:
        return [[] for _ in range(expr.numel())]
    sp = ca.jacobian(expr, wrt).sparsity()
    rows, cols = sp.get_triplet()
    out: list[set[int]] = [set() for _ in range(expr.numel())]
    for r, c in zip(rows, cols, strict=True):
        out[r].add(index_of[c])
    return [sorted(s) for s in out]


def model_structure(ode: ExplicitOde) -> dict[str, list[tuple[int, list[int]]]]:
    """``Outputs``, ``Derivatives`` and ``InitialUnknowns`` as (index, dependencies), 1-based."""
    nx, nu, nz, npar = len(ode.states), len(ode.inputs), len(ode.algebraics), len(ode.parameters)
    i_x = [1 + i for i in range(nx)]
    i_dx = [1 + nx + i for i in range(nx)]
    i_u = [1 + 2 * nx + i for i in range(nu)]
    i_z = [1 + 2 * nx + nu + i for i in range(nz)]
    i_p = [1 + 2 * nx + nu + nz + i for i in range(npar)]
    i_pc = [1 + 2 * nx + nu + nz + npar + i for i in range(len(ode.calculated))]
    xu = ca.vertcat(ode.x, ode.u)
    xup = ca.vertcat(ode.x, ode.u, ode.p)
    d_xdot = _deps(ode.xdot, xu, i_x + i_u)
    d_z = _deps(ode.z, xu, i_x + i_u)
    outputs = []
    for kind, i in ode.outputs:
        outputs.append((i_x[i], [i_x[i]]) if kind == "x" else (i_z[i], d_z[i]))
    outputs.sort()
    derivatives = [(i_dx[i], d_xdot[i]) for i in range(nx)]
    init_xdot = _deps(ode.xdot, xup, i_x + i_u + i_p)
    init_z = _deps(ode.z, xup, i_x + i_u + i_p)
    init_pc = _deps(ode.pc, ode.p, i_p)
    initial = [(i_dx[i], init_xdot[i]) for i in range(nx)]
    initial += [(i_z[i], init_z[i]) for kind, i in ode.outputs if kind == "z"]
    initial += [(i_pc[i], init_pc[i]) for i in range(len(ode.calculated))]
    initial.sort()
    return {"Outputs": outputs, "Derivatives": derivatives, "InitialUnknowns": initial}


def _var_xml(vr: int, var: _Var) -> str:
    attrs = f'name={quoteattr(var.name)} valueReference="{vr}"'
    if var.description:
        attrs += f" description={quoteattr(var.description)}"
    attrs += f' causality="{var.causality}" variability="{var.variability}"'
    if var.initial:
        attrs += f' initial="{var.initial}"'
    inner = ""
    if var.type == "Real":
        if var.unit:
            inner += f" unit={quoteattr(var.unit)}"
        if var.nominal is not None:
            inner += f' nominal="{_num(var.nominal)}"'
        if var.derivative is not None:
            inner += f' derivative="{var.derivative}"'
        if var.start is not None:
            inner += f' start="{_num(var.start)}"'
    elif var.type == "Integer":
        inner += f' start="{int(var.start)}"'
    else:
        inner += f' start="{"true" if var.start else "false"}"'
    return f"    <ScalarVariable {attrs}>\n      <{var.type}{inner}/>\n    </ScalarVariable>\n"


def _unknowns_xml(tag: str, items: list[tuple[int, list[int]]]) -> str:
    if not items:
        return ""
    rows = []
    for index, deps in items:
        dep = " ".join(str(d) for d in deps)
        rows.append(f'      <Unknown index="{index}" dependencies="{dep}"/>\n')
    return f"    <{tag}>\n{''.join(rows)}    </{tag}>\n"


def _stepping_text(spec: FmuSpec) -> str:
    if spec.stepping == "exact":
        return (
            "stepping = exact: exact discretisation of the linear time-invariant ODE "
            "(zero-/first-order hold, augmented matrix exponential cached per step size)"
        )
    return (
        f"stepping = rk4: classical RK4 in ceil(h/max_step) equal substeps, "
        f"max_step = {spec.max_step:g} s"
    )


def model_description(
    ode: ExplicitOde, spec: FmuSpec, guid: str, tools: dict[str, str], timestamp: str
) -> str:
    """The FMI 2.0 modelDescription.xml text."""
    ident = spec.model_identifier
    varlist = variables(ode)
    units = sorted({v.unit for v in varlist if v.unit})
    desc = (
        f"{spec.description or ode.description or ode.class_name}. "
        f"Modelica class {ode.class_name}, built by vco-cosim build-fmus. "
        f"Co-Simulation: {_stepping_text(spec)}; inputs held over the step, or linear with "
        f"the slope set by fmi2SetRealInputDerivatives (order 1). Model Exchange: explicit "
        f"ODE, no events."
    )
    tool = (
        f"vco-cosim build-fmus {TEMPLATE_VERSION} (pymoca {tools.get('pymoca', '?')}, "
        f"CasADi {tools.get('casadi', '?')})"
    )
    sources = "".join(f'        <File name="{f}"/>\n' for f in SOURCE_FILES)
    caps = (
        'canGetAndSetFMUstate="true" canSerializeFMUstate="true" '
        'providesDirectionalDerivative="true"'
    )
    parts = [
        '<?xml version="1.0" encoding="UTF-8"?>\n',
        "<fmiModelDescription\n",
        '  fmiVersion="2.0"\n',
        f"  modelName={quoteattr(ode.class_name)}\n",
        f'  guid="{guid}"\n',
        f"  description={quoteattr(desc)}\n",
        f"  generationTool={quoteattr(tool)}\n",
        f'  generationDateAndTime="{timestamp}"\n',
        '  variableNamingConvention="structured"\n',
        '  numberOfEventIndicators="0">\n',
        f'  <ModelExchange modelIdentifier="{ident}" {caps}>\n',
        f"    <SourceFiles>\n{sources}    </SourceFiles>\n",
        "  </ModelExchange>\n",
        f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="true"'
        f' canInterpolateInputs="true" maxOutputDerivativeOrder="0" {caps}>\n',
        f"    <SourceFiles>\n{sources}    </SourceFiles>\n",
        "  </CoSimulation>\n",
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
    for vr, var in enumerate(varlist):
        parts.append(f"    <!-- {vr + 1} -->\n" + _var_xml(vr, var))
    parts.append("  </ModelVariables>\n  <ModelStructure>\n")
    ms = model_structure(ode)
    for tag in ("Outputs", "Derivatives", "InitialUnknowns"):
        parts.append(_unknowns_xml(tag, ms[tag]))
    parts.append("  </ModelStructure>\n</fmiModelDescription>\n")
    return "".join(parts)


def content_guid(*texts: str) -> str:
    """A GUID derived from the model content (reproducible builds)."""
    h = hashlib.sha256()
    for text in texts:
        h.update(text.encode("utf-8"))
        h.update(b"\0")
    d = h.hexdigest()
    return f"{{{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}}}"


def utc_timestamp() -> str:
    """Now, or ``SOURCE_DATE_EPOCH`` when set (byte-identical rebuilds), as FMI wants it."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "")
    when = datetime.fromtimestamp(int(epoch), UTC) if epoch.isdigit() else datetime.now(UTC)
    return when.replace(microsecond=0).strftime("%Y-%m-%dT%H:%M:%SZ")


def write_sources(
    ode: ExplicitOde, spec: FmuSpec, folder: Path, tools: dict[str, str]
) -> tuple[str, str]:
    """Write ``sources/*`` into ``folder`` and return ``(guid, modelDescription text)``."""
    folder.mkdir(parents=True, exist_ok=True)
    write_casadi(ode, spec.model_identifier, folder)
    for name in WRAPPER_FILES:
        (folder / name).write_bytes((C_DIR / name).read_bytes())
    placeholder = "{00000000-0000-0000-0000-000000000000}"
    md_template = model_description(ode, spec, placeholder, tools, "")
    guid = content_guid(
        TEMPLATE_VERSION,
        md_template,
        (folder / CASADI_SOURCE).read_text(encoding="utf-8"),
        *((folder / name).read_text(encoding="utf-8") for name in OWN_C_FILES),
        _num(spec.max_step),
        spec.stepping,
    )
    write_model_header(ode, spec, guid, folder)
    md = model_description(ode, spec, guid, tools, utc_timestamp())
    return guid, md


__all__ = [
    "FmuSpec",
    "TEMPLATE_VERSION",
    "model_description",
    "model_identifier",
    "model_structure",
    "is_linear_time_invariant",
    "variables",
    "write_sources",
]
