"""The VCOCosim library: Modelica flattening (pymoca), the plate derivation, and every FMU
of ``modelica/build.toml`` simulated with fmpy (Co-Simulation, step 5e-5 s, and Model
Exchange with CVode, rtol 1e-8) against the scipy references of ``reference_models``.

Accuracy required (relative to the peak of each signal): 1e-5 in CS and 1e-4 in ME; the SDOF
is also checked against its analytic step response (Table 3.1 values set as start values).
"""

from __future__ import annotations

import json
import math
import tomllib
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import reference_models as ref

REPO = ref.REPO
MODELICA = REPO / "modelica"
FMUS = REPO / "fmus"
H_CS = 5e-5  # s, communication step
ROLE_PORTS = {
    "structure": (["F_actuator", "F_disturbance"], ["x", "v", "a"]),
    "actuator": (["u", "x_host", "v_host"], ["F"]),
    "rig": (["u", "F_disturbance"], ["x", "v", "a"]),
}
PORT_ROLES = {
    "structure": {
        "force_input": "F_actuator",
        "disturbance_input": "F_disturbance",
        "displacement": "x",
        "velocity": "v",
        "acceleration": "a",
    },
    "actuator": {
        "command_input": "u",
        "host_displacement": "x_host",
        "host_velocity": "v_host",
        "force_output": "F",
    },
    "rig": {
        "command_input": "u",
        "disturbance_input": "F_disturbance",
        "displacement": "x",
        "velocity": "v",
        "acceleration": "a",
    },
}


@cache
def build_manifest() -> dict:
    with open(MODELICA / "build.toml", "rb") as fh:
        return tomllib.load(fh)


FMU_ENTRIES = {e["name"]: e for e in build_manifest()["fmu"]}


@cache
def flatten(cls: str):
    from pymoca.backends.casadi.api import transfer_model

    opts = {
        "replace_constant_values": True,
        "replace_parameter_values": False,
        "expand_vectors": True,
        "detect_aliases": True,
        "cache": False,
    }
    return transfer_model(str(MODELICA), cls, opts)


# --- build manifest -------------------------------------------------------------------------


def test_manifest_entries_and_presets() -> None:
    man = build_manifest()
    names = set(FMU_ENTRIES)
    assert {
        "actuator",
        "sdof",
        "sdof_ramp",
        "chain2dof",
        "tv2dof",
        "plate1",
        "plate2",
        "plate3",
        "plate4",
        "rig_sdof",
        "rig_chain2dof",
        "rig_tv2dof",
        "rig_plate1",
    } <= names
    for e in man["fmu"]:
        assert e["class"] in ref.BY_CLASS, e["name"]
        assert e["ports"] == PORT_ROLES[e["role"]], e["name"]
        assert 0.0 < e["max_step"] <= H_CS
    presets = man["presets"]
    assert {
        "rco",
        "sdof-t3.1",
        "s1",
        "s2",
        "s3",
        "tv2dof-t3.5",
        "structure5",
        "plate1",
        "plate2",
        "plate3",
        "plate4",
        "s4",
        "s5",
        "proof-mass",
    } <= set(presets)
    for name, p in presets.items():
        assert p["fmu"] in names, name
        model = ref.BY_CLASS[FMU_ENTRIES[p["fmu"]]["class"]]()
        assert set(p["parameters"]) <= set(model.params), name
    assert presets["s4"]["fmu"] == "plate1" and presets["s5"]["fmu"] == "plate4"


def test_max_step_resolves_highest_mode() -> None:
    """omega_max * max_step <= 0.3 for every FMU (RK4 accuracy on the highest mode)."""
    for e in FMU_ENTRIES.values():
        model = ref.BY_CLASS[e["class"]]()
        w = _max_frequency(model)
        assert w * e["max_step"] <= 0.3, (e["name"], w)


def _max_frequency(model: ref.Model) -> float:
    """Largest |eigenvalue| of the Jacobian at zero state, t = 0 (numerical)."""
    n = len(model.state_names)
    u0 = dict.fromkeys(model.input_names, 0.0)
    jac = np.empty((n, n))
    for j in range(n):
        y = np.zeros(n)
        y[j] = 1e-6
        jac[:, j] = model.deriv(0.0, y, u0)[0] / 1e-6
    lam = np.linalg.eigvals(jac)
    if isinstance(model, ref.TwoDOFTimeVaryingMass | ref.RigTwoDOFTimeVaryingMass):
        lam = lam * math.sqrt(1.0 / (1.0 - 0.3))  # lightest S3 mass (1.0 kg - 30 %)
    return float(np.max(np.abs(lam)))


# --- Modelica flattening --------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(FMU_ENTRIES))
def test_pymoca_flattens(name: str) -> None:
    e = FMU_ENTRIES[name]
    model = flatten(e["class"])
    ins, outs = ROLE_PORTS[e["role"]]
    assert [s.symbol.name() for s in model.inputs] == ins
    assert list(model.outputs) == outs
    states = {s.symbol.name(): s for s in model.states}
    expected = ref.BY_CLASS[e["class"]]()
    assert set(states) == set(expected.state_names)
    for s in states.values():
        assert s.nominal in (1e-6, 1e-4), s.symbol.name()
        assert s.start == 0.0
    params = {p.symbol.name(): float(p.value) for p in model.parameters}
    assert params.keys() == expected.params.keys()
    for k, v in expected.params.items():
        assert params[k] == pytest.approx(v, rel=1e-12), k


# --- analytic / theory checks of the references --------------------------------------------


def test_reference_sdof_matches_analytic() -> None:
    t = np.arange(0.0, 0.1 + H_CS / 2, H_CS)
    res = ref.simulate(ref.SDOF(), t, {"F_disturbance": lambda _t: 1.0})
    exact = ref.sdof_step_analytic(t, 1.2, 1.0e6, 10.95)
    for k in ("x", "v", "a"):
        assert np.max(np.abs(res[k] - exact[k])) <= 1e-8 * np.max(np.abs(exact[k])), k


def test_chain_modes_match_table_4_4() -> None:
    m, k = 2.0, 5.0e6
    kk = np.array([[k, -k], [-k, 2 * k]])
    f = np.sqrt(np.linalg.eigvalsh(kk / m)) / (2 * math.pi)
    assert f == pytest.approx([155.5, 407.1], abs=0.1)


def test_plate_peaks_near_measured() -> None:
    """Derived plate modes vs the measured peaks (Tables 2.4, 4.5-4.7).

    The fitted ones (Structure#1's two clamp springs, Structure#2's mass position,
    Structure#4's span) sit on their targets; Structure#3 is a prediction (within 4 %).
    """
    fitted = {"Plate1": (115.0, 257.0), "Plate2": (105.0, 227.0), "Plate4": (224.0,)}
    measured = {"Plate1": (114.0, 257.0), "Plate2": (105.0, 228.0), "Plate3": (97.0, 216.0)}
    for name, target in fitted.items():
        f = ref.plate_data(name)["f"]
        assert f[: len(target)] == pytest.approx(target, rel=2e-3), name
    for name, meas in measured.items():
        f = ref.plate_data(name)["f"]
        assert f[: len(meas)] == pytest.approx(meas, rel=0.04), name
    for name in ("Plate1", "Plate2", "Plate3", "Plate4"):
        f = ref.plate_data(name)["f"]
        assert 2000.0 < f[-1] < 5000.0, name
        assert all(b > a for a, b in zip(f, f[1:], strict=False)), name


def test_plate_damping_point_sees_first_two_modes() -> None:
    """Table 2.4: one controller reduced both first peaks of Structure#1-#3 (e.g. #3's 215 Hz
    by 17.2 dB), so B = C is far from the nodal lines of those modes on every plate."""
    der = ref._derivation()
    for spec in der.plate_specs()[:3]:
        assert spec.point_b == der.CANT_B == (0.220, -0.070)
        assert min(der.relative_amplitude(spec, spec.point_b)) >= 0.70, spec.name
    # the earlier choice (220 mm, +70 mm) was nearly nodal on Structure#3's second mode
    plate3 = der.plate_specs()[2]
    assert der.relative_amplitude(plate3, (0.220, 0.070))[1] < 0.15


# --- FMU simulations ------------------------------------------------------------------------

#: parameters changed from the defaults in the FMU runs (start values), so that the time
#: variation shows within the short runs
TEST_PARAMS = {
    "sdof": {"m": 1.2, "k": 1.0e6, "c": 10.95},
    "sdof_ramp": {"t_ramp_start": 0.01, "t_ramp_end": 0.04},
    "tv2dof": {"mass_period": 0.04, "mass_amplitude": 0.3, "phase2": 1.0},
    "rig_tv2dof": {"s.mass_period": 0.04, "s.phase2": 1.0},
}
DURATION = 0.08  # s


def _fmu_path(name: str) -> Path:
    path = FMUS / f"{name}.fmu"
    assert path.is_file(), f"{path} missing: run `vco-cosim build-fmus`"
    return path


def _load_cases(e: dict) -> list[dict[str, float]]:
    """Constant (step at t = 0) input sets: disturbance step, then command/force step."""
    if e["role"] == "actuator":
        return [{"u": 1.0}, {"x_host": 1e-4, "v_host": -2e-2}]
    if e["role"] == "rig":
        return [{"F_disturbance": 1.0}, {"u": 1.0}]
    return [{"F_disturbance": 1.0}, {"F_actuator": 0.5}]


def _run_fmu(
    path: Path,
    e: dict,
    fmi_type: str,
    inputs: dict[str, float] | dict[str, np.ndarray],
    params: dict,
    duration: float = DURATION,
):
    """Simulate with fmpy; ``inputs`` are constants, or samples on the grid k * H_CS."""
    from fmpy import simulate_fmu

    names = ROLE_PORTS[e["role"]][0]
    dtype = [("time", np.float64)] + [(n, np.float64) for n in names]
    if all(np.isscalar(v) for v in inputs.values()):
        rows = [(tt, *[inputs.get(n, 0.0) for n in names]) for tt in (0.0, duration)]
    else:
        grid = _grid(duration)
        cols = [np.broadcast_to(inputs.get(n, 0.0), grid.shape) for n in names]
        rows = [(tt, *vals) for tt, *vals in zip(grid, *cols, strict=True)]
    sig = np.array(rows, dtype=dtype)
    outs = ROLE_PORTS[e["role"]][1]
    kw = {"solver": "CVode", "relative_tolerance": 1e-8} if fmi_type == "ModelExchange" else {}
    return simulate_fmu(
        str(path),
        start_time=0.0,
        stop_time=duration,
        step_size=H_CS,
        output_interval=H_CS,
        fmi_type=fmi_type,
        start_values=params,
        input=sig,
        output=outs,
        **kw,
    )


def _grid(duration: float) -> np.ndarray:
    return np.arange(round(duration / H_CS) + 1) * H_CS


@cache
def _step_reference(cls: str, params: tuple, inputs: tuple) -> dict[str, np.ndarray]:
    """scipy solution for constant inputs on the output grid (shared by the CS and ME runs)."""
    model = ref.BY_CLASS[cls](dict(params))
    fns = {k: (lambda _t, v=v: v) for k, v in inputs}
    return ref.simulate(model, _grid(DURATION), fns)


def _check(e: dict, fmi_type: str) -> None:
    path = _fmu_path(e["name"])
    params = TEST_PARAMS.get(e["name"], {})
    tol = 1e-5 if fmi_type == "CoSimulation" else 1e-4
    for inputs in _load_cases(e):
        res = _run_fmu(path, e, fmi_type, inputs, params)
        t = np.asarray(res["time"])
        np.testing.assert_allclose(t, _grid(DURATION), atol=1e-12)
        exp = _step_reference(e["class"], tuple(params.items()), tuple(inputs.items()))
        for out in ROLE_PORTS[e["role"]][1]:
            peak = np.max(np.abs(exp[out]))
            err = np.max(np.abs(np.asarray(res[out]) - exp[out]))
            assert err <= tol * peak, f"{e['name']} {fmi_type} {inputs} {out}: {err / peak:.2e}"


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_sdof_fmu_vs_analytic(fmi_type: str) -> None:
    """Table 3.1 SDOF, 1 N disturbance step: max |x error| <= 1e-5 (CS) / 1e-4 (ME) of peak."""
    e = FMU_ENTRIES["sdof"]
    res = _run_fmu(_fmu_path("sdof"), e, fmi_type, {"F_disturbance": 1.0}, TEST_PARAMS["sdof"])
    t = np.asarray(res["time"])
    assert t[-1] == pytest.approx(DURATION)
    exact = ref.sdof_step_analytic(t, 1.2, 1.0e6, 10.95)
    tol = 1e-5 if fmi_type == "CoSimulation" else 1e-4
    for out in ("x", "v", "a"):
        err = np.max(np.abs(np.asarray(res[out]) - exact[out]))
        assert err <= tol * np.max(np.abs(exact[out])), (out, err)


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
@pytest.mark.parametrize("name", sorted(FMU_ENTRIES))
def test_fmu_vs_reference(name: str, fmi_type: str) -> None:
    _check(FMU_ENTRIES[name], fmi_type)


@pytest.mark.parametrize("name", sorted(FMU_ENTRIES))
def test_fmu_defaults_and_manifest(name: str) -> None:
    """The FMU's parameter start values are the thesis defaults; states carry nominals."""
    from fmpy import read_model_description

    e = FMU_ENTRIES[name]
    md = read_model_description(str(_fmu_path(name)))
    variables = {v.name: v for v in md.modelVariables}
    expected = ref.BY_CLASS[e["class"]]()
    for k, val in expected.params.items():
        assert k in variables, k
        assert variables[k].causality == "parameter"
        assert float(variables[k].start) == pytest.approx(val, rel=1e-12), k
    for port in e["ports"].values():
        assert port in variables, port
    manifest = json.loads((FMUS / "manifest.json").read_text())
    entries = manifest["fmus"] if isinstance(manifest, dict) and "fmus" in manifest else manifest
    if isinstance(entries, dict):
        entries = list(entries.values())
    assert any(m.get("name") == name for m in entries), name


#: sine forces for the time-varying-input runs (amplitude [N], frequency [Hz])
SINES = {"F_disturbance": (1.0, 180.0), "F_actuator": (0.5, 310.0), "u": (0.5, 310.0)}


@pytest.mark.parametrize("name", ["rig_sdof", "tv2dof", "plate4"])
def test_fmu_sine_inputs_cs(name: str) -> None:
    """Sine forces on both inputs, sampled on the 5e-5 s grid and held by fmpy (ZOH), CS.

    Co-Simulation only: fmpy's Model Exchange loop changes sampled inputs between CVode
    calls without re-initialising CVode (CV_NORMAL, no tstop), so its result depends on
    CVode's internal overshoot, not only on the model. ME is covered by the step runs.
    """
    e = FMU_ENTRIES[name]
    duration = 0.03
    params = TEST_PARAMS.get(name, {})
    fns = {
        n: (lambda tt, a=a, f=f: a * np.sin(2 * np.pi * f * tt))
        for n, (a, f) in SINES.items()
        if n in ROLE_PORTS[e["role"]][0]
    }
    grid = _grid(duration)
    samples = {n: fn(grid) for n, fn in fns.items()}
    res = _run_fmu(_fmu_path(name), e, "CoSimulation", samples, params, duration)
    t = np.asarray(res["time"])
    np.testing.assert_allclose(t, grid, atol=1e-12)
    exp = ref.simulate(ref.BY_CLASS[e["class"]](dict(params)), t, fns, zoh="previous")
    for out in ROLE_PORTS[e["role"]][1]:
        peak = np.max(np.abs(exp[out]))
        err = np.max(np.abs(np.asarray(res[out]) - exp[out]))
        assert err <= 1e-5 * peak, f"{name} {out}: {err / peak:.2e}"
