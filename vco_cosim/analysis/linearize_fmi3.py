"""FMI 3.0 Model-Exchange sessions for the linearisation, shaped like the FMI 2.0 ones.

:func:`fmi3_me_session` yields ``(fmu, md)`` where ``fmu`` offers the FMI 2.0-style calls
the linear analysis uses (``setReal``, ``getReal``, ``setContinuousStates``,
``getDerivatives``, ``getNominalsOfContinuousStates``, ``setTime``) and ``md`` lists every
Float64 array element as a scalar variable (``y[1]``, ``A[2,3]``, with the virtual value
references of :func:`vco_cosim.cosim.slaves_fmi3.element_vr`) and one derivative entry per
continuous state. Setting one input element keeps the array's other elements. Jacobians
come from central differences (``providesDirectionalDerivative`` is reported False).
"""

from __future__ import annotations

import contextlib
import ctypes
import itertools
import math
import shutil
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from vco_cosim.cosim import breadcrumb
from vco_cosim.cosim.isolation import temp_root
from vco_cosim.cosim.slaves_fmi3 import (
    element_vr,
    flat_values,
    shape_of,
    split_vr,
    start_values,
    variables_of3,
)
from vco_cosim.errors import FmuError


def _element_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """1-based element names in row-major order: y[1], y[2] ... or M[1,1], M[1,2] ..."""
    ranges = [range(1, n + 1) for n in shape]
    return [f"{name}[{','.join(map(str, idx))}]" for idx in itertools.product(*ranges)]


def _scalar(name: str, vr: int, nominal: Any, derivative: Any = None) -> SimpleNamespace:
    return SimpleNamespace(name=name, valueReference=vr, nominal=nominal, derivative=derivative)


def scalar_variables(md: Any) -> list[SimpleNamespace]:
    """Every variable, plus each element of a Float64 array as a scalar (virtual vr)."""
    by_vr = {int(v.valueReference): v for v in md.modelVariables}
    out = []
    for v in md.modelVariables:
        vr = int(v.valueReference)
        out.append(_scalar(v.name, vr, getattr(v, "nominal", None)))
        if v.dimensions and v.type == "Float64":
            shape = shape_of(v, by_vr)
            for i, name in enumerate(_element_names(v.name, shape)):
                out.append(_scalar(name, element_vr(vr, i), getattr(v, "nominal", None)))
    return out


def _state_entries(md: Any) -> list[SimpleNamespace]:
    """One entry per continuous state: .variable (derivative) .derivative (the state)."""
    by_vr = {int(v.valueReference): v for v in md.modelVariables}
    out = []
    for d in md.derivatives:
        der, state = d.variable, d.variable.derivative
        shape = shape_of(state, by_vr) if state.dimensions else ()
        size = math.prod(shape) if shape else 1
        names = _element_names(state.name, shape) if shape else [state.name]
        for i in range(size):
            x_vr = _code(int(state.valueReference), i, shape)
            x = _scalar(names[i], x_vr, state.nominal)
            der_vr = _code(int(der.valueReference), i, shape)
            out.append(SimpleNamespace(variable=_scalar(der.name, der_vr, None, x)))
    return out


def _code(vr: int, index: int, shape: tuple[int, ...]) -> int:
    return element_vr(vr, index) if shape else vr


def state_names3(md: Any) -> list[str]:
    """Names of the continuous states (array elements as x[1], x[2] ...), padding
    states included (see :meth:`_Fmi3Model.find_live_states`)."""
    return [entry.variable.derivative.name for entry in _state_entries(md)]


class _Fmi3Model:
    """An FMU3Model instance behind the FMI 2.0-style calls of the linear analysis."""

    def __init__(self, fmu: Any, md: Any, label: str) -> None:
        self._fmu, self._functions = fmu, fmu._functions
        self._crumb = breadcrumb.active()
        self._base = self._crumb.register(label)
        self._variables = {v.vr: v for v in variables_of3(md).values()}
        self._inputs: dict[int, list[float]] = {}
        self.label = label

    def call(self, name: str, *args: Any) -> None:
        code = self._base | breadcrumb.CALL_ID[name]
        status = breadcrumb.marked(self._crumb, code, self._functions[name])(
            self._fmu.component, *args
        )
        if status > 1:
            raise FmuError(f"{self.label}: {name} failed (status {status})")

    def set_array(self, vr: int, values: Sequence[float]) -> None:
        vrs = (ctypes.c_uint * 1)(vr)
        buf = (ctypes.c_double * len(values))(*values)
        self.call("fmi3SetFloat64", vrs, 1, buf, len(values))

    def get_array(self, vr: int) -> list[float]:
        var = self._variables[vr]
        size = math.prod(var.shape) if var.shape else 1
        vrs, buf = (ctypes.c_uint * 1)(vr), (ctypes.c_double * size)()
        self.call("fmi3GetFloat64", vrs, 1, buf, size)
        return list(buf)

    def setReal(self, vrs: Sequence[int], values: Sequence[float]) -> None:  # noqa: N802
        touched = []
        for code, value in zip(vrs, values, strict=True):
            vr, index = split_vr(code)
            held = self._inputs.setdefault(vr, start_values(self._variables[vr]))
            held[index or 0] = float(value)
            touched.append(vr)
        for vr in dict.fromkeys(touched):
            self.set_array(vr, self._inputs[vr])

    def getReal(self, vrs: Sequence[int]) -> list[float]:  # noqa: N802
        arrays: dict[int, list[float]] = {}
        out = []
        for code in vrs:
            vr, index = split_vr(code)
            if vr not in arrays:
                arrays[vr] = self.get_array(vr)
            out.append(arrays[vr][index or 0])
        return out

    def setTime(self, t: float) -> None:  # noqa: N802
        self._crumb.reals[breadcrumb.TIME] = t
        self.call("fmi3SetTime", t)

    def start_states(self) -> None:
        """Read the state vector after initialization; every state is live until
        :meth:`find_live_states`."""
        size = ctypes.c_size_t()
        self.call("fmi3GetNumberOfContinuousStates", ctypes.byref(size))
        self.nx = size.value
        self._x = (ctypes.c_double * max(self.nx, 1))()
        self._dx = (ctypes.c_double * max(self.nx, 1))()
        if self.nx:
            self.call("fmi3GetContinuousStates", self._x, self.nx)
        self.live = list(range(self.nx))

    def find_live_states(self, inputs: Sequence[int], outputs: Sequence[int]) -> None:
        """Leave out the states that are exactly constant and unseen (zero row and column
        of A, zero row of B, zero column of C, by central differences about the initial
        point): the padding of fixed-size arrays, e.g. a 3-state StateSpace FMU used for a
        2-state structure. They stay at their initial values; the I/O model is unchanged."""
        x0 = list(self._x[: self.nx])
        u0 = self.getReal(inputs) if inputs else []
        live = []
        for i in range(self.nx):
            dep_x, dep_y = self._depends(i, x0, u0, inputs, outputs)
            if dep_x or dep_y:
                live.append(i)
        self._set_full(x0)
        if inputs:
            self.setReal(inputs, u0)
        self.live = live

    def _depends(self, i: int, x0: list[float], u0: list[float], inputs, outputs) -> tuple:
        """(does state i move or move another state, is it seen or driven)."""
        base_dx, base_y = self._evaluate(x0, u0, outputs)
        x = list(x0)
        x[i] += 1.0 + abs(x0[i])
        dx, y = self._evaluate(x, u0, outputs)
        moves = any(a != b for a, b in zip(dx, base_dx, strict=True)) or base_dx[i] != 0.0
        seen = any(a != b for a, b in zip(y, base_y, strict=True))
        driven = False
        for j in range(len(inputs)):
            u = list(u0)
            u[j] += 1.0 + abs(u0[j])
            dx_u, _ = self._evaluate(x0, u, outputs)
            driven = driven or dx_u[i] != base_dx[i]
        return moves, seen or driven

    def _evaluate(self, x: list[float], u: list[float], outputs) -> tuple[list, list]:
        self._set_full(x)
        if u:
            self.setReal(self._probe_inputs, u)
        self.call("fmi3GetContinuousStateDerivatives", self._dx, self.nx)
        return list(self._dx[: self.nx]), self.getReal(outputs) if outputs else []

    def _set_full(self, x: Sequence[float]) -> None:
        self._x[: self.nx] = list(x)
        if self.nx:
            self.call("fmi3SetContinuousStates", self._x, self.nx)

    def setContinuousStates(self, x: Any, n: int) -> None:  # noqa: N802
        for k, i in enumerate(self.live[:n]):
            self._x[i] = x[k]
        if self.nx:
            self.call("fmi3SetContinuousStates", self._x, self.nx)

    def getDerivatives(self, dx: Any, n: int) -> None:  # noqa: N802
        if self.nx:
            self.call("fmi3GetContinuousStateDerivatives", self._dx, self.nx)
        for k, i in enumerate(self.live[:n]):
            dx[k] = self._dx[i]

    def getNominalsOfContinuousStates(self, nominals: Any, n: int) -> None:  # noqa: N802
        full = (ctypes.c_double * max(self.nx, 1))()
        if self.nx:
            self.call("fmi3GetNominalsOfContinuousStates", full, self.nx)
        for k, i in enumerate(self.live[:n]):
            nominals[k] = full[i]


def _view(md: Any, live: Sequence[int]) -> SimpleNamespace:
    me = SimpleNamespace(
        modelIdentifier=md.modelExchange.modelIdentifier, providesDirectionalDerivative=False
    )
    states = _state_entries(md)
    return SimpleNamespace(
        modelName=md.modelName,
        fmiVersion=md.fmiVersion,
        modelVariables=scalar_variables(md),
        derivatives=[states[i] for i in live],
        modelExchange=me,
    )


def _port_elements(md: Any, causality: str) -> list[int]:
    """(Virtual) value references of every Float64 element of that causality."""
    by_vr = {int(v.valueReference): v for v in md.modelVariables}
    out = []
    for v in md.modelVariables:
        if v.causality != causality or v.type != "Float64":
            continue
        vr = int(v.valueReference)
        shape = shape_of(v, by_vr) if v.dimensions else ()
        out += [element_vr(vr, i) for i in range(math.prod(shape))] if shape else [vr]
    return out


def _initialize(model: _Fmi3Model, at_time: float) -> None:
    flags = [ctypes.c_bool() for _ in range(5)]
    next_time = ctypes.c_double()
    model.call("fmi3ExitInitializationMode")
    while True:
        model.call("fmi3UpdateDiscreteStates", *map(ctypes.byref, flags), ctypes.byref(next_time))
        if not flags[0].value:
            break
    model.call("fmi3EnterContinuousTimeMode")
    model.setTime(float(at_time))


@contextlib.contextmanager
def fmi3_me_session(
    path: Path, md: Any, parameters: Mapping[str, Any], at_time: float = 0.0
) -> Iterator[tuple[Any, Any]]:
    """Instantiate, parametrise and initialise the FMI 3.0 ME interface; clean up after."""
    from fmpy import extract
    from fmpy.fmi3 import FMU3Model

    by_name = {v.name: v for v in md.modelVariables}
    tmp = tempfile.mkdtemp(prefix="vco_lin_", dir=temp_root())
    label = f"{path.name} (linearisation)"
    fmu = None
    try:
        extract(str(path), tmp)
        crumb = breadcrumb.active()
        crumb.reals[breadcrumb.TIME] = float(at_time)
        load = breadcrumb.marked(
            crumb, crumb.register(label) | breadcrumb.CALL_ID["dlopen"], FMU3Model
        )
        fmu = load(
            guid=md.guid,
            unzipDirectory=tmp,
            modelIdentifier=md.modelExchange.modelIdentifier,
            instanceName="linearize",
        )
        fmu.instantiate(logMessage=lambda *args: None)
        model = _Fmi3Model(fmu, md, label)
        for name, value in parameters.items():
            if name not in by_name:
                raise FmuError(f"{path}: no variable named {name!r} (parameter override)")
            vr = int(by_name[name].valueReference)
            model.set_array(vr, flat_values(value))
            if by_name[name].causality == "input":
                model._inputs[vr] = flat_values(value)
        model.call("fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0)
        _initialize(model, at_time)
        model.start_states()
        model._probe_inputs = _port_elements(md, "input")
        model.find_live_states(model._probe_inputs, _port_elements(md, "output"))
        yield model, _view(md, model.live)
    finally:
        if fmu is not None:
            with contextlib.suppress(Exception):
                fmu.terminate()
            with contextlib.suppress(Exception):
                fmu.freeInstance()
        shutil.rmtree(tmp, ignore_errors=True)
