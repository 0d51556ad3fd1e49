"""The compiled master loop (``c/fastloop.c``) for FMI CS slaves and a library controller.

The controller runs in the C kernel of control/c (``vco_ctl``, every designed kind, see
control/cexport.py). The loop and the kernel are joined into one C source (kernel header,
kernel, loop: :func:`loop_source`, kept beside the libraries), compiled with ``gcc -O2``
on first use into a per-user cache folder (``$VCO_COSIM_CACHE`` or
``$XDG_CACHE_HOME/vco-cosim`` or ``~/.cache/vco-cosim``), named by the hash of that
source, and loaded with ctypes. Without a compiler :func:`load_library`
returns None and the master falls back to its Python loop (with a warning). The loop marks
every FMI call on the process's breadcrumb (:mod:`vco_cosim.cosim.breadcrumb`).
"""

from __future__ import annotations

import ctypes
import hashlib
import re
import warnings
from ctypes import POINTER, c_double, c_int, c_long, c_uint, c_void_p
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.atomic import write_text
from vco_cosim.ckernel import cache_dir, load_kernel
from vco_cosim.control import cexport
from vco_cosim.cosim import breadcrumb
from vco_cosim.cosim.signals import RECORD_SIGNALS
from vco_cosim.errors import ConfigError

SOURCE = Path(__file__).with_name("c") / "fastloop.c"
_KERNEL_INCLUDE = re.compile(r'^#include "[^"]*vco_ctl\.h"$', re.MULTILINE)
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


class CRecord(ctypes.Structure):
    #: double * in C; void * here, so that an address fills it without a ctypes cast
    _fields_ = [(name, c_void_p) for name in RECORD_SIGNALS]


def loop_source(source: Path = SOURCE, stem: str = "fastloop") -> Path:
    """One C file: the kernel's header and source, then the loop ``source`` (their includes
    of the header dropped), written once per content into the kernel cache folder."""
    parts = [path.read_text() for path in (*cexport.kernel_sources(), source)]
    text = "\n".join(_KERNEL_INCLUDE.sub("", part) for part in parts)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    path = cache_dir() / "src" / f"{stem}-{digest}.c"
    if not (path.is_file() and path.read_text() == text):
        write_text(path, text)
    return path


@cache
def load_library() -> Any | None:
    """The compiled loop, compiling it if needed; None (with a warning) if impossible."""
    try:
        lib = load_kernel(loop_source(), "fastloop")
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
        c_void_p,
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
    declare_kernel(lib)
    return lib


def declare_kernel(lib: Any) -> None:
    """The ctypes signatures of the controller kernel's functions in a loaded library."""
    lib.vco_ctl_struct_size.restype = c_long
    lib.vco_ctl_init.restype = c_int
    lib.vco_ctl_init.argtypes = [c_void_p, _PD, c_long]
    lib.vco_ctl_adaptive_external.argtypes = [c_void_p, c_int]
    lib.vco_ctl_adaptive_take_sum.restype = c_double
    lib.vco_ctl_adaptive_take_sum.argtypes = [c_void_p]
    lib.vco_ctl_adaptive_apply.argtypes = [c_void_p, _PD]
    lib.vco_ctl_adaptive_theta.argtypes = [c_void_p, _PD]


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


class KernelController:
    """A controller in the C kernel (``vco_ctl``), initialised from its parameter vector
    (cexport.controller_params) at its initial state."""

    def __init__(self, lib: Any, params: np.ndarray) -> None:
        self.lib = lib
        self.params = np.ascontiguousarray(params, dtype=float)
        self.memory = ctypes.create_string_buffer(int(lib.vco_ctl_struct_size()))
        status = lib.vco_ctl_init(self.address, _ptr(self.params), self.params.size)
        if status != 0:
            raise ValueError(f"vco_ctl_init refused the parameters (status {status})")

    @property
    def address(self) -> int:
        return ctypes.addressof(self.memory)

    @property
    def adaptive(self) -> bool:
        return int(self.params[1]) == cexport.KIND_ADAPTIVE_LQR

    def tune_externally(self) -> None:
        """VCO-LQR-A: the caller closes the evaluations (:func:`run_adaptive`)."""
        self.lib.vco_ctl_adaptive_external(self.address, 1)

    def take_sum(self) -> float:
        """VCO-LQR-A: sum of y² since the last call (then zero)."""
        return float(self.lib.vco_ctl_adaptive_take_sum(self.address))

    def theta(self) -> np.ndarray:
        """VCO-LQR-A: the iterate θ_k of the kernel's own tuning."""
        out = np.zeros(4)
        self.lib.vco_ctl_adaptive_theta(self.address, _ptr(out))
        return out

    def apply(self, theta: np.ndarray) -> None:
        """VCO-LQR-A: run at the gain (1 + θ) K_initial (5.8) from the next sample on."""
        self._theta = np.ascontiguousarray(theta, dtype=float)
        self.lib.vco_ctl_adaptive_apply(self.address, _ptr(self._theta))


def kernel_params(controller: Any) -> np.ndarray | None:
    """The kernel parameters of a library controller; None if it has no C kernel (a user's
    own Python controller: the Python loop runs it)."""
    try:
        return cexport.controller_params(controller, require_finite=False)
    except (ConfigError, AttributeError, ValueError, TypeError):
        return None


def kernel_controller(lib: Any, params: np.ndarray) -> KernelController | None:
    """The controller in the kernel; None if the kernel refuses it (e.g. a state larger
    than VCO_CTL_MAX_N)."""
    try:
        return KernelController(lib, params)
    except ValueError:
        return None


def record_struct(arrays: dict[str, np.ndarray], offset: int = 0) -> CRecord:
    """The recorder's arrays (from row ``offset`` on) as a C struct of pointers."""
    return CRecord(*[_address(arrays[name], offset) for name in RECORD_SIGNALS])


def _address(a: np.ndarray, offset: int) -> int:
    """The address of ``a[offset]`` (a contiguous float64 array)."""
    assert a.dtype == np.float64 and a.flags.c_contiguous and 0 <= offset <= a.size
    return a.ctypes.data + 8 * offset


def window_runner(ctrl: KernelController, controller: Any, run: Any) -> Any:
    """``run(k0, k1, j0, dist, noise)`` (steps k0..k1-1 from chunk row j0: run_chunk's
    status tuple) wrapped for VCO-LQR-A: the kernel runs the observer, the Python block
    closes every evaluation of m samples (with the kernel's sum of y²: NLSPSA, its guard)
    and hands the kernel the next gain, so ``history``/``evaluations`` come out as from the
    Python loop. Other kinds, and a law with no Python block (cosim/kernel_block.py:
    the kernel tunes itself): ``run`` itself."""
    if not ctrl.adaptive or not hasattr(controller, "close_window"):
        return run
    ctrl.tune_externally()
    ctrl.apply(controller.theta_applied)
    pending = [0]  # samples of the current evaluation already run

    def windows(k0: int, k1: int, j0: int, dist: np.ndarray, noise: np.ndarray) -> Any:
        k, result = k0, (DONE, k1, 0, 0)
        while k < k1:
            steps = min(controller.samples_to_switch - pending[0], k1 - k)
            result = run(k, k + steps, j0 + k - k0, dist, noise)
            if result[0] != DONE:
                return result
            pending[0] += steps
            if pending[0] == controller.samples_to_switch:
                ctrl.apply(controller.close_window(ctrl.take_sum(), pending[0]))
                pending[0] = 0
            k += steps
        return result

    return windows


def run_chunk(
    lib: Any,
    structure: CSlave,
    actuator: CSlave | None,
    ctrl: KernelController,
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
        ctrl.address,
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
