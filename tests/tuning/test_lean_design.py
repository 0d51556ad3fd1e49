"""The lean design's C steps (tuning/lean_design.py) against the Python steps they replace,
each within the rounding its sums allow (derived below, with a 10x margin)."""

from __future__ import annotations

import numpy as np
import pytest

from vco_cosim.control import riccati
from vco_cosim.control.lqr import lqg_compensator, lqr_gain
from vco_cosim.errors import DesignError
from vco_cosim.tuning import lean_design
from vco_cosim.tuning.fast_loss import _controller_parts
from vco_cosim.tuning.linear_rig import controller_matrices
from vco_cosim.tuning.rco import LqrDesigner, _tustin_one_lu

U = riccati.UNIT_ROUNDOFF
TS = 5e-5

pytestmark = pytest.mark.skipif(lean_design._functions() is None, reason="no C compiler")


@pytest.fixture(scope="module")
def designer() -> LqrDesigner:
    return LqrDesigner(TS, lean=True)


def _weights(count: int, seed: int = 8) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.abs(1.0 + rng.standard_normal((count, 5))) * 10.0 ** rng.uniform(-3, 2, (count, 5))


def _schur_parts(plant, q: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """(U11 of the ordered Schur vectors whose U21 U11^-1 is the scaled P, the state
    scaling t of those coordinates: x = T z) by riccati's steps."""
    care = riccati.scaled_care(plant.A, plant.B2, np.diag(q), np.array([[r]]))
    g = care.B @ riccati.solve_r(care.R, care.B.T)
    u, _ = riccati._ordered_schur_vectors(riccati._hamiltonian(care.A, g, care.Q))
    n = plant.A.shape[0]
    return u[:n, :n], care.t


def test_gain_is_the_python_gain_to_the_rounding_of_the_solve(designer) -> None:
    """P~ = U21 U11^-1 (scaled coordinates, P = T^-1 P~ T^-1 exactly) by two backward-
    stable LU solves (numpy's, ours): each within ~3n u cond(U11) ||P~|| (normwise) of the
    exact one, so ||dP~|| <= 6n u cond(U11) ||P~|| and |dP_ij| <= ||dP~|| / (t_i t_j); K =
    -b'P / r (n terms) moves by at most (sum_i |b_i| |dP_ij| + n u |b|'|P|_j) / r."""
    plant, lp = designer._plant, designer._lean
    compared = 0
    for psi in _weights(60):
        q, r = psi[:4], float(psi[4])
        try:
            sol = lqr_gain(plant, q, r, max_refine=0)
        except DesignError:
            continue
        if lean_design.lean_loop(lp, psi) is None:
            continue
        n = q.size
        u11, t = _schur_parts(plant, q, r)
        dp_s = 6 * n * U * np.linalg.cond(u11) * np.linalg.norm(t[:, None] * sol.P * t[None, :])
        b = np.abs(plant.B2[:, 0])
        bound = (dp_s * np.sum(b / t) / t + n * U * (b @ np.abs(sol.P))) / r
        assert np.all(np.abs(_gain_of(lp, psi) - sol.K[0]) <= 10 * bound)
        compared += 1
    assert compared >= 40


def _gain_of(lp: lean_design.LeanPlant, psi: np.ndarray) -> np.ndarray:
    """K as the C steps leave it (lean_loop's workspace, before the compensator)."""
    fns = lean_design._functions()
    n = lp.a.shape[0]
    w = lean_design._Work(n)
    w.view["q"][:] = psi[:n]
    a, b2, _, _ = lean_design._plant_addresses(lp)
    fixed = (n, a, b2, w.ptr["q"], float(psi[n]))
    assert fns["lean_hamiltonian"](*fixed, w.ptr["h"], w.ptr["out"]) == 0
    assert lean_design._gain(fns, fixed, w)
    return w.view["k"].copy()


def test_compensator_is_the_python_map_to_the_rounding_of_its_solves(designer) -> None:
    """Given the same K: the continuous compensator takes the same operations (equal), the
    Tustin solves with M = I - (ts/2) Ac (LU, numpy's and ours) differ by at most
    2 x 3n u cond(M) relative normwise; Dd and the part's output row are n-term dot
    products of those (n u more)."""
    plant, lp = designer._plant, designer._lean
    for psi in _weights(30, seed=9):
        try:
            k = designer.gain(psi, refine=False)
        except DesignError:
            continue
        comp = lqg_compensator(plant, k, designer._L)
        ref = _tustin_one_lu(comp, TS)
        got = _c_compensator(lp, k[0])
        n = k.size
        cond = np.linalg.cond(np.eye(n) - 0.5 * TS * comp.A)
        tol = 10 * (6 * n * U * cond + n * U)
        for name in ("A", "B", "C", "D"):
            mine, theirs = getattr(got, name), getattr(ref, name)
            assert np.linalg.norm(mine - theirs) <= tol * np.linalg.norm(theirs)
        part = _controller_parts(*controller_matrices(ref))
        assert np.linalg.norm(got.split_part - part) <= tol * np.linalg.norm(part)


def _c_compensator(lp: lean_design.LeanPlant, k: np.ndarray) -> lean_design.PackedCompensator:
    w = lean_design._Work(lp.a.shape[0])
    w.view["k"][:] = k
    got = lean_design._compensator(lean_design._functions(), lp, w)
    assert got is not None
    return got


def test_split_part_is_that_of_its_own_matrices(designer) -> None:
    """dss_split_loss's part from the C step equals the one built from its matrices but for
    the output row's n-term dot products (n u relative each, here 10x)."""
    for psi in _weights(10, seed=3):
        got = lean_design.lean_loop(designer._lean, psi)
        if got is None:
            continue
        ref = _controller_parts(*controller_matrices(got))
        n = got.A.shape[0]
        np.testing.assert_allclose(got.split_part, ref, rtol=10 * n * U, atol=0.0)


@pytest.mark.parametrize("shift", [-1.0, -1e-3, 1e-3, 1.0])
def test_certificate_decides_as_certified_poles(shift) -> None:
    """Stable and unstable loops (eigenvalues moved across the axis) are accepted or
    refused alike by the C test and riccati.certified_poles."""
    rng = np.random.default_rng(4)
    fns = lean_design._functions()
    for _ in range(20):
        a = rng.standard_normal((4, 4))
        a = a - (np.max(np.linalg.eigvals(a).real) - shift) * np.eye(4)
        wr, wi, vl, vr, _ = riccati.lapack.dgeev(a, compute_vl=1, compute_vr=1)
        ptrs = [lean_design._addr(np.asfortranarray(x)) for x in (wr, wi, vl, vr)]
        c_ok = fns["lean_certify"](4, lean_design._addr(np.ascontiguousarray(a)), *ptrs) == 0
        try:
            riccati.certified_poles(a, "test")
            py_ok = True
        except DesignError:
            py_ok = False
        assert c_ok == py_ok == (shift < 0)


def test_the_loss_design_uses_the_c_steps(designer) -> None:
    loop = designer.loop(np.array([1.0, 1.0, 1.5, 1.0, 1e-4]))
    assert isinstance(loop, lean_design.PackedCompensator)


def test_where_the_c_steps_refuse_the_python_path_decides(designer, monkeypatch) -> None:
    import vco_cosim.tuning.rco as rco

    psi = np.array([1.0, 1.0, 1.5, 1.0, 1e-4])
    monkeypatch.setattr(rco, "lean_loop", lambda lp, p: None)
    loop = designer.loop(psi)
    ref = _tustin_one_lu(
        lqg_compensator(designer._plant, designer.gain(psi, False), designer._L), TS
    )
    assert not isinstance(loop, lean_design.PackedCompensator)
    for name in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(getattr(loop, name), getattr(ref, name))


def test_one_c_call_is_the_python_driven_steps_to_the_bit(designer) -> None:
    """LAPACK called from C (scipy's Cython exports) or through scipy's wrappers: the same
    routines on the same inputs, the same numbers, the same points refused."""
    if lean_design._lapack() is None:
        pytest.skip("scipy without cython_lapack")
    compared = 0
    for psi in _weights(80, seed=11):
        one = lean_design.lean_loop(designer._lean, psi)
        driven = lean_design.lean_loop_python_driven(designer._lean, psi)
        assert (one is None) == (driven is None)
        if one is not None:
            for name in ("A", "B", "C", "D", "split_part"):
                np.testing.assert_array_equal(getattr(one, name), getattr(driven, name))
            compared += 1
    assert compared >= 60


def test_capsules_of_another_signature_are_not_called(monkeypatch) -> None:
    """A scipy whose Cython LAPACK takes other arguments (e.g. 64-bit ints): not called."""
    if lean_design._lapack() is None:
        pytest.skip("scipy without cython_lapack")
    other = lean_design._SIGNATURES["dgeev"].replace("int *", "int64_t *")
    monkeypatch.setitem(lean_design._SIGNATURES, "dgeev", other)
    assert lean_design._lapack.__wrapped__() is None
    monkeypatch.setattr(lean_design, "_SIGNATURES", {"dgeevx": other})
    assert lean_design._lapack.__wrapped__() is None  # no such export


def test_without_the_capsules_the_loop_is_the_python_driven_ones_to_the_bit(
    designer, monkeypatch
) -> None:
    """No usable LAPACK capsule: lean_loop drives the same C steps through scipy's
    wrappers, the same numbers and the same points refused."""
    points = _weights(30, seed=5)
    one = [lean_design.lean_loop(designer._lean, psi) for psi in points]
    monkeypatch.setattr(lean_design, "_lapack", lambda: None)
    for psi, ref in zip(points, one, strict=True):
        got = lean_design.lean_loop(designer._lean, psi)
        assert (got is None) == (ref is None)
        if ref is not None:
            for name in ("A", "B", "C", "D", "split_part"):
                np.testing.assert_array_equal(getattr(got, name), getattr(ref, name))
