"""Modelica class -> explicit ODE ``xdot = f(t, x, u, p)``, ``z = g(t, x, u, p)``.

pymoca turns the Modelica class into a CasADi DAE residual ``F(t, x, der(x), z, u, p) = 0``.
This module solves that residual for the unknowns ``w = [der(x); z]`` block by block
(block-triangular order of the structural Jacobian ``dF/dw``). Each block must be linear
in its own unknowns; a nonlinear block (an algebraic loop or a nonlinear implicit equation)
and a structurally singular system (a high-index DAE: pymoca does no index reduction) are
rejected with a :class:`BuildError` naming the model, the file and the problem.

Supported: ``Real`` states, inputs, outputs and algebraic variables (scalars and arrays),
``for`` equations, ``extends``, parameters (free ones become settable FMU parameters,
parameters bound to expressions of other parameters become calculated parameters),
``Integer``/``Boolean`` parameters (structural: substituted, exposed as constants), and
``if``-expressions evaluated without event detection (like ``noEvent``).
``noEvent(e)`` is accepted (as ``e``). Rejected: ``when``/``if``-equations, ``algorithm``
sections, ``initial equation``, discrete or non-``Real`` variables, ``delay``, event
operators (``pre``, ``edge``, ``change``, ``sample``, ``reinit``, ``initial()``,
``terminal()``).
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from vco_cosim.errors import BuildError

#: Calls that need event handling (none is supported: the FMUs have no event indicators).
EVENT_OPERATORS = ("pre", "edge", "change", "sample", "reinit", "initial", "terminal", "delay")

_ODE_OPTIONS: dict[str, Any] = {"check_balanced": False}


def _pymoca_compat() -> None:
    """pymoca 0.12 maps Modelica ``/`` to ``MX.__div__``, which CasADi >= 3.7 no longer has
    (Python 3 uses ``__truediv__``); without this alias every ``a / b`` fails to translate."""
    if not hasattr(ca.MX, "__div__"):
        ca.MX.__div__ = ca.MX.__truediv__


@dataclass
class ScalarVar:
    """One scalar of the flat model, as the FMU exposes it."""

    name: str
    start: float | None = None
    nominal: float | None = None
    unit: str | None = None
    description: str = ""
    is_output: bool = False
    min: float | None = None
    max: float | None = None


@dataclass
class ExplicitOde:
    """The explicit ODE of one Modelica class, as CasADi SX expressions.

    ``xdot``, ``z`` depend on ``t, x, u, p``; ``pc`` (calculated parameters) and ``x0``
    (state start values) on ``p`` only.
    """

    class_name: str
    description: str
    t: ca.SX
    x: ca.SX
    u: ca.SX
    p: ca.SX
    xdot: ca.SX
    z: ca.SX
    pc: ca.SX
    x0: ca.SX
    states: list[ScalarVar] = field(default_factory=list)
    inputs: list[ScalarVar] = field(default_factory=list)
    algebraics: list[ScalarVar] = field(default_factory=list)
    parameters: list[ScalarVar] = field(default_factory=list)
    calculated: list[ScalarVar] = field(default_factory=list)
    integer_constants: list[tuple[ScalarVar, int]] = field(default_factory=list)
    boolean_constants: list[tuple[ScalarVar, bool]] = field(default_factory=list)

    @property
    def outputs(self) -> list[tuple[str, int]]:
        """``(kind, index)`` of every output: kind ``"x"`` (a state) or ``"z"``."""
        outs = [("x", i) for i, v in enumerate(self.states) if v.is_output]
        return outs + [("z", i) for i, v in enumerate(self.algebraics) if v.is_output]

    def functions(self, prefix: str = "") -> dict[str, ca.Function]:
        """The CasADi functions the FMU's C code is generated from, named ``prefix + key``."""
        t, x, u, p = self.t, self.x, self.u, self.p
        dx = ca.SX.sym("dx", x.numel())
        du = ca.SX.sym("du", u.numel())
        xu = ca.vertcat(x, u)
        dxu = ca.vertcat(dx, du)
        return {
            "rhs": ca.Function(prefix + "rhs", [t, x, u, p], [self.xdot]),
            "ode": ca.Function(prefix + "ode", [t, x, u, p], [self.xdot, self.z, self.pc]),
            "fwd": ca.Function(
                prefix + "fwd",
                [t, x, u, p, dx, du],
                [ca.jtimes(self.xdot, xu, dxu), ca.jtimes(self.z, xu, dxu)],
            ),
            "start": ca.Function(prefix + "start", [p], [self.x0]),
        }


# --------------------------------------------------------------------------------------------
# Parsing


def parse_library(model: str, files: list[Path]) -> Any:
    """Parse every Modelica file into one pymoca tree; a syntax error names its file."""
    logging.getLogger("pymoca").setLevel(logging.ERROR)
    from pymoca import parser

    tree = None
    for path in files:
        try:
            parsed = parser.parse(path.read_text(encoding="utf-8"))
        except Exception as exc:  # ModelicaSyntaxError, NotImplementedError, antlr errors
            kind = "syntax error" if "Syntax" in type(exc).__name__ else "cannot parse"
            raise BuildError(f"model {model}: {path}: {kind}: {_one_line(exc)}") from exc
        if parsed is None:
            raise BuildError(f"model {model}: {path}: syntax error: file could not be parsed")
        if tree is None:
            tree = parsed
        else:
            tree.extend(parsed)
    if tree is None:
        raise BuildError(f"model {model}: no Modelica files found")
    return tree


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 300 else text[:297] + "..."


def _walk(node: Any, seen: set[int] | None = None):
    """Yield every pymoca AST node below ``node`` (lists, dicts and Node attributes)."""
    from pymoca import ast

    seen = set() if seen is None else seen
    stack = [node]
    while stack:
        item = stack.pop()
        if isinstance(item, list | tuple):
            stack.extend(item)
        elif isinstance(item, dict):
            stack.extend(item.values())
        elif isinstance(item, ast.Node) and not isinstance(item, ast.Class | ast.Symbol):
            if id(item) in seen:
                continue
            seen.add(id(item))
            yield item
            stack.extend(v for k, v in vars(item).items() if k != "parent")


def _op_name(node: Any) -> str | None:
    """The operator or called function of an expression node (``"+"``, ``"pre"``)."""
    op = node.operator
    if op is None or isinstance(op, str):
        return op
    return getattr(op, "name", None)


def _strip_noevent(tree: Any) -> None:
    """Rewrite ``noEvent(e)`` as ``e * 1`` in place (pymoca 0.12 does not know noEvent).

    The FMUs never generate events, so ``noEvent`` changes nothing in their semantics."""
    from pymoca import ast

    classes = [tree]
    while classes:
        cls = classes.pop()
        classes.extend(cls.classes.values())
        roots = [cls.equations, cls.initial_equations]
        roots += [sym.value for sym in cls.symbols.values()]
        for node in _walk(roots):
            is_call = isinstance(node, ast.Expression) and _op_name(node) == "noEvent"
            if is_call and len(node.operands) == 1:
                node.operator = "*"
                node.operands = [node.operands[0], ast.Primary(value=1)]


def _check_supported(model: str, where: str, flat: Any) -> None:
    """Reject constructs the explicit-ODE path cannot represent, naming the construct."""
    from pymoca import ast

    def fail(what: str) -> None:
        raise BuildError(f"model {model}: {where}: unsupported construct: {what}")

    if flat.statements or flat.initial_statements:
        fail("algorithm section (only equations are supported)")
    if flat.initial_equations:
        fail("initial equation section (state starts come from start attributes)")
    for node in _walk(flat.equations):
        if isinstance(node, ast.WhenEquation):
            fail("when-equation (events are not supported)")
        if isinstance(node, ast.IfEquation):
            fail("if-equation (use an if-expression; events are not supported)")
        if isinstance(node, ast.Expression) and _op_name(node) in EVENT_OPERATORS:
            fail(f"{_op_name(node)}() (events and delays are not supported)")
    for name, sym in flat.symbols.items():
        prefixes = set(sym.prefixes)
        if "discrete" in prefixes:
            fail(f"discrete variable '{name}' (events are not supported)")
        if prefixes & {"parameter", "constant"}:
            continue
        type_name = getattr(sym.type, "name", str(sym.type))
        if type_name in ("Integer", "Boolean", "String"):
            fail(f"{type_name} variable '{name}' (only Real variables may vary in time)")


def _symbol_info(flat: Any) -> dict[str, dict[str, Any]]:
    info: dict[str, dict[str, Any]] = {}
    for name, sym in flat.symbols.items():
        unit = getattr(sym.unit, "value", sym.unit)
        info[name] = {
            "description": sym.comment or "",
            "unit": unit if isinstance(unit, str) and unit else None,
            "output": "output" in sym.prefixes,
            "array": any(getattr(d, "value", None) is not None for d in sym.dimensions[0]),
        }
    return info


# --------------------------------------------------------------------------------------------
# Variables


def _scalar_names(name: str, shape: tuple[int, int], is_array: bool) -> list[str]:
    """Flat scalar names in CasADi's column-major order: ``q``, ``q[2]``, ``A[1,2]``."""
    n1, n2 = shape
    if n1 * n2 == 1 and not is_array:
        return [name]
    if n2 == 1:
        return [f"{name}[{i + 1}]" for i in range(n1)]
    return [f"{name}[{i + 1},{j + 1}]" for j in range(n2) for i in range(n1)]


def _attr_values(value: Any, n: int) -> list[Any]:
    """An attribute as ``n`` scalars (floats, or SX/MX elements), column-major."""
    if isinstance(value, ca.MX | ca.SX):
        if value.numel() == 1:
            return [value] * n
        return [value[i] for i in range(value.numel())]
    if isinstance(value, ca.DM):
        value = np.array(value)
    arr = np.asarray(value, dtype=object)
    if arr.size == 1:
        return [arr.reshape(-1)[0]] * n
    if arr.ndim == 2:
        arr = arr.reshape(-1, order="F")
    flat = list(arr.reshape(-1))
    if len(flat) != n:
        raise ValueError(f"attribute has {len(flat)} elements, expected {n}")
    return flat


def _as_float(value: Any) -> float | None:
    try:
        out = float(value)
    except (TypeError, ValueError, RuntimeError):
        return None
    return out if math.isfinite(out) else None


# --------------------------------------------------------------------------------------------
# Main entry


def load_ode(model: str, class_name: str, files: list[Path]) -> ExplicitOde:
    """Parse ``files``, flatten ``class_name`` and solve it for an explicit ODE."""
    tree = parse_library(model, files)
    where = _class_file(class_name, files)

    from pymoca.backends.casadi.api import generate_model
    from pymoca.tree._flattening import flatten_class

    _pymoca_compat()
    _strip_noevent(tree)
    try:
        flat = flatten_class(tree, class_name)
    except Exception as exc:
        raise BuildError(
            f"model {model}: {where}: cannot flatten {class_name}: {_one_line(exc)}"
        ) from exc
    _check_supported(model, where, flat)
    info = _symbol_info(flat)
    try:
        dae = generate_model(tree, class_name, dict(_ODE_OPTIONS))
    except Exception as exc:
        raise BuildError(
            f"model {model}: {where}: pymoca cannot translate {class_name}: {_one_line(exc)}"
        ) from exc
    try:
        return _explicit_ode(model, where, class_name, flat.comment or "", dae, info)
    except BuildError:
        raise
    except Exception as exc:
        raise BuildError(f"model {model}: {where}: {_one_line(exc)}") from exc


def _class_file(class_name: str, files: list[Path]) -> str:
    """The file that most likely defines ``class_name`` (for messages)."""
    short = class_name.split(".")[-1]
    for path in files:
        try:
            text = path.read_text(encoding="utf-8")
        except OSError:
            continue
        if re.search(rf"\b(model|block|class)\s+{re.escape(short)}\b", text):
            return str(path)
    return f"{files[0].parent} (no file defines {short})" if files else "?"


def _explicit_ode(
    model: str, where: str, class_name: str, description: str, dae: Any, info: dict
) -> ExplicitOde:
    def fail(problem: str) -> None:
        raise BuildError(f"model {model}: {where}: {problem}")

    if dae.delay_states:
        fail("unsupported construct: delay()")
    for var in dae.alg_states + dae.inputs:
        if var.python_type is not float:
            fail(
                f"unsupported construct: {var.python_type.__name__} variable "
                f"'{var.symbol.name()}' (only Real variables may vary in time)"
            )

    def meta(name: str) -> dict[str, Any]:
        return info.get(name, {"description": "", "unit": None, "output": False, "array": False})

    def names_of(var: Any) -> list[str]:
        name = var.symbol.name()
        return _scalar_names(name, _sh(var), meta(name)["array"])

    # ---- parameters: free (settable) Real, calculated Real, structural Integer/Boolean
    res_fun = dae.dae_residual_function.expand()
    p_mx = ca.veccat(*[v.symbol for v in dae.parameters]) if dae.parameters else ca.MX(0, 1)
    c_mx = ca.veccat(*[v.symbol for v in dae.constants]) if dae.constants else ca.MX(0, 1)
    c_vals = _constant_values(dae)
    free_names: list[ScalarVar] = []
    free_idx: list[int] = []  # positions of the free parameters in pymoca's parameter vector
    dependent: dict[int, ca.MX] = {}  # position -> binding expression of other parameters
    structural: dict[int, float] = {}
    int_consts: list[tuple[ScalarVar, int]] = []
    bool_consts: list[tuple[ScalarVar, bool]] = []
    calc_vars: list[ScalarVar] = []
    calc_idx: list[int] = []
    idx = -1
    for var in dae.parameters:
        names = names_of(var)
        m = meta(var.symbol.name())
        for nm, val in zip(names, _attr_values(var.value, len(names)), strict=True):
            idx += 1
            num = _literal(val, c_mx, c_vals, p_mx)
            if var.python_type in (int, bool):
                if num is None:
                    fail(f"structural parameter '{nm}' needs a literal value")
                structural[idx] = num
                sv = ScalarVar(nm, description=m["description"])
                if var.python_type is bool:
                    bool_consts.append((sv, bool(num)))
                else:
                    int_consts.append((sv, int(num)))
                continue
            sv = ScalarVar(nm, unit=m["unit"], description=m["description"])
            if num is not None:
                sv.start = num
                free_names.append(sv)
                free_idx.append(idx)
            elif isinstance(val, ca.MX):
                dependent[idx] = val
                calc_vars.append(sv)
                calc_idx.append(idx)
            else:
                fail(f"parameter '{nm}' has no value (a default value is required)")

    # SX world: build symbols for t, x, u, p (free scalars)
    nx = sum(v.symbol.numel() for v in dae.states)
    nz = sum(v.symbol.numel() for v in dae.alg_states)
    x_names = [n for v in dae.states for n in names_of(v)]
    z_names = [n for v in dae.alg_states for n in names_of(v)]
    u_names = [n for v in dae.inputs for n in names_of(v)]
    t = ca.SX.sym("time")
    x = _named_sx(x_names)
    xd = _named_sx([f"der({n})" for n in x_names])
    z = _named_sx(z_names)
    u = _named_sx(u_names)
    p = _named_sx([v.name for v in free_names])

    # Parameter vector in pymoca's layout, as SX expressions of the free parameters.
    n_p = p_mx.numel()
    free_pos = {i: k for k, i in enumerate(free_idx)}
    # Evaluate dependent parameter expressions as SX by wrapping them in MX functions of p.
    p_full_sym = ca.SX.sym("pfull", n_p)
    dep_sx: dict[int, ca.SX] = {}
    if dependent:
        dep_fun = ca.Function(
            "dep", [p_mx, c_mx], [ca.veccat(*[dependent[i] for i in sorted(dependent)])]
        ).expand()
        dep_expr = dep_fun(p_full_sym, c_vals)
        for k, i in enumerate(sorted(dependent)):
            dep_sx[i] = dep_expr[k]
    p_full = []
    for i in range(n_p):
        if i in free_pos:
            p_full.append(p[free_pos[i]])
        elif i in structural:
            p_full.append(ca.SX(structural[i]))
        else:
            p_full.append(dep_sx[i])
    p_full_vec = ca.vertcat(*p_full) if p_full else ca.SX(0, 1)
    # Dependent parameters may refer to other dependent ones: substitute to a fixed point.
    for _ in range(50):
        if not ca.depends_on(p_full_vec, p_full_sym):
            break
        p_full_vec = ca.substitute(p_full_vec, p_full_sym, p_full_vec)
    else:
        fail("parameter bindings are circular")

    res = res_fun(t, x, xd, z, u, c_vals, p_full_vec)
    w = ca.vertcat(xd, z)
    if res.numel() != w.numel():
        fail(
            f"model is not balanced: {res.numel()} scalar equations for {w.numel()} unknowns "
            f"({nx} derivatives, {nz} algebraic variables)"
        )
    w_names = [f"der({n})" for n in x_names] + z_names
    sol = _solve_linear_blocks(res, w, w_names, fail)
    xdot_expr = sol[:nx]
    z_expr = sol[nx:]

    # ---- variables and attributes
    states: list[ScalarVar] = []
    x0_list: list[ca.SX] = []
    start_fun_inputs = [p_mx, c_mx]
    for var in dae.states:
        names = names_of(var)
        m = meta(var.symbol.name())
        starts = _attr_sx(var.start, len(names), start_fun_inputs, p_full_vec, c_vals)
        nominals = _attr_values(var.nominal, len(names))
        for nm, st, nom in zip(names, starts, nominals, strict=True):
            nom_f = _nominal(nom, start_fun_inputs, p_full_vec, c_vals, p, free_names)
            st_num = _num_at_defaults(st, p, free_names)
            states.append(
                ScalarVar(
                    nm,
                    start=st_num,
                    nominal=nom_f,
                    unit=m["unit"],
                    description=m["description"],
                    is_output=m["output"],
                )
            )
            x0_list.append(st)
    algebraics = []
    for var in dae.alg_states:
        m = meta(var.symbol.name())
        for nm in names_of(var):
            algebraics.append(
                ScalarVar(nm, unit=m["unit"], description=m["description"], is_output=m["output"])
            )
    inputs = []
    for var in dae.inputs:
        m = meta(var.symbol.name())
        names = names_of(var)
        starts = _attr_values(var.start, len(names))
        for nm, st in zip(names, starts, strict=True):
            inputs.append(
                ScalarVar(
                    nm, start=_as_float(st) or 0.0, unit=m["unit"], description=m["description"]
                )
            )
    pc_expr = ca.vertcat(*[p_full_vec[i] for i in calc_idx]) if calc_idx else ca.SX(0, 1)
    x0 = ca.vertcat(*x0_list) if x0_list else ca.SX(0, 1)
    for name, expr in (("state start", x0), ("calculated parameter", pc_expr)):
        if ca.depends_on(expr, ca.vertcat(t, x, u)):
            fail(f"{name} depends on time, states or inputs")
    _check_default_point(t, x, u, p, xdot_expr, z_expr, x0, free_names, w_names, fail)
    return ExplicitOde(
        class_name=class_name,
        description=description,
        t=t,
        x=x,
        u=u,
        p=p,
        xdot=xdot_expr,
        z=z_expr,
        pc=pc_expr,
        x0=x0,
        states=states,
        inputs=inputs,
        algebraics=algebraics,
        parameters=free_names,
        calculated=calc_vars,
        integer_constants=int_consts,
        boolean_constants=bool_consts,
    )


def _literal(val: Any, c_mx: ca.MX, c_vals: ca.DM, p_mx: ca.MX) -> float | None:
    """The numeric value of a binding that involves no parameter (None otherwise)."""
    if not isinstance(val, ca.MX):
        return _as_float(val)
    if val.is_constant():
        return _as_float(ca.evalf(val))
    if p_mx.numel() and ca.depends_on(val, p_mx):
        return None
    try:
        return _as_float(ca.Function("lit", [c_mx], [val])(c_vals))
    except RuntimeError:
        return None


def _check_default_point(
    t: ca.SX,
    x: ca.SX,
    u: ca.SX,
    p: ca.SX,
    xdot: ca.SX,
    z: ca.SX,
    x0: ca.SX,
    free: list[ScalarVar],
    names: list[str],
    fail,
) -> None:
    """The solved system must be finite at t = 0, the start states, zero inputs and the
    default parameters (catches e.g. a zero mass that makes a block singular)."""
    p0 = ca.DM([v.start for v in free]) if free else ca.DM(0, 1)
    x_start = ca.Function("x0", [p], [x0])(p0)
    val = ca.Function("chk", [t, x, u, p], [ca.vertcat(xdot, z)])(0, x_start, 0, p0)
    bad = [names[i] for i in range(val.numel()) if not math.isfinite(float(val[i]))]
    if bad:
        fail(
            f"{', '.join(bad[:6])} not finite at the default parameters and start values "
            "(a singular equation, e.g. a zero mass or a division by zero)"
        )


def _named_sx(names: list[str]) -> ca.SX:
    """A column of scalar SX symbols carrying the flat Modelica names (for messages)."""
    return ca.vertcat(*[ca.SX.sym(n) for n in names]) if names else ca.SX(0, 1)


def _sh(var: Any) -> tuple[int, int]:
    return (var.symbol.size1(), var.symbol.size2())


def _constant_values(dae: Any) -> ca.DM:
    vals: list[float] = []
    for var in dae.constants:
        n = var.symbol.numel()
        for v in _attr_values(var.value, n):
            f = _as_float(ca.evalf(v)) if isinstance(v, ca.MX) else _as_float(v)
            if f is None:
                raise BuildError(f"constant '{var.symbol.name()}' has no numeric value")
            vals.append(f)
    return ca.DM(vals) if vals else ca.DM(0, 1)


def _attr_sx(value: Any, n: int, mx_inputs: list, p_full_vec: ca.SX, c_vals: ca.DM) -> list:
    """An attribute (start) as ``n`` SX expressions of the free parameters."""
    out = []
    for v in _attr_values(value, n):
        if isinstance(v, ca.MX):
            fun = ca.Function("a", mx_inputs, [v]).expand()
            out.append(fun(p_full_vec, c_vals))
        else:
            f = _as_float(v)
            out.append(ca.SX(0.0 if f is None else f))
    return out


def _num_at_defaults(expr: ca.SX, p: ca.SX, free: list[ScalarVar]) -> float:
    defaults = ca.DM([v.start for v in free]) if free else ca.DM(0, 1)
    val = ca.Function("v", [p], [expr])(defaults)
    return float(val)


def _nominal(
    nom: Any, mx_inputs: list, p_full_vec: ca.SX, c_vals: ca.DM, p: ca.SX, free: list[ScalarVar]
) -> float | None:
    if isinstance(nom, ca.MX):
        sx = ca.Function("n", mx_inputs, [nom]).expand()(p_full_vec, c_vals)
        value = _num_at_defaults(sx, p, free)
    else:
        value = _as_float(nom)
    if value is None or value == 0.0:
        return None
    return abs(value)


# --------------------------------------------------------------------------------------------
# Solving the residual for [der(x); z]


def _matching(sp: ca.Sparsity) -> list[int]:
    """Maximum bipartite matching rows->columns of a sparsity pattern (-1: unmatched)."""
    n_rows, n_cols = sp.size1(), sp.size2()
    rows_of_col: list[list[int]] = [[] for _ in range(n_cols)]
    cols_of_row: list[list[int]] = [[] for _ in range(n_rows)]
    for r, c in zip(*sp.get_triplet(), strict=True):
        rows_of_col[c].append(r)
        cols_of_row[r].append(c)
    match_col = [-1] * n_cols  # column -> row
    match_row = [-1] * n_rows

    def augment(r: int, seen: set[int]) -> bool:
        stack = [(r, iter(cols_of_row[r]))]
        path: list[tuple[int, int]] = []
        while stack:
            row, it = stack[-1]
            advanced = False
            for c in it:
                if c in seen:
                    continue
                seen.add(c)
                path.append((row, c))
                if match_col[c] == -1:
                    for rr, cc in path:
                        match_col[cc] = rr
                        match_row[rr] = cc
                    return True
                stack.append((match_col[c], iter(cols_of_row[match_col[c]])))
                advanced = True
                break
            if not advanced:
                stack.pop()
                if path:
                    path.pop()
        return False

    for r in range(n_rows):
        augment(r, set())
    return match_row


def _solve_linear_blocks(res: ca.SX, w: ca.SX, names: list[str], fail) -> ca.SX:
    """Solve ``res(w) = 0`` for ``w`` block by block; every block must be linear in its own
    unknowns. Returns the solution as SX expressions free of ``w``."""
    n = w.numel()
    if n == 0:
        return ca.SX(0, 1)
    jac = ca.jacobian(res, w)
    sp = jac.sparsity()
    match_row = _matching(sp)
    if sum(c >= 0 for c in match_row) < n:
        matched_cols = {c for c in match_row if c >= 0}
        free_vars = [names[c] for c in range(n) if c not in matched_cols]
        bad_rows = [r for r in range(n) if match_row[r] < 0]
        eqs = "; ".join(_short(str(res[r])) + " = 0" for r in bad_rows[:3])
        fail(
            "structurally singular system (index problem: pymoca does no index reduction): "
            f"no equation determines {', '.join(free_vars[:6])}; "
            f"equation(s) without an unknown to solve for: {eqs}. "
            "A state constrained by an algebraic equation needs a causal (block) formulation"
        )
    # Block-triangular form. Order blocks topologically by the structural dependency
    # (CasADi's btf order is not relied on).
    _, rowperm, colperm, rowblock, colblock, _, _ = sp.btf()
    blocks = []
    for b in range(len(rowblock) - 1):
        rows = [rowperm[i] for i in range(rowblock[b], rowblock[b + 1])]
        cols = [colperm[i] for i in range(colblock[b], colblock[b + 1])]
        blocks.append((rows, cols))
    col_block = {}
    for b, (_, cols) in enumerate(blocks):
        for c in cols:
            col_block[c] = b
    deps = [set() for _ in blocks]
    row_block = {}
    for b, (rows, _) in enumerate(blocks):
        for r in rows:
            row_block[r] = b
    for r, c in zip(*sp.get_triplet(), strict=True):
        if row_block[r] != col_block[c]:
            deps[row_block[r]].add(col_block[c])
    order: list[int] = []
    done: set[int] = set()
    pending = list(range(len(blocks)))
    while pending:
        progressed = False
        for b in list(pending):
            if deps[b] <= done:
                order.append(b)
                done.add(b)
                pending.remove(b)
                progressed = True
        if not progressed:  # pragma: no cover - btf blocks are acyclic by construction
            fail("internal error: cyclic block dependencies")

    solved_syms: list[ca.SX] = []
    solved_vals: list[ca.SX] = []
    sol: list[ca.SX | None] = [None] * n
    for b in order:
        rows, cols = blocks[b]
        r_b = ca.vertcat(*[res[r] for r in rows])
        if solved_syms:
            r_b = ca.substitute(r_b, ca.vertcat(*solved_syms), ca.vertcat(*solved_vals))
        w_b = ca.vertcat(*[w[c] for c in cols])
        a_b = ca.jacobian(r_b, w_b)
        if ca.depends_on(a_b, w_b):
            vars_ = ", ".join(names[c] for c in cols)
            eqs = "; ".join(_short(str(res[r])) + " = 0" for r in rows[:3])
            kind = "nonlinear algebraic loop" if len(cols) > 1 else "nonlinear implicit equation"
            fail(f"unsupported construct: {kind} in {vars_} ({eqs}); write it explicitly")
        b_b = ca.substitute(r_b, w_b, ca.SX.zeros(w_b.shape))
        x_b = -b_b / a_b if len(cols) == 1 else ca.solve(a_b, -b_b)
        for k, c in enumerate(cols):
            sol[c] = x_b[k]
            solved_syms.append(w[c])
            solved_vals.append(x_b[k])
    out = ca.vertcat(*sol)
    if ca.depends_on(out, w):  # pragma: no cover - guaranteed by the topological order
        fail("internal error: explicit solution still depends on unknowns")
    return out


def _short(text: str, limit: int = 120) -> str:
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
