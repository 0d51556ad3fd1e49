"""The built FMUs: fmpy validation, CS/ME simulation, accuracy, and the FMI wrapper itself."""

from __future__ import annotations

import ctypes
import json
import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

REPO_FMUS = Path(__file__).resolve().parents[2] / "fmus"
M, K, C = 1.2, 1.0e6, 10.95


def _repo_fmus() -> list[Path]:
    manifest = REPO_FMUS / "manifest.json"
    if not manifest.is_file():
        return []
    return [REPO_FMUS / e["file"] for e in json.loads(manifest.read_text())["fmus"]]


def _sdof_fmus(built: Path) -> list[Path]:
    repo = REPO_FMUS / "sdof.fmu"
    return [built / "sdof.fmu"] + ([repo] if repo.is_file() else [])


def sdof_step_response(t: np.ndarray, m: float = M, k: float = K, c: float = C) -> np.ndarray:
    """Displacement of m x'' + c x' + k x = 1 N (step at t = 0), zero initial state."""
    wn = math.sqrt(k / m)
    zeta = c / (2.0 * math.sqrt(k * m))
    wd = wn * math.sqrt(1.0 - zeta**2)
    decay = np.exp(-zeta * wn * t)
    return (1.0 / k) * (
        1.0 - decay * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    )


class _Fmu:
    """A low-level fmpy instance of an FMU (Co-Simulation or Model Exchange)."""

    def __init__(self, path: Path, unzipdir: Path, kind: str = "cs") -> None:
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.dir = extract(str(path), unzipdir=str(unzipdir))
        cls = FMU2Slave if kind == "cs" else FMU2Model
        self.fmu = cls(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="test",
        )
        self.fmu.instantiate()

    def set(self, **values: float) -> None:
        self.fmu.setReal([self.vr[k] for k in values], list(values.values()))

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal([self.vr[n] for n in names])

    def start(self, t0: float = 0.0, **params: float) -> None:
        self.fmu.setupExperiment(startTime=t0)
        self.set(**params)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture
def open_fmu(tmp_path: Path):
    opened: list[_Fmu] = []

    def _open(path: Path, kind: str = "cs") -> _Fmu:
        f = _Fmu(path, tmp_path / f"{path.stem}-{kind}-{len(opened)}", kind)
        opened.append(f)
        return f

    yield _open
    for f in opened:
        f.close()


# ---- every FMU: validation and simulation -------------------------------------------------


def _all_fmus(built: Path) -> list[Path]:
    return sorted(built.glob("*.fmu")) + _repo_fmus()


def test_every_fmu_validates_and_simulates(built: Path) -> None:
    fmus = _all_fmus(built)
    assert len(fmus) >= 4
    for path in fmus:
        assert validate_fmu(str(path)) == [], path
        md = read_model_description(str(path))
        assert md.coSimulation and md.modelExchange, path
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        start = {inputs[-1]: 1.0} if inputs else {}
        cs = simulate_fmu(
            str(path),
            fmi_type="CoSimulation",
            stop_time=0.02,
            output_interval=5e-5,
            start_values=start,
        )
        me = simulate_fmu(
            str(path),
            fmi_type="ModelExchange",
            solver="CVode",
            relative_tolerance=1e-8,
            stop_time=0.02,
            output_interval=5e-5,
            start_values=start,
        )
        assert len(cs) == len(me) == 401, path
        for name in cs.dtype.names[1:]:
            assert np.all(np.isfinite(cs[name])), (path, name)
            scale = np.max(np.abs(cs[name])) + 1e-30
            assert np.max(np.abs(cs[name] - me[name])) <= 1e-3 * scale, (path, name)


def test_sources_rebuild_with_fmpy(built: Path, tmp_path: Path) -> None:
    """sources/ is complete: fmpy's CMake build reproduces a working binary."""
    from fmpy.build import build_platform_binary

    if shutil.which("cmake") is None:
        pytest.skip("cmake not installed")
    unzip = tmp_path / "chain"
    with zipfile.ZipFile(built / "chain.fmu") as zf:
        zf.extractall(unzip)
    (unzip / "binaries" / "linux64" / "chain.so").unlink()
    build_platform_binary(str(unzip.resolve()))
    assert (unzip / "binaries" / "linux64" / "chain.so").is_file()
    start = {"F_disturbance": 1.0}
    a = simulate_fmu(str(unzip), stop_time=0.01, output_interval=5e-5, start_values=start)
    b = simulate_fmu(
        str(built / "chain.fmu"), stop_time=0.01, output_interval=5e-5, start_values=start
    )
    for name in a.dtype.names:
        np.testing.assert_allclose(a[name], b[name], rtol=1e-12, atol=1e-300)


def test_every_c_file_of_the_sources_compiles_into_one_library(tmp_path: Path) -> None:
    """An importer that compiles every .c in sources/ (not only <SourceFiles>) links: the
    generated model code, included by vco_core.c, is shipped as a .inc."""
    import subprocess

    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    fmu = Path(__file__).resolve().parents[2] / "fmus" / "actuator.fmu"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp_path)
    sources = tmp_path / "sources"
    c_files = sorted(str(p) for p in sources.glob("*.c"))
    assert len(c_files) >= 3 and not list(sources.glob("model_casadi.c"))
    lib = tmp_path / "all.so"
    cmd = ["gcc", "-shared", "-fPIC", "-O1", f"-I{sources}", "-o", str(lib), *c_files, "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert ctypes.CDLL(str(lib)).fmi2DoStep  # the linked library exports the FMI API


# ---- SDOF accuracy against the analytic step response -------------------------------------


@pytest.mark.parametrize("which", ["test", "library"])
def test_sdof_step_response_accuracy(built: Path, which: str) -> None:
    fmus = _sdof_fmus(built)
    if which == "library" and len(fmus) < 2:
        pytest.skip("no checked-in fmus/sdof.fmu")
    path = str(fmus[0 if which == "test" else 1])
    params = {"m": M, "k": K, "c": C}
    step = np.array(
        [(0.0, 0.0, 1.0), (1.0, 0.0, 1.0)],
        dtype=[("time", float), ("F_actuator", float), ("F_disturbance", float)],
    )
    cs = simulate_fmu(
        path,
        fmi_type="CoSimulation",
        stop_time=0.1,
        output_interval=5e-5,
        start_values=params,
        input=step,
        output=["x", "v", "a"],
    )
    me = simulate_fmu(
        path,
        fmi_type="ModelExchange",
        solver="CVode",
        relative_tolerance=1e-8,
        stop_time=0.1,
        output_interval=5e-5,
        start_values=params,
        input=step,
        output=["x", "v", "a"],
    )
    for res, bound in ((cs, 1e-5), (me, 1e-4)):
        exact = sdof_step_response(res["time"])
        err = np.max(np.abs(res["x"] - exact)) / np.max(np.abs(exact))
        assert err <= bound, (res is cs, err)
    # the acceleration output is the acceleration of the same motion (direct feedthrough)
    a_exact = (
        1.0
        - K * sdof_step_response(cs["time"])
        - C * np.gradient(sdof_step_response(cs["time"]), cs["time"])
    ) / M
    assert np.max(np.abs(cs["a"][5:-5] - a_exact[5:-5])) <= 1e-3 * np.max(np.abs(a_exact))


def test_sdof_other_parameters_are_respected(built: Path) -> None:
    path = str(built / "sdof.fmu")
    step = np.array(
        [(0.0, 0.0, 1.0), (1.0, 0.0, 1.0)],
        dtype=[("time", float), ("F_actuator", float), ("F_disturbance", float)],
    )
    res = simulate_fmu(
        path,
        stop_time=0.05,
        output_interval=5e-5,
        input=step,
        start_values={"m": 1.5, "k": 1.3e6, "c": 12.0},
    )
    exact = sdof_step_response(res["time"], 1.5, 1.3e6, 12.0)
    assert np.max(np.abs(res["x"] - exact)) <= 1e-5 * np.max(exact)


# ---- ModelStructure ------------------------------------------------------------------------


def test_model_structure_of_sdof(built: Path) -> None:
    md = read_model_description(str(built / "sdof.fmu"))
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert deps["x"] == ["q"] and deps["v"] == ["qd"]
    assert deps["a"] == ["F_actuator", "F_disturbance", "q", "qd"]
    der = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.derivatives}
    assert der == {"der(q)": ["qd"], "der(qd)": ["F_actuator", "F_disturbance", "q", "qd"]}
    byname = {v.name: v for v in md.modelVariables}
    assert float(byname["q"].nominal) == 1e-4 and byname["der(q)"].derivative.name == "q"
    assert byname["m"].causality == "parameter" and byname["m"].variability == "fixed"
    assert byname["m"].start == "1.2"
    assert [v.valueReference for v in md.modelVariables] == list(range(len(md.modelVariables)))
    cs = md.coSimulation
    assert cs.canHandleVariableCommunicationStepSize and cs.canInterpolateInputs
    assert cs.maxOutputDerivativeOrder == 0
    assert md.defaultExperiment.stepSize == "5e-05"


def test_library_structures_have_feedthrough_only_in_acceleration() -> None:
    if not _repo_fmus():
        pytest.skip("no checked-in FMUs")
    for path in _repo_fmus():
        md = read_model_description(str(path))
        roles = {u.variable.name: {d.causality for d in u.dependencies} for u in md.outputs}
        if "a" in roles:
            assert "input" not in roles["x"] and "input" not in roles["v"], path
            assert "input" in roles["a"], path
        if "F" in roles:
            assert "input" in roles["F"], path


# ---- the C wrapper -------------------------------------------------------------------------


def test_doStep_uses_ceil_h_over_max_step_rk4_substeps(built_rk4: Path, open_fmu) -> None:
    one, many = open_fmu(built_rk4 / "sdof.fmu"), open_fmu(built_rk4 / "sdof.fmu")
    for f in (one, many):
        f.start()
        f.set(F_disturbance=1.0)
    one.fmu.doStep(0.0, 5e-5)  # max_step = 1e-5: 5 RK4 substeps
    for k in range(5):
        many.fmu.doStep(k * 1e-5, 1e-5)
    a, b = one.get("q", "qd"), many.get("q", "qd")
    np.testing.assert_allclose(a, b, rtol=1e-13)
    # one long step (1000 substeps) is as accurate as the analytic solution allows
    long = open_fmu(built_rk4 / "sdof.fmu")
    long.start()
    long.set(F_disturbance=1.0)
    long.fmu.doStep(0.0, 1e-2)
    assert abs(long.get("x")[0] - sdof_step_response(np.array(1e-2))) < 1e-12


def test_input_derivatives_interpolate_linearly(built: Path, open_fmu) -> None:
    """A ramp F = s t through fmi2SetRealInputDerivatives vs. a reference ODE solution."""
    slope, h, n = 2000.0, 1e-3, 20

    def rhs(t: float, y: np.ndarray) -> list[float]:
        return [y[1], (slope * t - K * y[0] - C * y[1]) / M]

    ref = solve_ivp(rhs, (0, n * h), [0, 0], rtol=1e-12, atol=1e-18, t_eval=[n * h]).y[0, -1]
    results = {}
    for mode in ("interpolated", "held"):
        f = open_fmu(built / "sdof.fmu")
        f.start()
        for k in range(n):
            f.set(F_disturbance=slope * k * h)
            if mode == "interpolated":
                f.fmu.setRealInputDerivatives([f.vr["F_disturbance"]], [1], [slope])
            f.fmu.doStep(k * h, h)
        results[mode] = f.get("x", "F_disturbance")
    assert abs(results["interpolated"][0] - ref) <= 1e-9 * abs(ref)
    assert abs(results["held"][0] - ref) >= 1e-3 * abs(ref)  # holding really is worse
    # after the step the input sits at its end value (slope reset: held from then on)
    assert results["interpolated"][1] == pytest.approx(slope * n * h)


def test_negative_step_and_late_parameter_are_rejected(built: Path, open_fmu) -> None:
    f = open_fmu(built / "sdof.fmu")
    f.start()
    with pytest.raises(FMICallException):
        f.fmu.doStep(0.0, -1e-5)
    with pytest.raises(FMICallException):
        f.set(m=2.0)  # fixed parameter after initialization
    f.fmu.doStep(0.0, 1e-4)  # the instance is still usable


def test_fmu_state_roundtrip(built: Path, open_fmu) -> None:
    f = open_fmu(built / "sdof.fmu")
    f.start()
    f.set(F_disturbance=1.0)
    f.fmu.doStep(0.0, 1e-3)
    state = f.fmu.getFMUstate()
    blob = f.fmu.serializeFMUstate(state)
    x1 = f.get("x", "v")
    f.fmu.doStep(1e-3, 1e-3)
    x2 = f.get("x", "v")
    f.fmu.setFMUstate(state)
    assert f.get("x", "v") == x1
    f.fmu.doStep(1e-3, 1e-3)
    assert f.get("x", "v") == x2
    restored = f.fmu.deSerializeFMUstate(blob)
    f.fmu.setFMUstate(restored)
    assert f.get("x", "v") == x1
    f.fmu.freeFMUstate(state)
    f.fmu.freeFMUstate(restored)


def test_directional_derivatives_are_the_jacobian(built: Path, open_fmu) -> None:
    f = open_fmu(built / "sdof.fmu")
    f.start(m=2.0, k=5e5, c=3.0)
    vr = f.vr
    known = [vr["q"], vr["qd"], vr["F_actuator"], vr["F_disturbance"]]
    unknown = [vr["der(q)"], vr["der(qd)"], vr["x"], vr["a"]]
    jac = np.array(
        [f.fmu.getDirectionalDerivative(unknown, known, list(np.eye(4)[j])) for j in range(4)]
    ).T
    expected = np.array(
        [
            [0, 1, 0, 0],
            [-5e5 / 2, -3 / 2, 1 / 2, 1 / 2],
            [1, 0, 0, 0],
            [-5e5 / 2, -3 / 2, 1 / 2, 1 / 2],
        ]
    )
    np.testing.assert_allclose(jac, expected, rtol=1e-14)


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def test_model_exchange_interface(built: Path, open_fmu) -> None:
    f = open_fmu(built / "sdof.fmu", kind="me")
    f.start()
    nominal = np.zeros(2)
    f.fmu.getNominalsOfContinuousStates(_ptr(nominal), 2)
    assert list(nominal) == [1e-4, 1e-2]
    f.fmu.enterContinuousTimeMode()
    f.fmu.setTime(0.5)
    x = np.array([1e-6, 2e-3])
    f.fmu.setContinuousStates(_ptr(x), 2)
    f.set(F_actuator=0.25, F_disturbance=0.5)
    der = np.zeros(2)
    f.fmu.getDerivatives(_ptr(der), 2)
    np.testing.assert_allclose(der, [2e-3, (0.75 - K * 1e-6 - C * 2e-3) / M], rtol=1e-14)
    back = np.zeros(2)
    f.fmu.getContinuousStates(_ptr(back), 2)
    np.testing.assert_allclose(back, x)
    enter_event, terminate = f.fmu.completedIntegratorStep()
    assert not enter_event and not terminate
    f.fmu.getEventIndicators(_ptr(np.zeros(1)), 0)
    with pytest.raises(FMICallException):
        f.fmu.getDerivatives(_ptr(der), 3)  # wrong size is an error, not a buffer overrun


def test_calculated_parameters_starts_and_linear_loops(built: Path, open_fmu) -> None:
    md = read_model_description(str(built / "features.fmu"))
    byname = {v.name: v for v in md.modelVariables}
    assert byname["wn"].causality == "calculatedParameter"
    assert byname["n"].type == "Integer" and byname["n"].variability == "constant"
    assert byname["use_damping"].type == "Boolean"
    assert byname["x"].start == "0.01" and float(byname["x"].nominal) == 0.01
    f = open_fmu(built / "features.fmu")
    f.start(k=1800.0, x_init=0.02, **{"g[2]": 3.0})
    assert f.get("wn")[0] == pytest.approx(30.0)  # sqrt(1800 / 2)
    assert f.get("x")[0] == 0.02  # start follows its parameter
    assert f.fmu.getInteger([f.vr["n"]]) == [2]
    assert f.fmu.getBoolean([f.vr["use_damping"]]) == [True]
    f.set(u=1.0)
    y1, y2 = f.get("y1", "y2")
    # y1 + y2/2 = g1 x, y1/2 - y2 = g2 u
    assert y1 + 0.5 * y2 == pytest.approx(1.0 * 0.02)
    assert 0.5 * y1 - y2 == pytest.approx(3.0 * 1.0)
    assert f.get("y3") == [1.0]
    f.set(u=-1.0)
    assert f.get("y3") == [0.0]  # noEvent(if u > 0 then u else 0)
    f.fmu.doStep(0.0, 0.01)
    assert f.get("x")[0] < 0.02  # the spring pulls it back


def test_diverging_run_stops_with_an_error(built: Path, open_fmu) -> None:
    f = open_fmu(built / "sdof.fmu")
    f.start(k=-1e12)  # unstable: x grows like exp(9e5 t)
    f.set(F_disturbance=1.0)
    with pytest.raises(FMICallException):
        for k in range(100):
            f.fmu.doStep(k * 1e-3, 1e-3)
    with pytest.raises(FMICallException):
        f.fmu.doStep(1.0, 1e-3)  # stays failed
    f.fmu.reset()
    f.start()
    f.fmu.doStep(0.0, 1e-3)  # usable again after fmi2Reset
    assert np.isfinite(f.get("x")[0])
