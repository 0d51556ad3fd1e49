"""The compiled master loop (``c/fastloop.c``) for FMI CS slaves and a linear controller.

The C source is compiled with ``gcc -O2`` on first use into a per-user cache folder
(``$VCO_COSIM_CACHE`` or ``$XDG_CACHE_HOME/vco-cosim`` or ``~/.cache/vco-cosim``), named
by the hash of the source, and loaded with ctypes. Without a compiler :func:`load_library`
returns None and the master falls back to its Python loop (with a warning). The loop marks
every FMI call on the process's breadcrumb (:mod:`vco_cosim.cosim.breadcrumb`).
"""

from __future__ import annotations

import ctypes
import warnings
from ctypes import POINTER, c_double, c_int, c_long, c_uint, c_void_p
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.ckernel import load_kernel
from vco_cosim.cosim import breadcrumb
from vco_cosim.cosim.signals import RECORD_SIGNALS

SOURCE = Path(__file__).with_name("c") / "fastloop.c"
DONE, DIVERGED, FMI_ERROR = 0, 1, 2
CALLS = {
    1: ("structure", "fmi2GetReal"),
    2: ("actuator", "fmi2SetReal"),
    3: ("actuator", "fmi2GetReal"),
    4: ("structure", "fmi2SetReal"),
    5: ("structure", "fmi2SetRealInputDerivatives"),
    6: ("structure", "fmi2DoStep"),
    7: ("actuator", "fmi2DoStep"),
    8: ("actuator", "fmi2SetRealInputDerivatives"),
}
_PD = POINTER(c_double)


class CSlave(ctypes.Structure):
    _fields_ = [
        ("component", c_void_p),
        ("get_real", c_void_p),
        ("set_real", c_void_p),
        ("set_der", c_void_p),
        ("do_step", c_void_p),
        ("out_vr", c_uint * 3),
        ("in_vr", c_uint * 3),
        ("crumb_base", c_long),
    ]


class CController(ctypes.Structure):
    _fields_ = [
        ("n", c_long),
        ("A", _PD),
        ("B", _PD),
        ("C", _PD),
        ("D", c_double),
        ("xi", _PD),
        ("work", _PD),
    ]


class CRecord(ctypes.Structure):
    _fields_ = [(name, _PD) for name in RECORD_SIGNALS]


@cache
def load_library() -> Any | None:
    """The compiled loop, compiling it if needed; None (with a warning) if impossible."""
    try:
        lib = load_kernel(SOURCE, "fastloop")
    except OSError as exc:
        warnings.warn(
            f"compiled master loop unavailable ({exc}); using the Python loop",
            RuntimeWarning,
            stacklevel=2,
        )
        return None
    fn = lib.vco_run
    fn.restype = c_int
    fn.argtypes = [
        POINTER(CSlave),
        POINTER(CSlave),
        POINTER(CController),
        _PD,
        _PD,
        c_double,
        c_long,
        c_long,
        c_double,
        c_int,
        POINTER(CRecord),
        POINTER(c_long),
        POINTER(c_int),
        POINTER(c_int),
        c_void_p,
    ]
    return lib


def c_slave(handles: dict[str, int], out_vr: list[int], in_vr: list[int]) -> CSlave:
    """A C view of one slave: component, FMI function addresses, value references."""
    s = CSlave()
    s.component = handles["component"]
    s.get_real = handles["get_real"]
    s.set_real = handles["set_real"]
    s.set_der = handles["set_real_input_derivatives"]
    s.do_step = handles["do_step"]
    s.crumb_base = handles.get("crumb_base", 0)
    for i, vr in enumerate(out_vr):
        s.out_vr[i] = vr
    for i, vr in enumerate(in_vr):
        s.in_vr[i] = vr
    return s


def _ptr(a: np.ndarray) -> Any:
    assert a.dtype == np.float64 and a.flags.c_contiguous
    return a.ctypes.data_as(_PD)


class LinearState:
    """A linear controller's matrices and state, as contiguous arrays for C."""

    def __init__(self, A: Any, B: Any, C: Any, D: Any) -> None:
        self.A = np.ascontiguousarray(np.atleast_2d(np.asarray(A, dtype=float)))
        n = 0 if self.A.size == 0 else self.A.shape[0]
        self.A = self.A.reshape(n, n)
        self.B = np.ascontiguousarray(np.asarray(B, dtype=float).reshape(n))
        self.C = np.ascontiguousarray(np.asarray(C, dtype=float).reshape(n))
        self.D = float(np.asarray(D, dtype=float).reshape(()))
        self.xi = np.zeros(max(n, 1))
        self.work = np.zeros(max(n, 1))
        self.c = CController(
            n,
            _ptr(self.A) if n else _ptr(self.xi),
            _ptr(self.B) if n else _ptr(self.xi),
            _ptr(self.C) if n else _ptr(self.xi),
            self.D,
            _ptr(self.xi),
            _ptr(self.work),
        )


def record_struct(arrays: dict[str, np.ndarray]) -> CRecord:
    """The recorder's arrays as a C struct of pointers."""
    return CRecord(*[_ptr(arrays[name]) for name, _ in CRecord._fields_])


def run_chunk(
    lib: Any,
    structure: CSlave,
    actuator: CSlave | None,
    ctrl: LinearState,
    dist: np.ndarray,
    noise: np.ndarray,
    h: float,
    k_begin: int,
    k_end: int,
    bound: float,
    flags: int,
    rec: CRecord,
) -> tuple[int, int, int, int]:
    """Run steps k_begin .. k_end-1: (status, k_stop, failed call, FMI status).

    ``dist`` (d_k_begin .. d_k_end), ``noise`` and the record ``rec`` hold this chunk only:
    row 0 is step k_begin.
    """
    k_stop, call, status = c_long(0), c_int(0), c_int(0)
    act = ctypes.byref(actuator) if actuator is not None else None
    result = lib.vco_run(
        ctypes.byref(structure),
        act,
        ctypes.byref(ctrl.c),
        _ptr(dist),
        _ptr(noise),
        h,
        k_begin,
        k_end,
        bound,
        int(flags),
        ctypes.byref(rec),
        ctypes.byref(k_stop),
        ctypes.byref(call),
        ctypes.byref(status),
        breadcrumb.active().address,
    )
    return result, k_stop.value, call.value, status.value
