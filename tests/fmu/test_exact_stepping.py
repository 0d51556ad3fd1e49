"""CS doStep by the exact discretisation of LTI models (stepping = "exact", vco_fmi2.c)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from scipy.integrate import solve_ivp
from test_fmu_validation import C, K, M, open_fmu, sdof_step_response

from vco_cosim.errors import BuildError
from vco_cosim.fmu.build import build_all

__all__ = ["open_fmu"]  # the fixture, used by name below

REPO = Path(__file__).resolve().parents[2]
H = 5e-5


def sdof_step_motion(t: np.ndarray, m: float = M, k: float = K, c: float = C) -> dict:
    """x, v, a of m x'' + c x' + k x = 1 N from rest (closed form, underdamped)."""
    wn, zeta = math.sqrt(k / m), c / (2.0 * math.sqrt(k * m))
    wd = wn * math.sqrt(1.0 - zeta**2)
    x = sdof_step_response(t, m, k, c)
    v = np.exp(-zeta * wn * t) * wn**2 / (k * wd) * np.sin(wd * t)
    return {"x": x, "v": v, "a": (1.0 - c * v - k * x) / m}


def _step_run(fmu, n: int, h: float = H, **params: float) -> dict:
    fmu.start(**params)
    fmu.set(F_disturbance=1.0)
    rows = []
    for k in range(n):
        fmu.fmu.doStep(k * h, h)
        rows.append(fmu.get("x", "v", "a"))
    out = np.array(rows)
    return {"x": out[:, 0], "v": out[:, 1], "a": out[:, 2]}


def _worst_relative_error(run: dict, exact: dict) -> float:
    return max(np.max(np.abs(run[k] - exact[k])) / np.max(np.abs(exact[k])) for k in exact)


def test_exact_stepping_matches_the_analytic_step_response(
    built: Path, built_rk4: Path, open_fmu
) -> None:
    """x, v and a to 1e-10 of their peaks over 2000 steps; RK4 substeps are measurably worse."""
    n = 2000
    exact = sdof_step_motion(np.arange(1, n + 1) * H)
    err_exact = _worst_relative_error(_step_run(open_fmu(built / "sdof.fmu"), n), exact)
    err_rk4 = _worst_relative_error(_step_run(open_fmu(built_rk4 / "sdof.fmu"), n), exact)
    assert err_exact <= 1e-10, err_exact
    # RK4 phase error (w dt)^4 / 120 per radian: ~3e-9 of peak at t = 0.1 s (w dt = 0.009)
    assert err_rk4 > 1e-10, err_rk4


def test_first_order_hold_of_input_derivatives(built: Path, open_fmu) -> None:
    """A ramp through fmi2SetRealInputDerivatives is integrated exactly (vs solve_ivp)."""
    slope, h, n = 2000.0, 1e-3, 20

    def rhs(t: float, y: np.ndarray) -> list[float]:
        return [y[1], (slope * t - K * y[0] - C * y[1]) / M]

    ref = solve_ivp(rhs, (0, n * h), [0, 0], rtol=1e-13, atol=1e-20, t_eval=[n * h]).y[:, -1]
    f = open_fmu(built / "sdof.fmu")
    f.start()
    for k in range(n):
        f.set(F_disturbance=slope * k * h)
        f.fmu.setRealInputDerivatives([f.vr["F_disturbance"]], [1], [slope])
        f.fmu.doStep(k * h, h)
    x, v = f.get("x", "v")
    assert abs(x - ref[0]) <= 1e-9 * abs(ref[0])
    assert abs(v - ref[1]) <= 1e-8 * np.max(np.abs(ref))  # v crosses zero: scale by |x|, |v|


def test_step_map_cache_over_many_step_sizes(built: Path, open_fmu) -> None:
    """Six distinct h in turn (more than the cache holds): every step is still exact."""
    sizes = [1e-5, 2e-5, 3e-5, 4e-5, 5e-5, 7e-5] * 40
    f = open_fmu(built / "sdof.fmu")
    f.start()
    f.set(F_disturbance=1.0)
    t = 0.0
    for h in sizes:
        f.fmu.doStep(t, h)
        t += h
    exact = sdof_step_motion(np.array([t]))
    assert abs(f.get("x")[0] - exact["x"][0]) <= 1e-10 * 2.0 / K


def test_parameters_after_reset_and_state_restore_are_used(built: Path, open_fmu) -> None:
    f = open_fmu(built / "sdof.fmu")
    n = 400
    stiff = _step_run(f, n, k=2.0e6)
    t = np.arange(1, n + 1) * H
    assert _worst_relative_error(stiff, sdof_step_motion(t, k=2.0e6)) <= 1e-10
    f.fmu.reset()
    assert _worst_relative_error(_step_run(f, n), sdof_step_motion(t)) <= 1e-10
    saved = f.fmu.getFMUState()
    x_next = (f.fmu.doStep(n * H, H), f.get("x")[0])[1]
    f.fmu.setFMUState(saved)
    f.fmu.doStep(n * H, H)
    assert f.get("x")[0] == x_next


def test_manifest_and_model_description_record_the_stepping(built: Path, built_rk4: Path) -> None:
    for folder, kind in ((built, "exact"), (built_rk4, "rk4")):
        manifest = json.loads((folder / "manifest.json").read_text())
        assert {e["name"]: e["stepping"] for e in manifest["fmus"]}["sdof"] == kind
        md = read_model_description(str(folder / "sdof.fmu"))
        assert f"stepping = {kind}" in md.description


def _library_toml(tmp_path: Path, name: str, extra: str) -> Path:
    """A build.toml with one library model, ``extra`` TOML lines added to its entry."""
    build = (REPO / "modelica" / "build.toml").read_text(encoding="utf-8")
    start = build.index(f'name = "{name}"')
    entry = "[[fmu]]\n" + build[start : build.index("[[fmu]]", start)]
    entry = entry.replace("[fmu.ports]", f"{extra}\n[fmu.ports]", 1)
    toml = tmp_path / "build.toml"
    toml.write_text(f'library = "{REPO / "modelica"}"\n\n{entry}', encoding="utf-8")
    return toml


def test_explicit_exact_on_a_time_varying_model_is_a_build_error(tmp_path: Path) -> None:
    toml = _library_toml(tmp_path, "sdof_ramp", 'stepping = "exact"')
    with pytest.raises(BuildError, match='model sdof_ramp: stepping = "exact" needs'):
        build_all(toml, tmp_path / "out", progress=lambda msg: None)
    assert not (tmp_path / "out" / "sdof_ramp.fmu").exists()


@pytest.mark.slow
def test_stepping_override_keeps_rk4_where_exact_is_impossible(tmp_path: Path) -> None:
    toml = _library_toml(tmp_path, "sdof_ramp", "")
    (res,) = build_all(toml, tmp_path / "out", progress=lambda msg: None, stepping="exact")
    assert res.entry["stepping"] == "rk4"


@pytest.mark.slow
def test_library_variant_dir_builds_once_into_the_user_cache(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import shutil

    from vco_cosim import paths
    from vco_cosim.fmu.build import library_variant_dir

    shutil.copytree(Path(__file__).parent / "data", tmp_path / "modelica")
    monkeypatch.setattr(paths, "modelica_dir", lambda: tmp_path / "modelica")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    folder = library_variant_dir("rk4")
    assert folder.is_relative_to(tmp_path / "cache")
    manifest = json.loads((folder / "manifest.json").read_text())
    assert {e["stepping"] for e in manifest["fmus"]} == {"rk4"}
    stamp = (folder / "sdof.fmu").stat().st_mtime_ns
    assert library_variant_dir("rk4") == folder  # cached: not rebuilt
    assert (folder / "sdof.fmu").stat().st_mtime_ns == stamp
    assert [p.name for p in folder.parent.iterdir()] == [folder.name]  # no staging left
    with pytest.raises(BuildError, match="stepping must be one of"):
        library_variant_dir("euler")


def test_stiffness_beyond_rk4_is_stepped_and_an_extreme_one_refused(built: Path, open_fmu) -> None:
    """k = 1e30 (w h ~ 5e10: RK4 diverges) stays bounded by the static bound 2 F / k;
    k = 1e80 is beyond what the scaling and squaring resolves: one clear error."""
    stiff = _step_run(open_fmu(built / "sdof.fmu"), 50, k=1e30)
    assert np.all(np.isfinite(stiff["x"])) and np.max(np.abs(stiff["x"])) <= 2.0 / 1e30
    f = open_fmu(built / "sdof.fmu")
    f.start(k=1e80)
    with pytest.raises(FMICallException, match="fmi2DoStep"):
        f.fmu.doStep(0.0, H)
