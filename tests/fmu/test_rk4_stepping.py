"""CS doStep by RK4 substeps on the model split at its time part (codegen.time_split,
vco_core.c): the same numbers as the textbook loop, and caches that never outlive what
they were computed from."""

from __future__ import annotations

import platform
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from test_fmu_validation import open_fmu

from vco_cosim.fmu import codegen
from vco_cosim.fmu import manifest as mf
from vco_cosim.fmu.modelica_ode import ExplicitOde, load_ode
from vco_cosim.paths import modelica_dir

__all__ = ["open_fmu"]  # the fixture, used by name below

REPO_FMUS = Path(__file__).resolve().parents[2] / "fmus"
H, MAX_STEP = 5e-5, 1e-5
#: IEEE double operations in the same order give the same bits; the CasADi VM and the
#: generated C share the process's libm. Elsewhere allow rounding (a compiler may contract).
EXACT = platform.machine() in ("x86_64", "AMD64")


def _assert_same(a: np.ndarray, b: np.ndarray) -> None:
    if EXACT:
        np.testing.assert_array_equal(a, b)
    else:
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-300)


@pytest.fixture(scope="module")
def library_odes() -> dict[str, ExplicitOde]:
    """The time-varying library models (stepping = rk4) as explicit ODEs."""
    build = mf.read_build_manifest(modelica_dir() / "build.toml")
    wanted = ("sdof_ramp", "tv2dof")
    return {
        e.name: load_ode(e.name, e.class_name, build.modelica_files())
        for e in build.fmus
        if e.name in wanted
    }


def _random_point(ode: ExplicitOde, rng: np.random.Generator) -> tuple:
    p = np.array([v.start for v in ode.parameters], dtype=float)
    return (
        rng.uniform(0.0, 30.0),
        rng.normal(size=ode.x.numel()) * 1e-3,
        rng.normal(size=ode.u.numel()),
        p * rng.uniform(0.5, 1.5, size=p.size),
    )


def test_time_split_extracts_the_time_varying_terms(library_odes) -> None:
    """The masses / stiffness of S2 and S3 go into q; what remains is free of time."""
    for name, ode in library_odes.items():
        tq, rhsq, odeq, zq = codegen.time_split(ode)
        assert tq.numel_out(0) >= 1, name
        assert ca.depends_on(tq(ode.t, ode.p), ode.t), name
        q = ca.SX.sym("q", tq.numel_out(0))
        assert not ca.depends_on(rhsq(ode.t, ode.x, ode.u, ode.p, q), ode.t), name
        assert odeq.n_out() == 3, name
        assert zq.n_out() == 1 and zq.numel_out(0) == ode.z.numel(), name


def test_time_split_gives_the_bits_of_the_unsplit_model(library_odes) -> None:
    rng = np.random.default_rng(7)
    for ode in library_odes.values():
        tq, rhsq, odeq, zq = codegen.time_split(ode)
        fun = ode.functions()
        for _ in range(50):
            t, x, u, p = _random_point(ode, rng)
            q = tq(t, p)
            _assert_same(np.array(rhsq(t, x, u, p, q)), np.array(fun["rhs"](t, x, u, p)))
            split = odeq(t, x, u, p, q)
            whole = fun["ode"](t, x, u, p)
            for a, b in zip(split, whole, strict=True):
                _assert_same(np.array(a), np.array(b))
            _assert_same(np.array(zq(t, x, u, p, q)), np.array(whole[1]))  # z alone


def _textbook_rk4(ode: ExplicitOde, x: np.ndarray, u0, du, p, t0: float, h: float):
    """Classical RK4 in ceil(h / MAX_STEP) substeps, inputs u0 + du (t - t0), in the
    operation order of the C loop it must equal."""
    rhs = ode.functions()["rhs"]
    n = max(1, int(np.ceil(h / MAX_STEP - 1e-9)))
    dt = h / n

    def f(t: float, xs: np.ndarray) -> np.ndarray:
        return np.array(rhs(t, xs, u0 + du * (t - t0), p)).ravel()

    for s in range(n):
        ts = t0 + float(s) * dt
        k1 = f(ts + 0.0 * dt, x)
        k2 = f(ts + 0.5 * dt, x + (0.5 * dt) * k1)
        k3 = f(ts + 0.5 * dt, x + (0.5 * dt) * k2)
        k4 = f(ts + 1.0 * dt, x + (1.0 * dt) * k3)
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def _drive(fmu, ode: ExplicitOde, steps: int, params: dict[str, float]) -> list:
    """Step the FMU and the textbook loop side by side with ramped inputs."""
    names = [v.name for v in ode.states]
    inputs = [v.name for v in ode.inputs]
    p = np.array([params.get(v.name, v.start) for v in ode.parameters], dtype=float)
    x = np.zeros(len(names))
    rng = np.random.default_rng(3)
    pairs = []
    for k in range(steps):
        u0, du = rng.normal(size=len(inputs)), rng.normal(size=len(inputs)) * 1e3
        fmu.set(**dict(zip(inputs, u0, strict=True)))
        fmu.fmu.setRealInputDerivatives([fmu.vr[n] for n in inputs], [1] * len(inputs), du)
        fmu.fmu.doStep(k * H, H)
        x = _textbook_rk4(ode, x, u0, du, p, k * H, H)
        pairs.append((np.array(fmu.get(*names)), x.copy()))
    return pairs


def test_rk4_doStep_equals_the_textbook_loop(library_odes, open_fmu) -> None:
    """The checked-in S2 and S3 FMUs: time parts shared between stages and steps, same bits."""
    for name, ode in library_odes.items():
        path = REPO_FMUS / f"{name}.fmu"
        if not path.is_file():
            pytest.skip(f"no checked-in {path}")
        fmu = open_fmu(path)
        # a fast time variation, so that every stage time matters
        params = {"t_ramp_end": 2e-3} if name == "sdof_ramp" else {"mass_period": 2e-3}
        fmu.start(**params)
        for got, want in _drive(fmu, ode, 60, params):
            _assert_same(got, want)


def _tv2dof_run(fmu, first: int, last: int) -> np.ndarray:
    """Steps first .. last - 1 with outputs read after each (as the master does)."""
    fmu.set(F_disturbance=1.0)
    for k in range(first, last):
        fmu.fmu.doStep(k * H, H)
        fmu.get("a")
    return np.array(fmu.get("x", "v", "x2", "v2"))


def test_time_parts_do_not_outlive_a_reset_or_a_restored_state(open_fmu) -> None:
    """q = g(t, p) is cached by time; after a reset with other parameters, or restoring a
    state that holds other parameters, at a time whose q is cached, q is made afresh."""
    path = REPO_FMUS / "tv2dof.fmu"
    if not path.is_file():
        pytest.skip(f"no checked-in {path}")
    slow, fast = {"mass_period": 1.0}, {"mass_period": 2e-3}
    ref_slow, ref_fast = open_fmu(path), open_fmu(path)
    ref_slow.start(**slow)
    ref_fast.start(**fast)
    want_slow, want_fast = _tv2dof_run(ref_slow, 0, 40), _tv2dof_run(ref_fast, 0, 20)

    fmu = open_fmu(path)
    fmu.start(**slow)
    _tv2dof_run(fmu, 0, 20)
    saved = fmu.fmu.getFMUstate()  # t = 20 H, slow masses
    fmu.fmu.reset()
    fmu.start(**fast)
    np.testing.assert_array_equal(_tv2dof_run(fmu, 0, 20), want_fast)  # q(20 H) now cached
    fmu.fmu.setFMUstate(saved)
    np.testing.assert_array_equal(_tv2dof_run(fmu, 20, 40), want_slow)
    assert not np.array_equal(want_slow, _tv2dof_run(ref_fast, 20, 40))  # masses matter
    fmu.fmu.freeFMUstate(saved)


def test_z_alone_gives_the_bits_of_the_whole_output_update() -> None:
    """zq (what an output read evaluates, vco_update_z) is odeq's z bit for bit, on the
    linear models the exact stepping serves too (the actuator's z needs no der(x))."""
    build = mf.read_build_manifest(modelica_dir() / "build.toml")
    rng = np.random.default_rng(11)
    for e in (e for e in build.fmus if e.name in ("actuator", "sdof", "chain2dof")):
        ode = load_ode(e.name, e.class_name, build.modelica_files())
        tq, _, odeq, zq = codegen.time_split(ode)
        for _ in range(50):
            t, x, u, p = _random_point(ode, rng)
            q = tq(t, p)
            _assert_same(np.array(zq(t, x, u, p, q)), np.array(odeq(t, x, u, p, q)[1]))
