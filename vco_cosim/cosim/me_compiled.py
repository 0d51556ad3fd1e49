"""Model Exchange at compiled speed: an ME FMU behind the compiled integrator ``c/me_adapter.c``.

:class:`CompiledMESlave` instantiates the FMU with fmpy, initialises it and runs the
initial event iteration in Python, then hands the instance to the adapter, a C struct
holding the FMU's function pointers and a Dormand-Prince 5(4) integrator with PI step
control, dense output and event handling. The adapter offers functions with the FMI 2.0
Co-Simulation signatures of the compiled master loop (``get_real``, ``set_real``,
``set_der``, ``do_step``), so :meth:`CompiledMESlave.fmi_handles` lets
:mod:`vco_cosim.cosim.fastpath` drive it with no Python in the loop; the slave's Python
getters, setters and ``do_step`` call the same functions.

Tolerances: ``rtol`` per state, absolute tolerance ``rtol * nominal`` (the FMU's nominals).
An FMU the explicit method cannot integrate (stiff) stops with one line that names the
``me_solver = "cvode"`` fallback.

FMI 3.0: :func:`compiled_fmi3_me` does the same for an FMI 3.0 ME FMU with scalar ports
(the set-up is the CVode slave's of :mod:`vco_cosim.cosim.slaves_fmi3`), and
:func:`compiled_fmi3_cs` gives an FMI 3.0 CS slave the ``cs3_*`` functions, so the compiled
loop drives it too (held inputs: FMI 3.0 CS takes no input derivatives, and the slave's
``can_interpolate_inputs = False`` keeps the master from sending slopes).
"""

from __future__ import annotations

import ctypes
import warnings
from ctypes import POINTER, c_char_p, c_double, c_int, c_long, c_void_p
from functools import cache
from pathlib import Path
from typing import Any

from vco_cosim.ckernel import load_kernel
from vco_cosim.cosim.breadcrumb import TIME, hot_call
from vco_cosim.cosim.slaves import Getter, Setter, _FmiSlave
from vco_cosim.errors import FmuError, SimulationError

SOURCE = Path(__file__).with_name("c") / "me_adapter.c"
#: me_adapter.c's error codes
ERR_FMI, ERR_STIFF, ERR_DIVERGED, ERR_TERMINATED, ERR_STEPS = 1, 2, 3, 4, 5

_FMI2_FUNCTIONS = (
    ("set_time", "fmi2SetTime"),
    ("set_states", "fmi2SetContinuousStates"),
    ("get_states", "fmi2GetContinuousStates"),
    ("get_derivatives", "fmi2GetDerivatives"),
    ("get_event_indicators", "fmi2GetEventIndicators"),
    ("get_nominals", "fmi2GetNominalsOfContinuousStates"),
    ("get_real", "fmi2GetReal"),
    ("set_real", "fmi2SetReal"),
    ("completed_integrator_step", "fmi2CompletedIntegratorStep"),
    ("enter_event_mode", "fmi2EnterEventMode"),
    ("new_discrete_states", "fmi2NewDiscreteStates"),
    ("enter_continuous_time_mode", "fmi2EnterContinuousTimeMode"),
)


class MEFunctions(ctypes.Structure):
    """me_adapter.c's ``me_fmi2``: the instance, its ME functions, the FMI version."""

    _fields_ = (
        [("component", c_void_p)]
        + [(field, c_void_p) for field, _ in _FMI2_FUNCTIONS]
        + [("fmi_version", c_int)]
    )


class CS3Adapter(ctypes.Structure):
    """me_adapter.c's ``cs3_adapter``: an FMI 3.0 CS instance behind FMI 2.0 CS signatures."""

    _fields_ = [
        ("component", c_void_p),
        ("get_float64", c_void_p),
        ("set_float64", c_void_p),
        ("do_step", c_void_p),
        ("slopes_requested", c_int),
        ("error_code", c_int),
        ("error_time", c_double),
        ("message", ctypes.c_char * 256),
    ]


@cache
def load_adapter() -> Any:
    """The compiled adapter (built on first use); OSError without a C compiler."""
    lib = load_kernel(SOURCE, "me_adapter")
    lib.me_new.restype = c_void_p
    lib.me_new.argtypes = [POINTER(MEFunctions), c_int, c_int, c_double, c_double]
    lib.me_free.argtypes = [c_void_p]
    lib.me_free.restype = None
    lib.me_sync.argtypes = [c_void_p]
    lib.me_set_time_event.argtypes = [c_void_p, c_int, c_double]
    lib.me_set_time_event.restype = None
    lib.me_error.restype = c_char_p
    lib.me_error.argtypes = [c_void_p, POINTER(c_int), POINTER(c_double)]
    lib.me_stats.argtypes = [c_void_p, POINTER(c_long)]
    lib.me_stats.restype = None
    lib.me_last_event.argtypes = [c_void_p]
    lib.me_last_event.restype = c_double
    lib.me_state.argtypes = [c_void_p, POINTER(c_double)]
    lib.me_state.restype = c_double
    return lib


def compiled_available() -> bool:
    """True if the adapter can be compiled and loaded here (else a warning: CVode runs)."""
    try:
        load_adapter()
    except OSError as exc:
        warnings.warn(
            f"compiled ME integrator unavailable ({exc}); using CVode", RuntimeWarning, stacklevel=2
        )
        return False
    return True


def _address(fn: Any) -> int:
    return ctypes.cast(fn, c_void_p).value or 0


#: breadcrumb names of the adapter's four functions, per FMI version
_CALL_NAMES = {
    2: ("fmi2GetReal", "fmi2SetReal", "fmi2SetRealInputDerivatives", "fmi2DoStep"),
    3: ("fmi3GetFloat64", "fmi3SetFloat64", "fmi3SetFloat64", "fmi3DoStep"),
}


class _Adapted:
    """What a slave behind an adapter shares: the adapter's four functions for both loops.

    Subclasses set ``_lib``, ``_prefix`` ("me" or "cs3"), ``_fmi_version`` and
    ``_adapter`` (the C struct's address), and define :meth:`step_failure`.
    """

    _adapter: int | None = None
    _prefix = "me"
    _fmi_version = 2
    _lib: Any
    _crumb: Any
    source: str
    name: str

    _code: Any  # the FMI slave class's breadcrumb code of a call
    step_failure: Any  # the one-line message of the last failure

    def _fn(self, what: str) -> Any:
        return getattr(self._lib, f"{self._prefix}_{what}")

    def _adapter_call(self, index: int, what: str, kind: str) -> tuple[Any, Any]:
        code = self._code(_CALL_NAMES[self._fmi_version][index])
        return hot_call(self._crumb, code, self._fn(what), self._adapter or 0, kind)

    def _checked(self, vrs: Any, index: int, what: str, kind: str) -> Any:
        """A getter (``kind`` get_real) or setter over the adapter's function ``what``."""
        n = len(vrs)
        vr = (ctypes.c_uint * n)(*vrs)
        buf = (c_double * n)()
        order = (c_int * n)(*([1] * n))
        f, first = self._adapter_call(index, what, kind)
        failure = self.step_failure

        def getter() -> Any:
            if f(first, vr, n, buf) > 1:
                raise SimulationError(failure())
            return buf

        def setter(*values: float) -> None:
            buf[:] = values
            status = f(first, vr, n, order, buf) if kind == "set_der" else f(first, vr, n, buf)
            if status > 1:
                raise SimulationError(failure())

        return getter if kind == "get_real" else setter

    def _adapted_getter(self, vrs: Any) -> Getter:
        return self._checked(vrs, 0, "get_real", "get_real")

    def _adapted_setter(self, vrs: Any) -> Setter:
        return self._checked(vrs, 1, "set_real", "set_real")

    def _adapted_slopes(self, vrs: Any) -> Setter:
        return self._checked(vrs, 2, "set_der", "set_der")

    def _adapted_step(self, t: float, h: float) -> None:
        self._crumb.reals[TIME] = t
        if self._step(self._step_first, t, h, 1) > 1:
            raise SimulationError(self.step_failure())

    def _bind(self) -> None:
        self._step, self._step_first = self._adapter_call(3, "do_step", "do_step")

    def fmi_handles(self) -> dict[str, int] | None:
        """The adapter as an FMI 2.0 CS slave for the compiled loop."""
        if not self._adapter:
            return None
        return {
            "component": self._adapter,
            "get_real": _address(self._fn("get_real")),
            "set_real": _address(self._fn("set_real")),
            "set_real_input_derivatives": _address(self._fn("set_der")),
            "do_step": _address(self._fn("do_step")),
            "crumb_base": self._crumb_base,  # type: ignore[attr-defined]
        }


class _AdaptedME(_Adapted):
    """The ME integrator part, for FMI 2.0 and 3.0 ME slaves."""

    rtol: float
    section: str
    md: Any
    variables: dict[str, Any]

    last_message: Any  # the FMI slave class's ': <FMU message>'
    _me_functions: Any  # the instance and its ME functions as MEFunctions

    def _start_adapter(self, start_time: float, next_event: tuple[bool, float]) -> None:
        """Hand the initialised instance (continuous-time mode) to a new adapter."""
        self._funcs = funcs = self._me_functions()
        funcs.fmi_version = self._fmi_version
        if not self.md.modelExchange.needsCompletedIntegratorStep:
            funcs.completed_integrator_step = None
        lib = self._lib
        self._free_adapter()
        nx, nz = self._sizes()
        self._adapter = lib.me_new(ctypes.byref(funcs), nx, nz, self.rtol, start_time)
        if not self._adapter:
            raise SimulationError(f"{self.source}: out of memory for the ME integrator")
        lib.me_set_time_event(self._adapter, int(next_event[0]), next_event[1])
        if lib.me_sync(self._adapter) > 1:
            raise SimulationError(self.step_failure())
        self._bind()

    def _sizes(self) -> tuple[int, int]:
        return self.md.numberOfContinuousStates, self.md.numberOfEventIndicators

    def step_failure(self) -> str:
        """The one-line message of the adapter's last failure ('' if none)."""
        if not self._adapter:
            return ""
        code, t = c_int(0), c_double(0.0)
        text = self._lib.me_error(self._adapter, ctypes.byref(code), ctypes.byref(t))
        if code.value == 0:
            return ""
        if code.value == ERR_STIFF:
            return (
                f"{self.source} ({self.name}) is too stiff for the compiled ME integrator at "
                f't = {t.value:.6g} s; set [{self.section}] me_solver = "cvode"'
            )
        detail = text.decode("utf-8", "replace")
        fmu_detail = self.last_message() if code.value == ERR_FMI else ""
        return f"{self.source} ({self.name}): {detail}{fmu_detail}"

    def stats(self) -> dict[str, int]:
        """Integrator counters: derivative evaluations, steps, rejected steps, events."""
        out = (c_long * 4)()
        if self._adapter:
            self._lib.me_stats(self._adapter, out)
        return dict(zip(("rhs", "steps", "rejected", "events"), out, strict=True))

    def last_event_time(self) -> float:
        """Time [s] of the last event the integrator handled (NaN before any)."""
        return self._lib.me_last_event(self._adapter) if self._adapter else float("nan")

    def _all_inputs(self, vrs: Any) -> bool:
        inputs = {v.vr for v in self.variables.values() if v.causality == "input"}
        return all(vr in inputs for vr in vrs)

    def _free_adapter(self) -> None:
        adapter, self._adapter = self._adapter, None
        if adapter:
            self._lib.me_free(adapter)


class CompiledMESlave(_AdaptedME, _FmiSlave):
    """An FMI 2.0 Model-Exchange FMU integrated by the compiled adapter (``c/me_adapter.c``).

    ``section`` names the configuration table in the stiffness message.
    """

    interface = "me"
    can_interpolate_inputs = True

    def __init__(
        self,
        path: Path,
        name: str,
        model_description: Any | None = None,
        rtol: float = 1e-9,
        section: str | None = None,
    ) -> None:
        self._lib = load_adapter()
        super().__init__(path, name, model_description)
        self.rtol = float(rtol)
        self.section = section or name

    def _create(self) -> Any:
        from fmpy.fmi2 import FMU2Model

        me = self.md.modelExchange
        if me is None:
            raise FmuError(f"{self.source}: the FMU has no Model Exchange interface")
        return FMU2Model(
            guid=self.md.guid,
            unzipDirectory=self._tmp,
            modelIdentifier=me.modelIdentifier,
            instanceName=self.instance_name,
        )

    def initialize(self, start_time: float) -> None:
        self._enter_init(start_time)
        next_event = self._initial_events()
        self._fmi("fmi2EnterContinuousTimeMode", self._fmu.enterContinuousTimeMode)
        self._start_adapter(start_time, next_event)

    def _initial_events(self) -> tuple[bool, float]:
        """The event iteration after initialization: (nextEventTimeDefined, nextEventTime)."""
        while True:
            flags = self._fmi("fmi2NewDiscreteStates", self._fmu.newDiscreteStates)
            if flags[1]:
                raise SimulationError(f"{self.source}: the FMU terminated during initialization")
            if not flags[0]:
                return bool(flags[4]), float(flags[5])

    def _me_functions(self) -> MEFunctions:
        funcs = MEFunctions()
        funcs.component = self._comp
        for field, fmi_name in _FMI2_FUNCTIONS:
            setattr(funcs, field, _address(getattr(self._dll, fmi_name)))
        return funcs

    def real_getter(self, vrs: Any) -> Getter:
        return self._adapted_getter(vrs)

    def real_setter(self, vrs: Any) -> Setter:
        if not self._all_inputs(vrs):
            return super().real_setter(vrs)
        return self._adapted_setter(vrs)

    def slope_setter(self, vrs: Any) -> Setter:
        return self._adapted_slopes(vrs)

    def do_step(self, t: float, h: float) -> None:
        self._adapted_step(t, h)

    def reset(self) -> None:
        self._free_adapter()
        super().reset()

    def close(self) -> None:
        self._free_adapter()
        super().close()


_FMI3_FUNCTIONS = {
    "set_time": "fmi3SetTime",
    "set_states": "fmi3SetContinuousStates",
    "get_states": "fmi3GetContinuousStates",
    "get_derivatives": "fmi3GetContinuousStateDerivatives",
    "get_event_indicators": "fmi3GetEventIndicators",
    "get_nominals": "fmi3GetNominalsOfContinuousStates",
    "get_real": "fmi3GetFloat64",
    "set_real": "fmi3SetFloat64",
    "completed_integrator_step": "fmi3CompletedIntegratorStep",
    "enter_event_mode": "fmi3EnterEventMode",
    "new_discrete_states": "fmi3UpdateDiscreteStates",
    "enter_continuous_time_mode": "fmi3EnterContinuousTimeMode",
}


def _scalar_vrs(slave: Any, vrs: Any) -> list[int]:
    """``vrs`` if none names an array element (the adapters take plain value references)."""
    if any(int(vr) >> 32 for vr in vrs):
        raise FmuError(
            f"{slave.source}: array-element ports need the CVode ME integrator;"
            f' set [{slave.section}] me_solver = "cvode"'
        )
    return [int(vr) for vr in vrs]


def has_array_ports(md: Any) -> bool:
    """True if an input or output of the FMI 3 model is an array: its elements have
    virtual value references, which the adapter does not take (CVode runs it instead)."""
    return any(
        getattr(v, "dimensions", None) and v.causality in ("input", "output")
        for v in md.modelVariables
    )


def _fmi3_classes() -> tuple[type, type]:
    """The FMI 3.0 slaves of :mod:`vco_cosim.cosim.slaves_fmi3` (imported on demand)."""
    from vco_cosim.cosim.slaves_fmi3 import Fmi3CoSimSlave, Fmi3ModelExchangeSlave

    return Fmi3CoSimSlave, Fmi3ModelExchangeSlave


def compiled_fmi3_me(path: Path, name: str, md: Any, rtol: float, section: str) -> Any:
    """An FMI 3.0 ME slave integrated by the compiled adapter."""
    _, base = _fmi3_classes()

    class CompiledFmi3MESlave(_AdaptedME, base):  # type: ignore[misc, valid-type]
        """FMI 3.0 Model Exchange, set up by the CVode slave's code, stepped by the adapter."""

        _fmi_version = 3

        def __init__(self) -> None:
            self._lib = load_adapter()
            base.__init__(self, path, name, md, rtol=rtol)
            self.section = section

        def initialize(self, start_time: float) -> None:
            self._enter_init(start_time)
            self._update_discrete_states()
            self._call("fmi3EnterContinuousTimeMode")
            nx, nz = ctypes.c_size_t(), ctypes.c_size_t()
            self._call("fmi3GetNumberOfContinuousStates", ctypes.byref(nx))
            self._call("fmi3GetNumberOfEventIndicators", ctypes.byref(nz))
            self._nx, self._nz = nx.value, nz.value
            defined = self._next_event != float("inf")
            self._start_adapter(start_time, (defined, self._next_event if defined else 0.0))

        def _sizes(self) -> tuple[int, int]:
            return self._nx, self._nz

        def _me_functions(self) -> MEFunctions:
            dll, comp = self.fmi_binary()
            funcs = MEFunctions()
            funcs.component = comp
            for field, fmi_name in _FMI3_FUNCTIONS.items():
                setattr(funcs, field, _address(getattr(dll, fmi_name)))
            return funcs

        def _all_inputs(self, vrs: Any) -> bool:
            return all(self._by_vr[vr].causality == "input" for vr in vrs)

        def real_getter(self, vrs: Any) -> Getter:
            return self._adapted_getter(_scalar_vrs(self, vrs))

        def real_setter(self, vrs: Any) -> Setter:
            vrs = _scalar_vrs(self, vrs)
            if not self._all_inputs(vrs):
                return base.real_setter(self, vrs)
            return self._adapted_setter(vrs)

        def slope_setter(self, vrs: Any) -> Setter:
            return self._adapted_slopes(_scalar_vrs(self, vrs))

        def do_step(self, t: float, h: float) -> None:
            self._adapted_step(t, h)

        def reset(self) -> None:
            self._free_adapter()
            base.reset(self)

        def close(self) -> None:
            self._free_adapter()
            base.close(self)

    return CompiledFmi3MESlave()


def compiled_fmi3_cs(path: Path, name: str, md: Any) -> Any:
    """An FMI 3.0 CS slave that the compiled loop can drive (through ``cs3_*``)."""
    base, _ = _fmi3_classes()

    class CompiledFmi3CoSimSlave(_Adapted, base):  # type: ignore[misc, valid-type]
        """FMI 3.0 Co-Simulation; no input derivatives, so inputs are held (as in Python)."""

        _fmi_version = 3
        _prefix = "cs3"

        def __init__(self) -> None:
            self._lib = load_adapter()
            self._cs = CS3Adapter()
            base.__init__(self, path, name, md)

        def initialize(self, start_time: float) -> None:
            base.initialize(self, start_time)
            dll, comp = self.fmi_binary()
            cs = self._cs = CS3Adapter()
            cs.component = comp
            cs.get_float64 = _address(dll.fmi3GetFloat64)
            cs.set_float64 = _address(dll.fmi3SetFloat64)
            cs.do_step = _address(dll.fmi3DoStep)
            self._adapter = ctypes.addressof(cs)  # the Python loop keeps base's calls

        def step_failure(self) -> str:
            cs = self._cs
            if not self._adapter or cs.error_code == 0:
                return ""
            detail = cs.message.decode("utf-8", "replace")
            fmu_detail = self.last_message() if cs.error_code == ERR_FMI else ""
            return f"{self.source} ({self.name}): {detail}{fmu_detail}"

        def reset(self) -> None:
            self._adapter = None
            base.reset(self)

        def close(self) -> None:
            self._adapter = None
            base.close(self)

    return CompiledFmi3CoSimSlave()


def bench_variants(duration: float = 1.0) -> list[tuple[str, Any]]:
    """``vco-cosim bench`` variants: the bench rig (RCO + proof-mass, LQR, 20 kHz) with the
    structure as Model Exchange, integrated by this module (``me-compiled``) or by CVode
    (``me-cvode``, the Python loop: ~700x slower, so keep its duration short)."""
    from vco_cosim.commands.bench import bench_config

    out = []
    for name, solver in (("me-compiled", "compiled"), ("me-cvode", "cvode")):
        cfg = bench_config(duration)
        assert cfg.structure is not None
        cfg.structure.interface = "me"
        cfg.structure.me_solver = solver
        out.append((name, cfg))
    return out
