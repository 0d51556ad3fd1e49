"""FMI 3.0 slaves: Co-Simulation (``fmi3DoStep``) and Model Exchange (CVode + events).

Same :class:`~vco_cosim.cosim.slaves.Slave` interface, breadcrumb marks and error messages
as the FMI 2.0 slaves. Float64 arrays are first-class: a variable with dimensions keeps
its shape, and a port may name one element (``y[1]``, ``M[2,3]``, 1-based as Modelica).
An element is addressed by a *virtual value reference* (:func:`element_vr`): the array's
value reference plus the flat row-major index above bit 32. The slave keeps one buffer
per input array, so setting one element leaves the others as the master last set them
(initially their start values); a getter reads whole arrays and picks the elements.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import tempfile
import weakref
from collections.abc import Callable, Sequence
from typing import Any

from vco_cosim.cosim import breadcrumb
from vco_cosim.cosim.breadcrumb import TIME
from vco_cosim.cosim.isolation import temp_root
from vco_cosim.cosim.slaves import (
    _INSTANCES,
    Getter,
    Setter,
    Slave,
    Variable,
    _cvode_class,
    _FmiCalls,
    read_description,
)
from vco_cosim.errors import FmuError, SimulationError

_ELEMENT_SHIFT = 32


def element_vr(vr: int, flat_index: int) -> int:
    """Virtual value reference of element ``flat_index`` (0-based, row-major) of ``vr``."""
    return ((flat_index + 1) << _ELEMENT_SHIFT) | vr


def split_vr(code: int) -> tuple[int, int | None]:
    """(array value reference, flat index or None for a whole scalar) of a virtual vr."""
    index = code >> _ELEMENT_SHIFT
    return code & 0xFFFFFFFF, (index - 1 if index else None)


#: ctypes of the FMI 3.0 integer types a structural parameter may have
INTEGER_TYPES = {
    "Int8": ctypes.c_int8,
    "UInt8": ctypes.c_uint8,
    "Int16": ctypes.c_int16,
    "UInt16": ctypes.c_uint16,
    "Int32": ctypes.c_int32,
    "UInt32": ctypes.c_uint32,
    "Int64": ctypes.c_int64,
    "UInt64": ctypes.c_uint64,
}


def _dimension_size(
    dim: Any, by_vr: dict[int, Any], structure: dict[int, int] | None = None
) -> int | None:
    """Size of one <Dimension>: its start, or its structural parameter's value (as set
    in ``structure``, by value reference, else its start)."""
    if dim.start not in (None, ""):
        return int(dim.start)
    if structure and dim.valueReference in structure:
        return structure[dim.valueReference]
    var = dim.variable or by_vr.get(dim.valueReference)
    if var is None or var.start in (None, ""):
        return None
    return int(str(var.start).split()[0])


def dimension_labels(v: Any, by_vr: dict[int, Any]) -> list[str]:
    """Per dimension: the size as text, or the structural parameter's name if unknown."""
    labels = []
    for dim in v.dimensions:
        size = _dimension_size(dim, by_vr)
        if size is not None:
            labels.append(str(size))
        else:
            var = dim.variable or by_vr.get(dim.valueReference)
            labels.append(var.name if var is not None else f"vr{dim.valueReference}")
    return labels


def shape_of(
    v: Any, by_vr: dict[int, Any], structure: dict[int, int] | None = None
) -> tuple[int, ...]:
    """Resolved shape of an FMI 3 variable (() for a scalar); FmuError if unresolvable."""
    shape = []
    for dim in v.dimensions:
        size = _dimension_size(dim, by_vr, structure)
        if size is None:
            raise FmuError(f"variable '{v.name}': dimension size is not known")
        shape.append(size)
    return tuple(shape)


def variables_of3(md: Any, structure: dict[int, int] | None = None) -> dict[str, Variable]:
    """The variables of an FMI 3.0 model description, arrays with their resolved shape
    (structural parameters at ``structure`` [vr] where given, else at their start)."""
    by_vr = {int(v.valueReference): v for v in md.modelVariables}
    out = {}
    for v in md.modelVariables:
        unit = v.unit
        if unit is None and v.declaredType is not None:
            unit = getattr(v.declaredType, "unit", None)
        try:
            shape = shape_of(v, by_vr, structure)
        except FmuError:
            shape = (-1,)
        out[v.name] = Variable(
            name=v.name,
            vr=int(v.valueReference),
            causality=v.causality or "local",
            variability=v.variability or "continuous",
            type=v.type,
            unit=unit,
            start=v.start,
            shape=shape,
        )
    return out


def start_values(var: Variable) -> list[float]:
    """The start values of a Float64 variable, flat (zeros where there is none)."""
    size = math.prod(var.shape) if var.shape else 1
    if not var.start:
        return [0.0] * size
    values = [float(s) for s in str(var.start).split()]
    if len(values) == 1 and size > 1:
        values *= size
    return (values + [0.0] * size)[:size]


class _Arrays:
    """Float64 buffers of whole variables, grouped for one fmi3Get/SetFloat64 call."""

    def __init__(
        self, variables: dict[int, Variable], initial: dict[int, list[float]] | None = None
    ) -> None:
        self.vrs: list[int] = []
        self.offsets: dict[int, int] = {}
        self.values: list[float] = []
        self._variables = variables
        self._initial = initial or {}

    def add(self, vr: int) -> int:
        """Offset of ``vr``'s first element in :attr:`values` (added on first use)."""
        if vr not in self.offsets:
            self.offsets[vr] = len(self.values)
            self.vrs.append(vr)
            initial = self._initial.get(vr)
            self.values.extend(initial or start_values(self._variables[vr]))
        return self.offsets[vr]

    def slots(self, codes: Sequence[int]) -> list[int]:
        """Positions in :attr:`values` of the (virtual) value references ``codes``."""
        out = []
        for code in codes:
            vr, index = split_vr(code)
            out.append(self.add(vr) + (index or 0))
        return out

    def c_arrays(self) -> tuple[Any, Any]:
        vr = (ctypes.c_uint * len(self.vrs))(*self.vrs)
        buf = (ctypes.c_double * len(self.values))(*self.values)
        return vr, buf


class _Fmi3Slave(_FmiCalls, Slave):
    """Common part of the FMI 3.0 CS and ME slaves: extraction, instance, value access."""

    interface = "fmi3"
    fmi_prefix = "fmi3"
    can_interpolate_inputs = False

    def __init__(self, path: Any, name: str, model_description: Any | None = None) -> None:
        from pathlib import Path

        self.path = Path(path)
        self.name = name
        self.source = self.path.name
        self.md = model_description or read_description(self.path)
        self.variables = variables_of3(self.md)
        self._by_vr = {v.vr: v for v in self.variables.values()}
        self._crumb = breadcrumb.active()
        self._crumb_base = self._crumb.register(f"{self.source} ({name})")
        self._tmp = tempfile.mkdtemp(prefix=f"vco-cosim-{name}-", dir=temp_root())
        weakref.finalize(self, shutil.rmtree, self._tmp, True)
        self._fmu: Any = None
        self._messages: list[str] = []
        self.instance_name = f"{name}#{next(_INSTANCES)}"
        self._initialized = False
        self._pending: dict[int, list[float]] = {}
        self._structure: dict[int, int] = {}
        self._marked_calls: dict[str, Callable[..., int]] = {}
        try:
            from fmpy import extract

            extract(str(self.path), unzipdir=self._tmp)
            self._crumb.reals[TIME] = math.nan
            self._fmu = self._fmi("dlopen", self._create)
            self._fmi("fmi3Instantiate", self._instantiate)
        except Exception as exc:
            self.close()
            if isinstance(exc, FmuError):
                raise
            raise FmuError(f"{self.source}: cannot instantiate the FMU ({exc})") from None
        self._comp = self._fmu.component
        self._functions = self._fmu._functions
        self._get_f64 = self._functions["fmi3GetFloat64"]
        self._set_f64 = self._functions["fmi3SetFloat64"]

    # --- plumbing ------------------------------------------------------------------------

    def _raw(self, call: str) -> Callable[..., int]:
        """The FMI function ``call`` of the binary, marked, returning its status."""
        fn = self._marked_calls.get(call)
        if fn is None:
            fn = breadcrumb.marked(self._crumb, self._code(call), self._functions[call])
            self._marked_calls[call] = fn
        return fn

    def _log(self, env: Any, status: int, category: bytes, message: bytes) -> None:
        if status >= 2:
            self._messages.append(message.decode("utf-8", "replace") if message else "")
            del self._messages[:-5]

    def last_message(self) -> str:
        """': <the FMU's last error message>' or ''."""
        return f": {self._messages[-1]}" if self._messages else ""

    def _call(self, what: str, *args: Any) -> None:
        status = self._raw(what.split("(", 1)[0])(self._comp, *args)
        if status > 1:
            self._fail(what, status)

    def fmi_binary(self) -> tuple[ctypes.CDLL, int]:
        """(fmpy's loaded library, the instance address)."""
        return self._fmu.dll, int(self._comp or 0)

    def _create(self) -> Any:
        raise NotImplementedError

    def _instantiate(self) -> None:
        raise NotImplementedError

    # --- parameters and initialization ----------------------------------------------------

    def set_parameters(self, values: dict[str, Any]) -> None:
        """Float64 scalars or arrays (flat row-major or nested lists) by name; an input
        given here starts from that value (FMI allows setting inputs before
        initialization) until the master sets it."""
        if self._initialized:
            raise SimulationError(
                f"{self.source}: parameters can only be set before initialization"
            )
        for name, value in values.items():
            var = self.variables.get(name)
            if var is None:
                raise FmuError(f"{self.source}: no parameter '{name}'")
            if var.causality == "structuralParameter":
                self._structure[var.vr] = int(value)
            else:
                self._pending[var.vr] = flat_values(value)

    def resolve_structure(self, values: dict[str, Any]) -> None:
        """Array shapes with the structural parameters of ``values`` (before binding)."""
        structure = {
            self.variables[name].vr: int(value)
            for name, value in values.items()
            if name in self.variables and self.variables[name].causality == "structuralParameter"
        }
        self.variables = variables_of3(self.md, structure)
        self._by_vr = {v.vr: v for v in self.variables.values()}

    def _write_structure(self) -> None:
        """Structural parameters, in configuration mode (FMI 3.0), before initialization."""
        if not self._structure:
            return
        self._call("fmi3EnterConfigurationMode")
        for vr, value in self._structure.items():
            var = self._by_vr[vr]
            ctype = INTEGER_TYPES[var.type]
            vrs, buf = (ctypes.c_uint * 1)(vr), (ctype * 1)(value)
            self._call(f"fmi3Set{var.type}({var.name})", vrs, 1, buf, 1)
        self._call("fmi3ExitConfigurationMode")

    def _write_pending(self) -> None:
        for vr, flat in self._pending.items():
            vrs = (ctypes.c_uint * 1)(vr)
            buf = (ctypes.c_double * len(flat))(*flat)
            name = self._by_vr[vr].name
            self._call(f"fmi3SetFloat64({name})", vrs, 1, buf, len(flat))

    def _enter_init(self, start_time: float) -> None:
        self._crumb.reals[TIME] = start_time
        self._write_structure()
        self._write_pending()
        self._call("fmi3EnterInitializationMode", False, 0.0, start_time, False, 0.0)
        self._write_pending()
        self._call("fmi3ExitInitializationMode")
        self._initialized = True

    def reset(self) -> None:
        if self._initialized:
            self._call("fmi3Reset")
        self._initialized = False
        self._pending = {}
        self._structure = {}
        self.__dict__.pop("_inputs_arrays", None)

    # --- value access -----------------------------------------------------------------------

    def real_getter(self, vrs: Sequence[int]) -> Getter:
        arrays = _Arrays(self._by_vr)
        slots = arrays.slots(vrs)
        vr, buf = arrays.c_arrays()
        nvr, nvalues = len(arrays.vrs), len(arrays.values)
        out = (ctypes.c_double * len(vrs))()
        get = self._raw("fmi3GetFloat64")
        comp, fail = self._comp, self._fail
        pick = list(enumerate(slots))

        def getter() -> Sequence[float]:
            status = get(comp, vr, nvr, buf, nvalues)
            if status > 1:
                fail("fmi3GetFloat64", status)
            for i, slot in pick:
                out[i] = buf[slot]
            return out

        return getter

    def real_setter(self, vrs: Sequence[int]) -> Setter:
        arrays = self._input_arrays(vrs)
        slots = arrays.slots(vrs)
        set_ = self._raw("fmi3SetFloat64")
        comp, fail = self._comp, self._fail

        def setter(*values: float) -> None:
            buf = arrays.buf
            for slot, value in zip(slots, values, strict=True):
                buf[slot] = value
            status = set_(comp, arrays.vr, len(arrays.vrs), buf, len(arrays.values))
            if status > 1:
                fail("fmi3SetFloat64", status)

        return setter

    def _input_arrays(self, vrs: Sequence[int]) -> Any:
        """Buffers of the whole arrays ``vrs`` belong to, shared by every setter."""
        arrays = self.__dict__.setdefault(
            "_inputs_arrays", _SharedArrays(self._by_vr, self._pending)
        )
        arrays.slots(vrs)
        return arrays


class _SharedArrays(_Arrays):
    """Input arrays with one persistent C buffer (kept as the master last set them)."""

    def __init__(self, variables: dict[int, Variable], initial: dict[int, list[float]]) -> None:
        super().__init__(variables, initial)
        self.vr: Any = None
        self.buf: Any = None

    def add(self, vr: int) -> int:
        new = vr not in self.offsets
        offset = super().add(vr)
        if new:
            old = list(self.buf) if self.buf is not None else []
            self.values[: len(old)] = old
            self.vr, self.buf = self.c_arrays()
        return offset


def flat_values(value: Any) -> list[float]:
    """A scalar or (nested) list as a flat row-major list of floats."""
    if isinstance(value, list | tuple):
        return [x for item in value for x in flat_values(item)]
    return [float(value)]


class Fmi3CoSimSlave(_Fmi3Slave):
    """An FMI 3.0 Co-Simulation FMU stepped by its own solver (``fmi3DoStep``)."""

    interface = "cs"

    def _create(self) -> Any:
        from fmpy.fmi3 import FMU3Slave

        cs = self.md.coSimulation
        if cs is None:
            raise FmuError(f"{self.source}: the FMU has no Co-Simulation interface")
        return FMU3Slave(
            guid=self.md.guid,
            unzipDirectory=self._tmp,
            modelIdentifier=cs.modelIdentifier,
            instanceName=self.instance_name,
        )

    def _instantiate(self) -> None:
        self._fmu.instantiate(logMessage=self._log)

    def initialize(self, start_time: float) -> None:
        self._enter_init(start_time)
        self._flags = [ctypes.c_bool() for _ in range(3)]
        self._last_time = ctypes.c_double()
        self._step = self._raw("fmi3DoStep")
        self._step_args = [ctypes.byref(f) for f in self._flags] + [ctypes.byref(self._last_time)]

    def slope_setter(self, vrs: Sequence[int]) -> Setter:
        def setter(*slopes: float) -> None:  # FMI 3.0 CS takes no input derivatives
            return None

        return setter

    def do_step(self, t: float, h: float) -> None:
        reals = self._crumb.reals
        reals[TIME] = t
        status = self._step(self._comp, t, h, True, *self._step_args)
        reals[TIME] = t + h
        if status > 1:
            self._fail(f"fmi3DoStep(t={t:.6g} s, h={h:.6g} s)", status)
        if self._flags[1].value:
            raise SimulationError(f"{self.source} ({self.name}): the FMU terminated at t={t:.6g} s")


class Fmi3ModelExchangeSlave(_Fmi3Slave):
    """An FMI 3.0 Model-Exchange FMU integrated with CVode (BDF), with events.

    Inputs are held over a step (or interpolated with their slopes); state events come
    from the event indicators (CVode root finding), time events from
    fmi3UpdateDiscreteStates' next event time; at each event the FMU goes through event
    mode and CVode restarts.
    """

    interface = "me"
    can_interpolate_inputs = True

    def __init__(
        self,
        path: Any,
        name: str,
        model_description: Any | None = None,
        rtol: float = 1e-9,
        max_internal_steps: int = 5000,
    ) -> None:
        super().__init__(path, name, model_description)
        self.rtol = float(rtol)
        self.max_internal_steps = int(max_internal_steps)
        self._slopes: list[float] = []
        self._t0 = 0.0
        self._solver: Any = None
        self._next_event = math.inf

    def _create(self) -> Any:
        from fmpy.fmi3 import FMU3Model

        me = self.md.modelExchange
        if me is None:
            raise FmuError(f"{self.source}: the FMU has no Model Exchange interface")
        return FMU3Model(
            guid=self.md.guid,
            unzipDirectory=self._tmp,
            modelIdentifier=me.modelIdentifier,
            instanceName=self.instance_name,
        )

    def _instantiate(self) -> None:
        self._fmu.instantiate(logMessage=self._log)

    def initialize(self, start_time: float) -> None:
        self._enter_init(start_time)
        self._update_discrete_states()
        self._call("fmi3EnterContinuousTimeMode")
        nx, nz = ctypes.c_size_t(), ctypes.c_size_t()
        self._call("fmi3GetNumberOfContinuousStates", ctypes.byref(nx))
        self._call("fmi3GetNumberOfEventIndicators", ctypes.byref(nz))
        self._nx, self._nz = nx.value, nz.value
        self._create_solver(start_time)

    def _update_discrete_states(self) -> None:
        """Event iteration: fmi3UpdateDiscreteStates until no update is needed."""
        flags = [ctypes.c_bool() for _ in range(5)]
        next_time = ctypes.c_double()
        args = [ctypes.byref(f) for f in flags] + [ctypes.byref(next_time)]
        while True:
            self._call("fmi3UpdateDiscreteStates", *args)
            if flags[1].value:
                raise SimulationError(f"{self.source} ({self.name}): the FMU terminated")
            if not flags[0].value:
                break
        self._next_event = next_time.value if flags[4].value else math.inf

    def _create_solver(self, start_time: float) -> None:
        fmu = self._fmu
        self._rhs_error = ""

        def marked(call: str, fn: Callable[..., Any]) -> Callable[..., Any]:
            return breadcrumb.marked(self._crumb, self._code(call), fn)

        self._solver = _cvode_class()(
            rhs=self._rhs,
            nx=self._nx,
            nz=self._nz,
            get_x=marked("fmi3GetContinuousStates", fmu.getContinuousStates),
            set_x=marked("fmi3SetContinuousStates", fmu.setContinuousStates),
            get_dx=marked("fmi3GetContinuousStateDerivatives", fmu.getContinuousStateDerivatives),
            get_z=marked("fmi3GetEventIndicators", fmu.getEventIndicators),
            get_nominals=marked(
                "fmi3GetNominalsOfContinuousStates", fmu.getNominalsOfContinuousStates
            ),
            set_time=self._set_time,
            input=self,
            startTime=start_time,
            relativeTolerance=self.rtol,
            maxNumSteps=self.max_internal_steps,
        )

    def apply(self, t: float) -> None:
        """Inputs at ``t`` (held value + slope * (t - t0)); CVode's root function calls it."""
        arrays = self.__dict__.get("_inputs_arrays")
        if arrays is None:
            return
        self._fill_inputs(arrays, t)
        self._call("fmi3SetFloat64", arrays.vr, len(arrays.vrs), arrays.buf, len(arrays.values))

    def _fill_inputs(self, arrays: Any, t: float) -> None:
        dt = t - self._t0
        buf, held = arrays.buf, self._held
        for i, slope in enumerate(self._slopes):
            buf[i] = held[i] + slope * dt

    def _rhs(self, t: float, y: Any, ydot: Any, nx: int) -> int:
        """der(x) at (t, y) with the inputs at t, straight through the FMI functions."""
        try:
            self._set_time(t)
            if self._nx:
                self._call("fmi3SetContinuousStates", y, self._nx)
                self._call("fmi3GetContinuousStateDerivatives", ydot, self._nx)
            else:
                ydot[0] = 0.0
        except SimulationError as exc:
            self._rhs_error = f"derivatives failed at t={t:.9g} s ({exc})"
            return -1
        return 0

    def _set_time(self, t: float) -> None:
        self._crumb.reals[TIME] = t
        self._call("fmi3SetTime", t)
        self.apply(t)

    def _input_arrays(self, vrs: Sequence[int]) -> Any:
        arrays = super()._input_arrays(vrs)
        size = len(arrays.values)
        self._slopes = (self._slopes + [0.0] * size)[:size]
        self._held = list(arrays.buf)
        return arrays

    def real_setter(self, vrs: Sequence[int]) -> Setter:
        inputs = [self._by_vr[split_vr(c)[0]].causality == "input" for c in vrs]
        if not all(inputs):
            return super().real_setter(vrs)
        arrays = self._input_arrays(vrs)
        slots = arrays.slots(vrs)
        direct = super().real_setter(vrs)

        def setter(*values: float) -> None:
            held, slopes = self._held, self._slopes
            for slot, value in zip(slots, values, strict=True):
                held[slot] = value
                slopes[slot] = 0.0
            direct(*values)

        return setter

    def slope_setter(self, vrs: Sequence[int]) -> Setter:
        arrays = self._input_arrays(vrs)
        slots = arrays.slots(vrs)

        def setter(*slopes: float) -> None:
            for slot, slope in zip(slots, slopes, strict=True):
                self._slopes[slot] = slope

        return setter

    def do_step(self, t: float, h: float) -> None:
        t_end = t + h
        self._t0 = t
        tol = 1e-9 * max(h, 1e-300)
        self._solver.reset(t)
        while t < t_end - tol:
            if self._next_event <= t + tol:  # a time event due now (e.g. at the start)
                self._handle_event(t)
                if self._next_event <= t + tol:
                    self._next_event = math.inf  # the FMU did not move it on
                continue
            t_stop = min(t_end, self._next_event)
            state_event, t = self._integrate(t, t_stop)
            self._set_time(t)
            enter, terminate = ctypes.c_bool(), ctypes.c_bool()
            self._call(
                "fmi3CompletedIntegratorStep", True, ctypes.byref(enter), ctypes.byref(terminate)
            )
            if terminate.value:
                raise SimulationError(f"{self.source} ({self.name}): the FMU terminated")
            time_event = t >= self._next_event - tol
            if state_event or time_event or enter.value:
                self._handle_event(t)

    def _integrate(self, t: float, t_stop: float) -> tuple[bool, float]:
        try:
            state_event, _, t_ret = self._solver.step(t, t_stop)
        except SimulationError:
            raise
        except Exception as exc:
            detail = self._rhs_error or str(exc)
            raise SimulationError(
                f"{self.source} ({self.name}): CVode failed on [{t:.6g}, {t_stop:.6g}] s ({detail})"
            ) from None
        return bool(state_event), t_ret

    def _handle_event(self, t: float) -> None:
        self._call("fmi3EnterEventMode")
        self._update_discrete_states()
        self._call("fmi3EnterContinuousTimeMode")
        self._solver.reset(t)

    def close(self) -> None:
        self._solver = None
        super().close()
