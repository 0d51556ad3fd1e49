"""The breadcrumb: which FMU call this process is in, kept in a page of shared memory.

Before every FMI call a slave adds 1 to a sequence number and stores the call's code
(``slave index << 8 | call id``, see :data:`CALLS`); when the call returns it stores the
negated code. ``fmi2DoStep`` (and the compiled loop, once per step) also stores the
simulated time. A supervising parent (:mod:`vco_cosim.cosim.isolation`) that forked this
process before the FMUs were opened reads the same page when its worker dies or stops
making progress, and names the FMU, the call and the time.

Layout of the page (native int64 / double):

====== =========================================================================
offset field
====== =========================================================================
0      ``seq``: +1 before every call (the watchdog sees progress by it)
8      ``state``: +code while a call runs, -code once it returned, 0 before any
16     ``t``: simulated time [s] of the call (NaN before initialisation)
24     number of registered labels
256    labels ("file (role)", UTF-8, NUL-terminated), 128 bytes each, index 1, 2, ...
====== =========================================================================

The compiled loop (``c/fastloop.c``, ``vco_crumb``) writes the first three fields; its
call ids are the positions of the same names in :data:`CALLS` (a test checks them). The
Python slaves' per-step calls go through small C trampolines (``c/marked.c``,
:func:`hot_call`) that do the marks, as stores in Python cost about as much as the ctypes
call they mark.
"""

from __future__ import annotations

import ctypes
import math
import mmap
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from vco_cosim.ckernel import load_kernel

#: FMI functions (and library loading) a breadcrumb can name; the id is the position
CALLS: tuple[str, ...] = (
    "",
    "dlopen",
    "fmi2Instantiate",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2GetReal",
    "fmi2SetReal",
    "fmi2SetRealInputDerivatives",
    "fmi2DoStep",
    "fmi2Terminate",
    "fmi2FreeInstance",
    "dlclose",
    "fmi2Reset",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetNominalsOfContinuousStates",
    "fmi2CompletedIntegratorStep",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2EnterEventMode",
    "fmi2GetDirectionalDerivative",
    # FMI 3.0 (appended: the ids above are fixed by c/fastloop.c)
    "fmi3Instantiate",
    "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode",
    "fmi3GetFloat64",
    "fmi3SetFloat64",
    "fmi3DoStep",
    "fmi3Terminate",
    "fmi3FreeInstance",
    "fmi3Reset",
    "fmi3SetTime",
    "fmi3SetContinuousStates",
    "fmi3GetContinuousStates",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators",
    "fmi3GetNominalsOfContinuousStates",
    "fmi3CompletedIntegratorStep",
    "fmi3UpdateDiscreteStates",
    "fmi3EnterContinuousTimeMode",
    "fmi3EnterEventMode",
    "fmi3GetNumberOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetDirectionalDerivative",
    "fmi3EnterConfigurationMode",
    "fmi3ExitConfigurationMode",
    "fmi3SetInt8",
    "fmi3SetUInt8",
    "fmi3SetInt16",
    "fmi3SetUInt16",
    "fmi3SetInt32",
    "fmi3SetUInt32",
    "fmi3SetInt64",
    "fmi3SetUInt64",
)
CALL_ID = {name: i for i, name in enumerate(CALLS)}
SIZE = 8192
SEQ, STATE, TIME, COUNT = 0, 1, 2, 3  # int64/double slots
LABEL_OFFSET, LABEL_BYTES = 256, 128
MAX_LABELS = (SIZE - LABEL_OFFSET) // LABEL_BYTES


@dataclass(frozen=True)
class Where:
    """What a breadcrumb says: the last call, whether it is still running, and when."""

    label: str
    call: str
    in_call: bool
    t: float
    seq: int

    def time_text(self) -> str:
        """'t = 0.0100 s' (more digits when four decimals would round), '' before t exists."""
        if not math.isfinite(self.t):
            return ""
        text = f"{self.t:.4f}"
        if abs(float(text) - self.t) > 1e-9 * max(1.0, abs(self.t)):
            text = f"{self.t:.6g}"
        return f"t = {text} s"


class Breadcrumb:
    """One page of anonymous shared memory (a forked child's stores reach the parent)."""

    def __init__(self) -> None:
        self.memory = mmap.mmap(-1, SIZE)  # MAP_SHARED | MAP_ANONYMOUS
        self.ints = memoryview(self.memory).cast("q")
        self.reals = memoryview(self.memory).cast("d")
        self.reals[TIME] = math.nan
        self.address = ctypes.addressof(ctypes.c_char.from_buffer(self.memory))

    def register(self, label: str) -> int:
        """The code base (index << 8) of the slave ``label``, e.g. 'sdof.fmu (structure)'."""
        data = label.encode("utf-8", "replace")[: LABEL_BYTES - 1]
        count = self.ints[COUNT]
        for index in range(1, min(count, MAX_LABELS) + 1):
            if self._label_bytes(index) == data:
                return index << 8
        index = count % MAX_LABELS + 1
        start = LABEL_OFFSET + (index - 1) * LABEL_BYTES
        self.memory[start : start + LABEL_BYTES] = data.ljust(LABEL_BYTES, b"\0")
        self.ints[COUNT] = count + 1
        return index << 8

    def _label_bytes(self, index: int) -> bytes:
        start = LABEL_OFFSET + (index - 1) * LABEL_BYTES
        return self.memory[start : start + LABEL_BYTES].split(b"\0", 1)[0]

    def enter(self, code: int, t: float | None = None) -> None:
        """Mark the start of the call ``code`` (at simulated time ``t``, if given)."""
        if t is not None:
            self.reals[TIME] = t
        self.ints[SEQ] += 1
        self.ints[STATE] = code

    def leave(self, code: int) -> None:
        """Mark the return of the call ``code``."""
        self.ints[STATE] = -code

    def progress(self) -> tuple[int, int]:
        """(seq, state): unchanged while the process is stuck in one call."""
        return self.ints[SEQ], self.ints[STATE]

    def where(self) -> Where | None:
        """The last call recorded, or None when no FMU call was ever made."""
        state = self.ints[STATE]
        if state == 0:
            return None
        code = abs(state)
        index, call = code >> 8, code & 0xFF
        label = self._label_bytes(index).decode("utf-8", "replace") if index else ""
        name = CALLS[call] if call < len(CALLS) else f"FMI call {call}"
        return Where(label or "an FMU", name, state > 0, self.reals[TIME], self.ints[SEQ])


_active: Breadcrumb | None = None


def active() -> Breadcrumb:
    """The breadcrumb slaves of this process write to (a private one unless isolated)."""
    global _active
    if _active is None:
        _active = Breadcrumb()
    return _active


def activate(crumb: Breadcrumb) -> None:
    """Make ``crumb`` the breadcrumb of this process (the isolated worker, after fork)."""
    global _active
    _active = crumb


def marked(crumb: Breadcrumb, code: int, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` with the call ``code`` marked on ``crumb`` around it."""
    ints = crumb.ints

    def call(*args: Any, **kwargs: Any) -> Any:
        ints[SEQ] += 1
        ints[STATE] = code
        try:
            return fn(*args, **kwargs)
        finally:
            ints[STATE] = -code

    return call


# --- marked calls in C, for the Python slaves' per-step calls ----------------------------

SOURCE = Path(__file__).with_name("c") / "marked.c"
_PD, _PU = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_uint)


class MarkedCall(ctypes.Structure):
    """``vco_marked`` of c/marked.c: the FMU function, its component, the crumb, the code."""

    _fields_ = [
        ("fn", ctypes.c_void_p),
        ("component", ctypes.c_void_p),
        ("crumb", ctypes.c_void_p),
        ("code", ctypes.c_long),
    ]


_ARGTYPES = {
    "get_real": [_PU, ctypes.c_size_t, _PD],
    "set_real": [_PU, ctypes.c_size_t, _PD],
    "set_der": [_PU, ctypes.c_size_t, ctypes.POINTER(ctypes.c_int), _PD],
    "do_step": [ctypes.c_double, ctypes.c_double, ctypes.c_int],
}


@cache
def marked_kernel() -> Any | None:
    """The compiled trampolines of c/marked.c, or None without a C compiler."""
    try:
        lib = load_kernel(SOURCE, "marked")
    except OSError:
        return None
    for kind, args in _ARGTYPES.items():
        fn = getattr(lib, f"vco_marked_{kind}")
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.POINTER(MarkedCall), *args]
    return lib


def hot_call(crumb: Breadcrumb, code: int, fn: Any, component: int, kind: str) -> tuple:
    """``(call, first)``: ``call(first, *args)`` is ``fn(component, *args)`` with the call
    ``code`` marked on ``crumb`` (in C when it can be compiled). ``kind``: get_real,
    set_real, set_der or do_step (the FMI 2.0 signature of ``fn``)."""
    lib = marked_kernel()
    if lib is None:
        return (_marked_step if kind == "do_step" else marked)(crumb, code, fn), component
    address = ctypes.cast(fn, ctypes.c_void_p).value
    handle = MarkedCall(address, component, crumb.address, code)
    return getattr(lib, f"vco_marked_{kind}"), ctypes.byref(handle)


def _marked_step(crumb: Breadcrumb, code: int, fn: Any) -> Callable[..., int]:
    """fmi2DoStep marked in Python, with the time before and after (as c/marked.c)."""
    step, reals = marked(crumb, code, fn), crumb.reals

    def call(component: Any, t: float, h: float, no_prior: int) -> int:
        reals[TIME] = t
        status = step(component, t, h, no_prior)
        reals[TIME] = t + h
        return status

    return call
