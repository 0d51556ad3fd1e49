"""Slaves: the units the master steps over one communication interval.

Every slave offers the same small interface (:class:`Slave`): variables by name, parameter
overrides before initialization, fast getters/setters bound to fixed value references, and
``do_step(t, h)``. Two FMI 2.0 implementations exist:

- :class:`CoSimSlave` drives a Co-Simulation FMU through fmpy's low-level ``FMU2Slave``
  (the ctypes functions are called directly, with preallocated arrays);
- :class:`ModelExchangeSlave` integrates a Model-Exchange-only FMU itself, with SUNDIALS
  CVode (BDF, through fmpy's bindings) re-initialised at every communication point because
  the held inputs jump there. Inputs whose slope is set are interpolated linearly inside
  the step, like a CS FMU with ``canInterpolateInputs``.

Every FMI call is marked on this process's breadcrumb (:mod:`vco_cosim.cosim.breadcrumb`)
before it is made and when it returns, so a supervising parent can name the FMU, the call
and the simulated time of a crash or a hang; FMUs are extracted under the run's temporary
folder (:func:`vco_cosim.cosim.isolation.temp_root`) when there is one.
"""

from __future__ import annotations

import ctypes
import itertools
import math
import shutil
import tempfile
import weakref
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from vco_cosim.cosim import breadcrumb
from vco_cosim.cosim.breadcrumb import CALL_ID, TIME
from vco_cosim.cosim.isolation import temp_root
from vco_cosim.errors import FmuError, SimulationError

Getter = Callable[[], Sequence[float]]
Setter = Callable[..., None]

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


@dataclass(frozen=True)
class Variable:
    """One scalar variable of a slave, as its model description declares it."""

    name: str
    vr: int
    causality: str
    variability: str
    type: str
    unit: str | None = None
    start: str | None = None
    #: resolved dimensions of an FMI 3.0 array, () for a scalar ((-1,) if unresolvable)
    shape: tuple[int, ...] = ()


class Slave(ABC):
    """What the master needs from a simulation unit (an FMU or a test fake)."""

    #: label of the slave in messages and instance names, e.g. "structure"
    name: str
    #: file the slave comes from, for messages
    source: str
    #: "cs", "me" or another tag of the implementation
    interface: str
    #: True if slopes set with :meth:`slope_setter` are used inside ``do_step``
    can_interpolate_inputs: bool
    variables: dict[str, Variable]

    @abstractmethod
    def set_parameters(self, values: dict[str, float]) -> None:
        """Set parameter values; only allowed before :meth:`initialize`."""

    @abstractmethod
    def initialize(self, start_time: float) -> None:
        """Leave initialization mode: the slave is ready to step from ``start_time``."""

    @abstractmethod
    def reset(self) -> None:
        """Back to the state before :meth:`set_parameters` / :meth:`initialize`."""

    @abstractmethod
    def real_getter(self, vrs: Sequence[int]) -> Getter:
        """A function returning the current values of ``vrs`` (an indexable buffer)."""

    @abstractmethod
    def real_setter(self, vrs: Sequence[int]) -> Setter:
        """A function ``set(*values)`` writing ``values`` to ``vrs``."""

    @abstractmethod
    def slope_setter(self, vrs: Sequence[int]) -> Setter:
        """A function ``set(*slopes)`` giving first time derivatives of inputs ``vrs``."""

    @abstractmethod
    def do_step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h``; raise :class:`SimulationError` on failure."""

    @abstractmethod
    def close(self) -> None:
        """Release the instance and any extracted files (idempotent)."""

    def fmi_handles(self) -> dict[str, int] | None:
        """Component and FMI 2.0 CS function addresses for the compiled loop, if any."""
        return None

    def fmi_binary(self) -> tuple[ctypes.CDLL, int] | None:
        """(loaded FMU library, instance address) of an FMI slave; None for a fake."""
        return None

    def __enter__(self) -> Slave:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def variables_of(model_description: Any) -> dict[str, Variable]:
    """The scalar variables of an fmpy model description, by name."""
    out = {}
    for v in model_description.modelVariables:
        unit = v.unit
        if unit is None and v.declaredType is not None:
            unit = getattr(v.declaredType, "unit", None)
        out[v.name] = Variable(
            name=v.name,
            vr=int(v.valueReference),
            causality=v.causality or "local",
            variability=v.variability or "continuous",
            type=v.type,
            unit=unit,
            start=v.start,
        )
    return out


def read_description(path: Path) -> Any:
    """fmpy's model description of ``path``, after the project's FMU checks (zip,
    modelDescription.xml, FMI 2.0 or 3.0, a binary for this platform); errors name the file."""
    from vco_cosim.fmu.inspect import open_fmu_description

    return open_fmu_description(path)


class _Logger:
    """FMI logger callbacks that keep each instance's error messages for error reports.

    fmpy's native logger proxy (which formats the variadic message) keeps one Python
    logger per process, so a single callback set is shared by every slave and messages are
    filed by instance name.
    """

    _shared: _Logger | None = None

    def __init__(self) -> None:
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )
        from fmpy.logging import addLoggerProxy

        self.messages: dict[str, list[str]] = {}
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(self.callbacks))

    @classmethod
    def shared(cls) -> _Logger:
        if cls._shared is None:
            cls._shared = cls()
        return cls._shared

    def _log(self, env: Any, instance: bytes, status: int, category: bytes, msg: bytes) -> None:
        if status >= 2:
            name = instance.decode("utf-8", "replace") if instance else ""
            text = msg.decode("utf-8", "replace") if msg else ""
            kept = self.messages.setdefault(name, [])
            kept.append(text)
            del kept[:-5]

    def last(self, instance: str) -> str:
        kept = self.messages.get(instance)
        return f": {kept[-1]}" if kept else ""

    def forget(self, instance: str) -> None:
        self.messages.pop(instance, None)


_INSTANCES = itertools.count(1)


class _FmiCalls:
    """What the FMI 2.0 and 3.0 slaves share: FMI calls marked on the breadcrumb, the
    error text of a failed call, and the clean-up of the instance and its extracted folder.
    ``fmi_prefix`` names the standard's functions (``fmi2`` or ``fmi3``)."""

    fmi_prefix = "fmi2"
    source: str
    name: str
    _crumb: Any
    _crumb_base: int
    _fmu: Any
    _tmp: str
    _initialized: bool

    def _code(self, call: str) -> int:
        """The breadcrumb code of ``call`` on this slave."""
        return self._crumb_base | CALL_ID[call]

    def _fmi(self, call: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)``, marked on the breadcrumb as the FMI function ``call``."""
        return breadcrumb.marked(self._crumb, self._code(call), fn)(*args, **kwargs)

    def last_message(self) -> str:
        raise NotImplementedError

    def _fail(self, what: str, status: int) -> None:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        raise SimulationError(
            f"{self.source} ({self.name}): {what} returned {self.fmi_prefix}"
            f"{label.capitalize()}{self.last_message()}"
        )

    def _forget_messages(self) -> None:
        """Drop what the FMU logged (its instance is gone)."""

    def close(self) -> None:
        fmu, self._fmu = self._fmu, None
        prefix = self.fmi_prefix
        if fmu is not None:
            try:
                if self._initialized:
                    terminate = getattr(fmu, f"{prefix}Terminate")
                    self._fmi(f"{prefix}Terminate", terminate, fmu.component)
            except Exception:  # terminating a failed instance may fail again
                pass
            try:
                if fmu.component is not None:
                    self._fmi(f"{prefix}FreeInstance", fmu.freeInstance)
                else:
                    self._fmi("dlclose", fmu.freeLibrary)
            except Exception:
                pass
        if self._tmp:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = ""
            self._forget_messages()

    def __del__(self) -> None:
        self.close()


class _FmiSlave(_FmiCalls, Slave):
    """Common part of the CS and ME slaves: extraction, instance, value access."""

    interface = "fmi"

    def __init__(self, path: Path, name: str, model_description: Any | None = None) -> None:
        self.path = Path(path)
        self.name = name
        self.source = self.path.name
        self.md = model_description or read_description(self.path)
        self.variables = variables_of(self.md)
        self._crumb = breadcrumb.active()
        self._crumb_base = self._crumb.register(f"{self.source} ({name})")
        self._tmp = tempfile.mkdtemp(prefix=f"vco-cosim-{name}-", dir=temp_root())
        # the extracted FMU goes with the slave even if close() is never called
        weakref.finalize(self, shutil.rmtree, self._tmp, True)
        self._fmu: Any = None
        self._log = _Logger.shared()
        self.instance_name = f"{name}#{next(_INSTANCES)}"
        self._initialized = False
        try:
            from fmpy import extract

            extract(str(self.path), unzipdir=self._tmp)
            self._crumb.reals[TIME] = math.nan
            self._fmu = self._fmi("dlopen", self._create)
            self._fmi("fmi2Instantiate", self._fmu.instantiate, callbacks=self._log.callbacks)
        except Exception as exc:
            self.close()
            if isinstance(exc, FmuError):
                raise
            raise FmuError(f"{self.source}: cannot instantiate the FMU ({exc})") from None
        self._comp = self._fmu.component
        dll = self._dll = self._fmu.dll
        self._get_real = dll.fmi2GetReal
        self._set_real = dll.fmi2SetReal

    def _marked(self, call: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        return breadcrumb.marked(self._crumb, self._code(call), fn)

    def _hot(self, call: str, fn: Any, kind: str) -> tuple[Callable[..., int], Any]:
        """(function, first argument) of a marked per-step FMI call (see hot_call)."""
        return breadcrumb.hot_call(self._crumb, self._code(call), fn, self._comp, kind)

    def fmi_binary(self) -> tuple[ctypes.CDLL, int]:
        """(fmpy's loaded library, the instance/component address): any FMI function of
        the FMU can be resolved from the library by name and called on the instance."""
        return self._dll, int(self._comp or 0)

    def last_message(self) -> str:
        """': <the FMU's last error message>' or ''."""
        return self._log.last(self.instance_name)

    @abstractmethod
    def _create(self) -> Any:
        """The fmpy FMU object (FMU2Slave or FMU2Model)."""

    def _call(self, what: str, fn: Callable[..., int], *args: Any) -> None:
        try:
            status = self._fmi(what.split("(", 1)[0], fn, *args)
        except Exception as exc:  # fmpy's wrappers raise FMICallException
            status = getattr(exc, "status", 3)
        if status > 1:
            self._fail(what, status)

    def set_parameters(self, values: dict[str, float]) -> None:
        if self._initialized:
            raise SimulationError(
                f"{self.source}: parameters can only be set before initialization"
            )
        for name, value in values.items():
            if name not in self.variables:
                raise FmuError(f"{self.source}: no parameter '{name}'")
            vr = (ctypes.c_uint * 1)(self.variables[name].vr)
            val = (ctypes.c_double * 1)(float(value))
            self._call(f"fmi2SetReal({name})", self._set_real, self._comp, vr, 1, val)

    def reset(self) -> None:
        if self._initialized:
            self._call("fmi2Reset", self._fmu.fmi2Reset, self._comp)
        self._initialized = False

    def _enter_init(self, start_time: float) -> None:
        fmu = self._fmu
        self._crumb.reals[TIME] = start_time
        self._call(
            "fmi2SetupExperiment", fmu.fmi2SetupExperiment, self._comp, 0, 0.0, start_time, 0, 0.0
        )
        self._call("fmi2EnterInitializationMode", fmu.fmi2EnterInitializationMode, self._comp)
        self._call("fmi2ExitInitializationMode", fmu.fmi2ExitInitializationMode, self._comp)
        self._initialized = True

    def real_getter(self, vrs: Sequence[int]) -> Getter:
        n = len(vrs)
        vr = (ctypes.c_uint * n)(*vrs)
        buf = (ctypes.c_double * n)()
        get, comp = self._hot("fmi2GetReal", self._get_real, "get_real")
        fail = self._fail

        def getter() -> Sequence[float]:
            status = get(comp, vr, n, buf)
            if status > 1:
                fail("fmi2GetReal", status)
            return buf

        return getter

    def real_setter(self, vrs: Sequence[int]) -> Setter:
        n = len(vrs)
        vr = (ctypes.c_uint * n)(*vrs)
        buf = (ctypes.c_double * n)()
        set_, comp = self._hot("fmi2SetReal", self._set_real, "set_real")
        fail = self._fail

        def setter(*values: float) -> None:
            buf[:] = values
            status = set_(comp, vr, n, buf)
            if status > 1:
                fail("fmi2SetReal", status)

        return setter

    def _forget_messages(self) -> None:
        self._log.forget(self.instance_name)


class CoSimSlave(_FmiSlave):
    """An FMI 2.0 Co-Simulation FMU stepped by its own solver (``fmi2DoStep``)."""

    interface = "cs"

    def _create(self) -> Any:
        from fmpy.fmi2 import FMU2Slave

        cs = self.md.coSimulation
        if cs is None:
            raise FmuError(f"{self.source}: the FMU has no Co-Simulation interface")
        self.can_interpolate_inputs = bool(cs.canInterpolateInputs)
        return FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self._tmp,
            modelIdentifier=cs.modelIdentifier,
            instanceName=self.instance_name,
        )

    def __init__(self, path: Path, name: str, model_description: Any | None = None) -> None:
        super().__init__(path, name, model_description)
        dll = self._fmu.dll
        self._do_step = dll.fmi2DoStep
        self._set_der = dll.fmi2SetRealInputDerivatives
        self._step, self._step_first = self._hot("fmi2DoStep", self._do_step, "do_step")

    def initialize(self, start_time: float) -> None:
        self._enter_init(start_time)

    def slope_setter(self, vrs: Sequence[int]) -> Setter:
        n = len(vrs)
        vr = (ctypes.c_uint * n)(*vrs)
        order = (ctypes.c_int * n)(*([1] * n))
        buf = (ctypes.c_double * n)()
        set_der, comp = self._hot("fmi2SetRealInputDerivatives", self._set_der, "set_der")
        fail = self._fail

        def setter(*slopes: float) -> None:
            buf[:] = slopes
            status = set_der(comp, vr, n, order, buf)
            if status > 1:
                fail("fmi2SetRealInputDerivatives", status)

        return setter

    def do_step(self, t: float, h: float) -> None:
        status = self._step(self._step_first, t, h, 1)
        if status > 1:
            self._fail(f"fmi2DoStep(t={t:.6g} s, h={h:.6g} s)", status)

    def fmi_handles(self) -> dict[str, int]:
        def addr(fn: Any) -> int:
            return ctypes.cast(fn, ctypes.c_void_p).value or 0

        return {
            "component": self._comp or 0,
            "get_real": addr(self._get_real),
            "set_real": addr(self._set_real),
            "set_real_input_derivatives": addr(self._set_der),
            "do_step": addr(self._do_step),
            "crumb_base": self._crumb_base,
        }


class _Inputs:
    """Inputs of an ME slave: held values plus optional slopes for interpolation."""

    def __init__(self) -> None:
        self.vrs: list[int] = []
        self.values: list[float] = []
        self.slopes: list[float] = []

    def slot(self, vr: int) -> int:
        if vr not in self.vrs:
            self.vrs.append(vr)
            self.values.append(0.0)
            self.slopes.append(0.0)
        return self.vrs.index(vr)


class _NoInput:
    """The ``input`` CVodeSolver wants for its root function (no events here)."""

    def apply(self, t: float) -> None:
        return None


@cache
def _cvode_class() -> type:
    """fmpy's CVodeSolver with a lean right-hand side (direct FMI calls, status checked)."""
    from fmpy.sundials import NV_DATA_S, CVodeSolver

    class _CVode(CVodeSolver):
        def __init__(self, rhs: Callable[..., int], **kwargs: Any) -> None:
            self._rhs = rhs
            self._data: dict[int, Any] = {}  # N_Vector -> its data (CVode's vectors live
            super().__init__(**kwargs)  # as long as the solver: allocated at CVodeInit)

        def _ptr(self, vec: Any) -> Any:
            key = vec if isinstance(vec, int) else ctypes.cast(vec, ctypes.c_void_p).value
            data = self._data.get(key)
            if data is None:
                data = self._data[key] = NV_DATA_S(vec)
            return data

        def f(self, t: float, y: Any, ydot: Any, user_data: Any) -> int:
            return self._rhs(t, self._ptr(y), self._ptr(ydot), self.nx)

    return _CVode


class ModelExchangeSlave(_FmiSlave):
    """A Model-Exchange FMU integrated by the master with CVode (BDF, dense Newton).

    The relative tolerance ``rtol`` applies to every state; the absolute tolerance is
    ``rtol`` times the state's nominal value (the FMU's ``nominal``). CVode is restarted
    at each communication point because the held inputs jump there. Time and state events
    are not supported: an FMU that declares event indicators is refused.
    """

    interface = "me"
    can_interpolate_inputs = True

    def __init__(
        self,
        path: Path,
        name: str,
        model_description: Any | None = None,
        rtol: float = 1e-9,
        max_internal_steps: int = 5000,
    ) -> None:
        super().__init__(path, name, model_description)
        self.rtol = float(rtol)
        self.max_internal_steps = int(max_internal_steps)
        self._inputs = _Inputs()
        self._inputs_vr: Any = None
        self._inputs_buf: Any = None
        self._t0 = 0.0
        self._solver: Any = None
        self._time = 0.0

    def _create(self) -> Any:
        from fmpy.fmi2 import FMU2Model

        me = self.md.modelExchange
        if me is None:
            raise FmuError(f"{self.source}: the FMU has no Model Exchange interface")
        if self.md.numberOfEventIndicators:
            raise FmuError(f"{self.source}: FMUs with event indicators are not supported (ME)")
        return FMU2Model(
            guid=self.md.guid,
            unzipDirectory=self._tmp,
            modelIdentifier=me.modelIdentifier,
            instanceName=self.instance_name,
        )

    def initialize(self, start_time: float) -> None:
        self._enter_init(start_time)
        fmu = self._fmu
        while True:
            flags = self._fmi("fmi2NewDiscreteStates", fmu.newDiscreteStates)
            if flags[1]:
                raise SimulationError(f"{self.source}: the FMU terminated during initialization")
            if not flags[0]:
                break
        self._fmi("fmi2EnterContinuousTimeMode", fmu.enterContinuousTimeMode)
        self._time = start_time
        self._create_solver(start_time)

    def _create_solver(self, start_time: float) -> None:
        fmu = self._fmu
        self._rhs_error = ""
        self._solver = _cvode_class()(
            rhs=self._rhs,
            nx=self.md.numberOfContinuousStates,
            nz=0,
            get_x=self._marked("fmi2GetContinuousStates", fmu.getContinuousStates),
            set_x=self._marked("fmi2SetContinuousStates", fmu.setContinuousStates),
            get_dx=self._marked("fmi2GetDerivatives", fmu.getDerivatives),
            get_z=self._marked("fmi2GetEventIndicators", fmu.getEventIndicators),
            get_nominals=self._marked(
                "fmi2GetNominalsOfContinuousStates", fmu.getNominalsOfContinuousStates
            ),
            set_time=self._set_time,
            input=_NoInput(),
            startTime=start_time,
            relativeTolerance=self.rtol,
            maxNumSteps=self.max_internal_steps,
        )

    def _rhs(self, t: float, y: Any, ydot: Any, nx: int) -> int:
        """der(x) at (t, y) with the inputs at t, straight through the FMI functions."""
        dll, comp, fmi = self._dll, self._comp, self._fmi
        self._crumb.reals[TIME] = t
        status = fmi("fmi2SetTime", dll.fmi2SetTime, comp, t)
        inp = self._inputs
        if status <= 1 and inp.vrs:
            dt = t - self._t0
            buf = self._inputs_buf
            for i, value in enumerate(inp.values):
                buf[i] = value + inp.slopes[i] * dt
            status = fmi("fmi2SetReal", self._set_real, comp, self._inputs_vr, len(inp.vrs), buf)
        if status <= 1:
            status = fmi("fmi2SetContinuousStates", dll.fmi2SetContinuousStates, comp, y, nx)
        if status <= 1:
            status = fmi("fmi2GetDerivatives", dll.fmi2GetDerivatives, comp, ydot, nx)
        if status > 1:
            self._rhs_error = f"derivatives failed at t={t:.9g} s{self.last_message()}"
            return -1
        return 0

    def _apply_inputs(self, t: float) -> None:
        inp = self._inputs
        if not inp.vrs:
            return
        dt = t - self._t0
        buf = self._inputs_buf
        for i, value in enumerate(inp.values):
            buf[i] = value + inp.slopes[i] * dt
        status = self._fmi(
            "fmi2SetReal", self._set_real, self._comp, self._inputs_vr, len(inp.vrs), buf
        )
        if status > 1:
            self._fail("fmi2SetReal", status)

    def _set_time(self, t: float) -> None:
        self._crumb.reals[TIME] = t
        self._fmi("fmi2SetTime", self._fmu.fmi2SetTime, self._comp, t)
        self._apply_inputs(t)

    def _input_slots(self, vrs: Sequence[int]) -> list[int]:
        inp = self._inputs
        slots = [inp.slot(vr) for vr in vrs]
        n = len(inp.vrs)
        self._inputs_vr = (ctypes.c_uint * n)(*inp.vrs)
        self._inputs_buf = (ctypes.c_double * n)()
        return slots

    def real_setter(self, vrs: Sequence[int]) -> Setter:
        inputs = [self.variables_by_vr(vr).causality == "input" for vr in vrs]
        if not all(inputs):
            return super().real_setter(vrs)
        slots = self._input_slots(vrs)
        inp = self._inputs
        direct = super().real_setter(vrs)

        def setter(*values: float) -> None:
            for slot, value in zip(slots, values, strict=True):
                inp.values[slot] = value
                inp.slopes[slot] = 0.0
            direct(*values)

        return setter

    def slope_setter(self, vrs: Sequence[int]) -> Setter:
        slots = self._input_slots(vrs)
        inp = self._inputs

        def setter(*slopes: float) -> None:
            for slot, slope in zip(slots, slopes, strict=True):
                inp.slopes[slot] = slope

        return setter

    def variables_by_vr(self, vr: int) -> Variable:
        for v in self.variables.values():
            if v.vr == vr and v.type == "Real":
                return v
        raise FmuError(f"{self.source}: no Real variable with value reference {vr}")

    def do_step(self, t: float, h: float) -> None:
        t_end = t + h
        self._t0 = t
        self._crumb.reals[TIME] = t
        solver = self._solver
        try:
            solver.reset(t)
            _, _, t_ret = solver.step(t, t_end)
        except SimulationError:
            raise
        except Exception as exc:
            detail = self._rhs_error or str(exc)
            raise SimulationError(
                f"{self.source} ({self.name}): CVode failed on [{t:.6g}, {t_end:.6g}] s ({detail})"
            ) from None
        if not math.isclose(t_ret, t_end, rel_tol=0.0, abs_tol=1e-9 * max(h, 1e-300)):
            raise SimulationError(f"{self.source}: CVode stopped at t={t_ret:.9g} s, not {t_end}")
        self._set_time(t_end)
        self._call(
            "fmi2CompletedIntegratorStep",
            self._fmu.fmi2CompletedIntegratorStep,
            self._comp,
            1,
            ctypes.byref(ctypes.c_int()),
            ctypes.byref(ctypes.c_int()),
        )
        self._time = t_end

    def close(self) -> None:
        self._solver = None
        super().close()
