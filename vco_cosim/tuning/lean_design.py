"""The lean LQR design of the tuning's loss (:class:`~vco_cosim.tuning.rco.LqrDesigner`,
``lean``) with its arithmetic in C (``c/lqr_lean.c``): per SPSA point the steps of
:func:`~vco_cosim.control.riccati.siso_gain_unrefined` (the CARE (4.17) scaled by powers
of two, its ordered-Schur solution accepted unrefined by the backward error, the certified
closed loop), K of (4.16), the observer-based compensator and its one-LU Tustin map, and
``dss_split_loss``'s controller part of it, around the same LAPACK calls (dgebal, the
eigenvalues, dgees, dgeev) made from here.

Where the C path does not accept a point (no Schur solution, backward error, certificate)
the Python path decides, as before (:meth:`LqrDesigner.loop`'s fallback), so the two
accept the same points but at rounding-level edges. The numbers differ from the Python
path's by the rounding of its sums (the solves, the dot products; tests/tuning/
test_lean_design.py bounds each step).
"""

from __future__ import annotations

import re
from ctypes import c_double, c_long, c_void_p
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from scipy.linalg import lapack

from vco_cosim.ckernel import kernel_function
from vco_cosim.control.lqr import Compensator
from vco_cosim.control.riccati import _gees_lwork, _geev_lwork, _left_half_plane

SOURCE = Path(__file__).with_name("c") / "lqr_lean.c"
_P = c_void_p


@dataclass(frozen=True)
class PackedCompensator(Compensator):
    """A discrete compensator with ``dss_split_loss``'s controller part of it."""

    split_part: np.ndarray


@cache
def _functions() -> dict[str, Any] | None:
    """The compiled steps, or None (no compiler: the Python path runs)."""
    sig = {
        "lean_hamiltonian": [c_long, _P, _P, _P, c_double, _P, _P],
        "lean_scaled_hamiltonian": [c_long, _P, _P, _P, c_double, c_double, c_double, _P,
                                    _P, _P],
        "lean_gain": [c_long, _P, _P, _P, c_double, c_double, c_double, _P, _P, _P, _P, _P],
        "lean_certify": [c_long, _P, _P, _P, _P, _P],
        "lean_compensator": [c_long, _P, _P, _P, c_double, _P, _P, c_double, _P, _P, _P, _P,
                             _P],
        "lean_design": [_P, _P, c_long, _P, _P, _P, c_double, _P, c_double, _P, c_double,
                        _P, _P, _P, _P, _P, _P],
    }  # fmt: skip
    out = {}
    for name, args in sig.items():
        fn = kernel_function(SOURCE, "lqr_lean", name, args, "-O2")
        if fn is None:
            return None
        out[name] = fn
    return out


def _addr(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


@dataclass(frozen=True)
class LeanPlant:
    """The fixed parts of the design: A, B2, Cy, Du of (2.8), the Kalman gain L, Ts."""

    a: np.ndarray
    b2: np.ndarray
    cy: np.ndarray
    du: float
    l_gain: np.ndarray
    ts: float

    @classmethod
    def of(cls, plant: Any, l_gain: np.ndarray, ts: float) -> LeanPlant:
        def c(x: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(x, dtype=float).copy()

        return cls(c(plant.A), c(plant.B2[:, 0]), c(plant.Cy[0]), float(plant.Du),
                   c(l_gain[:, 0]), float(ts))  # fmt: skip


#: addresses of a LeanPlant's arrays in this process (the plant kept alive with them)
_ADDRESSES: dict[int, tuple[LeanPlant, tuple[int, ...]]] = {}


def _plant_addresses(lp: LeanPlant) -> tuple[int, ...]:
    entry = _ADDRESSES.get(id(lp))
    if entry is None or entry[0] is not lp:
        entry = (lp, tuple(_addr(x) for x in (lp.a, lp.b2, lp.cy, lp.l_gain)))
        _ADDRESSES[id(lp)] = entry
    return entry[1]


class _Work:
    """One evaluation's arrays, views of one buffer (one address to ask for)."""

    def __init__(self, n: int) -> None:
        cp = (n + 4) // 4 * 4
        sizes = {"h": 4 * n * n, "hs": 4 * n * n, "q": n, "out": 2, "so": 2, "t": n,
                 "k": n, "a_cl": n * n, "eta": 1, "ad": n * n, "bd": n, "cd": n, "dd": 1,
                 "part": (n + 1) * cp + 1}  # fmt: skip
        self.buf = np.empty(sum(sizes.values()))
        base, at = _addr(self.buf), 0
        self.ptr: dict[str, int] = {}
        self.view: dict[str, np.ndarray] = {}
        for name, size in sizes.items():
            self.ptr[name] = base + 8 * at
            self.view[name] = self.buf[at : at + size]
            at += size


#: the C signatures lqr_lean.c's prototypes assume, as scipy's capsules name them (its
#: Cython types d = double, dselect2 = int (d *, d *)): another ABI (e.g. 64-bit ints) is
#: not called, the steps are then driven from Python
_SIGNATURES = {
    "dgebal": "void (char *, int *, d *, int *, int *, int *, d *, int *)",
    "dgeev": "void (char *, char *, int *, d *, int *, d *, d *, d *, int *, d *, int *, d *, "
    "int *, int *)",
    "dgees": "void (char *, char *, dselect2 *, int *, d *, int *, int *, d *, d *, d *, "
    "int *, d *, int *, int *, int *)",
}
_PYX_TYPE = re.compile(r"__pyx_t_\w*?cython_lapack_")


@cache
def _lapack() -> tuple[Any, Any] | None:
    """(pointers to dgebal, dgeev, dgees; their workspace sizes for the RCO's order) as
    scipy exports them for Cython, or None (then the steps are driven from Python)."""
    import ctypes

    ptrs = _capsule_pointers()
    if ptrs is None:
        return None
    n = _ORDER
    lwork = (ctypes.c_int * 3)(max(4 * 2 * n, 1), _gees_lwork(2 * n), _geev_lwork(n))
    return (c_void_p * 3)(*ptrs), lwork


def _capsule_pointers() -> list[int] | None:
    """The addresses of scipy's Cython dgebal, dgeev, dgees, or None where scipy has no
    such exports or they are not of :data:`_SIGNATURES`."""
    import ctypes

    try:
        from scipy.linalg import cython_lapack

        api = ctypes.PyDLL(None)  # the C API, its prototypes set here (not ctypes.pythonapi)
        api.PyCapsule_GetName.restype = ctypes.c_char_p
        api.PyCapsule_GetName.argtypes = [ctypes.py_object]
        api.PyCapsule_GetPointer.restype = ctypes.c_void_p
        api.PyCapsule_GetPointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
        ptrs = []
        for name, signature in _SIGNATURES.items():
            cap = cython_lapack.__pyx_capi__[name]
            c_name = api.PyCapsule_GetName(cap)
            if _PYX_TYPE.sub("", c_name.decode()) != signature:
                return None
            ptrs.append(api.PyCapsule_GetPointer(cap, c_name))
    except (ImportError, AttributeError, KeyError, OSError, TypeError, ValueError):
        return None
    return ptrs if all(ptrs) else None


_ORDER = 4  # the design plant's order (actuator + VCO, (2.8))


def lean_loop(lp: LeanPlant, psi: np.ndarray) -> PackedCompensator | None:
    """The discrete compensator for ψ (Q = diag ψ1..4, R = ψ5), or None where the C path
    does not accept it unrefined (the caller's Python path then decides)."""
    fns, lap = _functions(), _lapack()
    if fns is not None and lap is not None and lp.a.shape[0] == _ORDER and lp.b2.ndim == 1:
        return _in_c(fns["lean_design"], lap, lp, psi)
    return lean_loop_python_driven(lp, psi)


def _in_c(fn: Any, lap: tuple[Any, Any], lp: LeanPlant, psi: np.ndarray) -> Any:
    """lean_loop in one C call (the LAPACK routines called from C)."""
    n = lp.a.shape[0]
    w = _Work(n)
    w.view["q"][:] = psi[:n]
    a, b2, cy, l_gain = _plant_addresses(lp)
    p = w.ptr
    status = fn(
        lap[0], lap[1], n, a, b2, cy, lp.du, l_gain, lp.ts, p["q"], float(psi[n]), p["k"],
        p["ad"], p["bd"], p["cd"], p["dd"], p["part"],
    )  # fmt: skip
    if status != 0:
        return None
    v = w.view
    return PackedCompensator(v["ad"].reshape(n, n), v["bd"].reshape(n, 1), v["cd"].reshape(1, n),
                             v["dd"].reshape(1, 1), v["part"])  # fmt: skip


def lean_loop_python_driven(lp: LeanPlant, psi: np.ndarray) -> PackedCompensator | None:
    """:func:`lean_loop` with the LAPACK calls made from Python (scipy's wrappers)."""
    fns = _functions()
    if fns is None or lp.b2.ndim != 1:
        return None
    n = lp.a.shape[0]
    w = _Work(n)
    w.view["q"][:] = psi[:n]
    a, b2, _, _ = _plant_addresses(lp)
    fixed = (n, a, b2, w.ptr["q"], float(psi[n]))
    if fns["lean_hamiltonian"](*fixed, w.ptr["h"], w.ptr["out"]) != 0:
        return None
    if not _gain(fns, fixed, w):
        return None
    return _compensator(fns, lp, w)


def _gain(fns: dict[str, Any], fixed: tuple, w: _Work) -> bool:
    """K into ``w``, through the LAPACK steps; False where a step does not accept."""
    n = fixed[0]
    ba, _, _, scale, info = lapack.dgebal(w.view["h"].reshape(2 * n, 2 * n), scale=1, permute=0)
    if info != 0:
        return False
    wr, wi, info = _eigenvalues(ba)
    if info != 0:
        return False
    rho = float(np.max(np.hypot(wr, wi)))
    w.view["t"][:] = scale[:n]
    fns["lean_scaled_hamiltonian"](*fixed, float(w.view["out"][0]), rho, w.ptr["t"],
                                   w.ptr["hs"], w.ptr["so"])  # fmt: skip
    _, n_stable, _, _, u, _, info = lapack.dgees(
        _left_half_plane, w.view["hs"].reshape(2 * n, 2 * n), lwork=_gees_lwork(2 * n), sort_t=1
    )
    if info != 0 or n_stable != n:
        return False
    so = w.view["so"]
    args = (float(so[0]), float(so[1]), w.ptr["t"], _addr(np.asfortranarray(u)), w.ptr["k"],
            w.ptr["a_cl"], w.ptr["eta"])  # fmt: skip
    if fns["lean_gain"](*fixed, *args) != 0:
        return False
    a_cl = w.view["a_cl"].reshape(n, n)
    wr, wi, vl, vr, info = lapack.dgeev(a_cl, compute_vl=1, compute_vr=1, lwork=_geev_lwork(n))
    if info != 0:
        return False
    ptrs = (_addr(wr), _addr(wi), _addr(np.asfortranarray(vl)), _addr(np.asfortranarray(vr)))
    return fns["lean_certify"](n, w.ptr["a_cl"], *ptrs) == 0


def _eigenvalues(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """(wr, wi, info) of LAPACK dgeev without vectors."""
    wr, wi, _, _, info = lapack.dgeev(a, compute_vl=0, compute_vr=0)
    return wr, wi, info


def _compensator(fns: dict[str, Any], lp: LeanPlant, w: _Work) -> PackedCompensator | None:
    n = lp.a.shape[0]
    a, b2, cy, l_gain = _plant_addresses(lp)
    p = w.ptr
    status = fns["lean_compensator"](
        n, a, b2, cy, lp.du, p["k"], l_gain, lp.ts, p["ad"], p["bd"], p["cd"], p["dd"], p["part"]
    )
    if status != 0:
        return None
    v = w.view
    return PackedCompensator(v["ad"].reshape(n, n), v["bd"].reshape(n, 1), v["cd"].reshape(1, n),
                             v["dd"].reshape(1, 1), v["part"])  # fmt: skip
