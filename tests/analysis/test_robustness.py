"""Robustness map: the coupled linear model, the ErK x ErC map, its fallback and the CLI."""

from __future__ import annotations

import json
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vco_cosim.analysis.frf import close_loop_sampled, discrete_frf, frf_db, linearize_fmu
from vco_cosim.analysis.peaks import peak_table
from vco_cosim.analysis.robustness import (
    choose_method,
    couple,
    frequency_grid,
    is_lti,
    models_and_controller,
    robustness_map,
)
from vco_cosim.cli import main
from vco_cosim.control import design_controller
from vco_cosim.cosim import RigConfig, load_config, run_config
from vco_cosim.errors import ConfigError
from vco_cosim.paths import repo_root

TS = 5e-5
K0, C0 = 3518.0, 1.186
EXAMPLES = repo_root() / "examples"


def _cfg(name: str = "rco_lqr.toml", **changes: dict) -> RigConfig:
    doc = tomllib.loads((EXAMPLES / name).read_text())
    for section, values in changes.items():
        doc.setdefault(section, {}).update(values)
    return RigConfig.from_dict(doc, source=name, base_dir=EXAMPLES)


def _frf(sys: tuple, f: np.ndarray) -> np.ndarray:
    a, b, c, d = sys
    eye = np.eye(a.shape[0])
    return np.array([c @ np.linalg.solve(2j * np.pi * fi * eye - a, b) + d for fi in f])


def test_coupled_fmus_equal_the_monolithic_rig_fmu(fmus: Path) -> None:
    erk, erc = 0.5, -0.5
    act = {"k0": K0 * (1 + erk), "c0": C0 * (1 + erc)}
    structure = linearize_fmu(fmus / "sdof.fmu", ["F_actuator", "F_disturbance"], ["x", "v", "a"])
    actuator = linearize_fmu(fmus / "actuator.fmu", ["u", "x_host", "v_host"], ["F"], act)
    rig = linearize_fmu(
        fmus / "rig_sdof.fmu",
        ["u", "F_disturbance"],
        ["a", "x", "v"],
        {f"act.{k}": v for k, v in act.items()},
    )
    coupled = couple(structure, actuator)
    f = np.geomspace(1.0, 5000.0, 400)
    want = _frf(rig, f)
    assert np.max(np.abs(_frf(coupled, f) - want)) <= 1e-9 * np.max(np.abs(want))
    assert np.allclose(
        np.sort_complex(np.linalg.eigvals(coupled[0])),
        np.sort_complex(np.linalg.eigvals(rig[0])),
        rtol=1e-9,
    )
    ctrl = design_controller("lqr", {}, TS)
    fd = np.linspace(50.0, 1000.0, 300)
    got = discrete_frf(*close_loop_sampled(coupled, ctrl, TS), TS, fd)
    ref = discrete_frf(*close_loop_sampled(rig, ctrl, TS), TS, fd)
    assert np.allclose(got, ref, rtol=1e-8)


def test_couple_solves_feedthrough_like_the_frequency_domain_loop() -> None:
    """Feedthrough on both sides (x, v of the structure depend on F): at each frequency
    the loop F = Ga [u; h], h = Gs_h [F; w] is solved from the two transfer matrices."""
    rng = np.random.default_rng(3)
    s = (
        rng.standard_normal((3, 3)) - 3 * np.eye(3),
        rng.standard_normal((3, 2)),
        rng.standard_normal((3, 3)),
        0.3 * rng.standard_normal((3, 2)),
    )
    a = (
        rng.standard_normal((2, 2)) - 2 * np.eye(2),
        rng.standard_normal((2, 3)),
        rng.standard_normal((1, 2)),
        0.4 * rng.standard_normal((1, 3)),
    )
    f = np.geomspace(0.01, 10.0, 50)
    got = _frf(couple(s, a), f)
    for k, (gs, ga) in enumerate(zip(_frf(s, f), _frf(a, f), strict=True)):
        # unknowns [F, x, v]; inputs [u, w]
        lhs = np.eye(3, dtype=complex)
        lhs[0, 1:] -= ga[0, 1:]
        lhs[1:, 0] -= gs[:2, 0]
        rhs = np.zeros((3, 2), dtype=complex)
        rhs[0, 0], rhs[1:, 1] = ga[0, 0], gs[:2, 1]
        z = np.linalg.solve(lhs, rhs)
        acc = gs[2, 0] * z[0] + np.array([0.0, gs[2, 1]])
        want = np.vstack([acc, z[1], z[2]])
        assert np.allclose(got[k], want, rtol=1e-9, atol=1e-12)


def test_rco_map_of_the_default_lqr(fmus: Path) -> None:
    rmap = robustness_map(_cfg(), [-0.5, 0.0, 0.5], [-0.5, 0.0, 0.5])
    assert rmap.method == "linear" and rmap.controller_kind == "lqr"
    assert len(rmap.peaks_hz) == 1 and 145.0 < rmap.peaks_hz[0] < 146.5
    table = rmap.table
    assert len(table) == 9 and table["stable"].all()
    assert (table["spectral_radius"] < 1.0).all()
    column = rmap.reduction_columns()[0]
    # the nominal cell from an independent path: the monolithic rig FMU
    rig = linearize_fmu(fmus / "rig_sdof.fmu", ["u", "F_disturbance"], ["a", "x", "v"])
    ctrl = design_controller("lqr", {}, TS)
    f = frequency_grid((50.0, 1000.0), rig[0])
    hold = "foh"  # the RCO's white noise is interpolated by the structure FMU
    open_db = frf_db(discrete_frf(*close_loop_sampled(rig, None, TS, disturbance_hold=hold), TS, f))
    closed_db = frf_db(
        discrete_frf(*close_loop_sampled(rig, ctrl, TS, disturbance_hold=hold), TS, f)
    )
    want = peak_table(f, open_db, closed_db)["reduction_db"].item()
    nominal = table[(table.erk_pct == 0) & (table.erc_pct == 0)][column].item()
    assert nominal == pytest.approx(want, abs=1e-6)
    assert -30.0 < nominal < -10.0
    # more actuator damping, less reduction at the peak (monotone in ErC for this LQR)
    for erk in (-50.0, 0.0, 50.0):
        row = table[table.erk_pct == erk].sort_values("erc_pct")[column].to_numpy()
        assert np.all(np.diff(row) > 0)


def test_monolithic_rig_config_gives_the_coupled_map() -> None:
    errors = [-0.5, 0.5]
    coupled = robustness_map(_cfg(), errors, errors).table
    mono = robustness_map(_cfg("rig_sdof_lqr.toml"), errors, errors).table
    assert np.allclose(mono.iloc[:, 3:].to_numpy(), coupled.iloc[:, 3:].to_numpy(), atol=1e-6)
    assert (mono["stable"] == coupled["stable"]).all()


def test_unstable_cells_diverge_in_simulation() -> None:
    cfg = _cfg(controller={"gain_scale": 10.0})
    rmap = robustness_map(cfg, [0.0, 2.0], [0.0])
    by_erk = rmap.table.set_index("erk_pct")
    assert bool(by_erk.loc[0.0, "stable"]) and not bool(by_erk.loc[200.0, "stable"])
    assert np.isnan(by_erk.loc[200.0, rmap.reduction_columns()[0]])
    for erk, stable in ((0.0, True), (2.0, False)):
        run_cfg = replace(cfg, actuator=replace(cfg.actuator, stiffness_error=erk))
        assert run_config(run_cfg).stable is stable


def test_time_varying_structure_falls_back_to_simulation() -> None:
    cfg = _cfg(structure={"preset": "tv2dof-t3.5"})
    models, _ = models_and_controller(cfg)
    assert not is_lti(models.main, cfg.duration)
    assert is_lti(models.actuator, cfg.duration)
    assert choose_method(models, cfg.duration, "auto")[0] == "simulate"
    assert choose_method(models_and_controller(_cfg())[0], 2.0, "auto")[0] == "linear"


def test_fmu_without_model_exchange_falls_back_or_is_refused() -> None:
    from vco_cosim.errors import FmuError

    models, _ = models_and_controller(_cfg())
    cs_only = replace(models, main=replace(models.main, has_me=False))
    assert choose_method(cs_only, 2.0, "auto")[0] == "simulate"
    with pytest.raises(FmuError, match="Model Exchange"):
        choose_method(cs_only, 2.0, "linear")


@pytest.mark.parametrize("seconds", [2.0, 10.0, 20.0, 60.0])
def test_fallback_h1_segment_keeps_eight_averages(seconds: float) -> None:
    from vco_cosim.analysis.frf import default_nperseg
    from vco_cosim.analysis.robustness import h1_segment

    fs = 20000.0
    n = int(seconds * fs) + 1
    seg = h1_segment(n, fs)

    def averages(m: int) -> float:
        return 1 + (n - m) / (m / 4)

    assert averages(seg) >= 8 and seg <= default_nperseg(fs)
    assert seg == default_nperseg(fs) or averages(2 * seg) < 8


def test_simulation_fallback_agrees_with_the_exact_map() -> None:
    """20 s of white noise, H1 (df ~ 0.15 Hz): within the estimate's documented +-0.5 dB."""
    cfg = _cfg(simulation={"duration": 20.0})
    sim = robustness_map(cfg, [0.5], [-0.5], method="simulate")
    exact = robustness_map(cfg, [0.5], [-0.5], method="linear")
    assert sim.method == "simulate" and bool(sim.table["stable"].item())
    assert sim.peaks_hz[0] == pytest.approx(exact.peaks_hz[0], abs=0.3)
    got = sim.table[sim.reduction_columns()[0]].item()
    want = exact.table[exact.reduction_columns()[0]].item()
    assert got == pytest.approx(want, abs=0.5)


def test_cli_writes_table_heat_map_and_meta(tmp_path: Path) -> None:
    out = tmp_path / "rob"
    code = main(
        [
            "robustness",
            str(EXAMPLES / "rco_lqr.toml"),
            "--erk",
            "0",
            "50",
            "--erc",
            "-50",
            "0",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    table = pd.read_csv(out / "robustness.csv")
    assert len(table) == 4 and set(table["erk_pct"]) == {0.0, 50.0}
    assert (out / "robustness.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    meta = json.loads((out / "robustness.json").read_text())
    assert meta["method"] == "linear" and len(meta["open_loop_peaks_hz"]) == 1


def test_cli_with_controller_json_and_bad_errors(tmp_path: Path, capsys) -> None:
    from vco_cosim.control import save_controller

    path = tmp_path / "c.json"
    save_controller(design_controller("lqr", {"R": 1e-3}, TS), path)
    out = tmp_path / "rob"
    cfg = str(EXAMPLES / "rco_lqr.toml")
    assert (
        main(
            [
                "robustness",
                cfg,
                "--erk",
                "0",
                "--erc",
                "0",
                "--controller",
                str(path),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    weaker = pd.read_csv(out / "robustness.csv").iloc[0, -1]
    nominal = robustness_map(load_config(cfg), [0.0], [0.0]).table.iloc[0, -1]
    assert weaker > nominal  # R ten times larger: less reduction
    assert main(["robustness", cfg, "--erk", "-100", "--out", str(tmp_path / "x")]) == 2
    assert "-100 %" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="erc"):
        robustness_map(load_config(cfg), [0.0], [])


def test_unstable_cells_are_marked_and_only_an_unstable_nominal_cell_fails(tmp_path, capsys):
    """gain_scale 15: ErK +-75 % and ErC -75 % cells go unstable, the nominal one does not
    (exit 0); gain_scale 1000: the nominal cell is unstable (exit 3). No reduction is
    reported for an unstable cell, in the CSV, the JSON and the heat map."""
    text = (EXAMPLES / "rco_lqr.toml").read_text()
    args = ["--erk", "-75", "0", "75", "--erc", "-75", "0", "75", "--no-progress"]
    codes = {}
    for gain in (15.0, 1000.0):
        cfg = tmp_path / f"g{gain:g}.toml"
        cfg.write_text(text + f"gain_scale = {gain}\n")  # the last section is [controller]
        out = tmp_path / f"rob{gain:g}"
        codes[gain] = main(["robustness", str(cfg), "--out", str(out), *args])
        table = pd.read_csv(out / "robustness.csv")
        meta = json.loads((out / "robustness.json").read_text())
        unstable = table[~table["stable"]]
        assert unstable["spectral_radius"].ge(1.0).all()
        assert unstable.filter(like="reduction_db@").isna().all().all()
        assert table[table["stable"]].filter(like="reduction_db@").notna().all().all()
        assert sorted(map(tuple, meta["unstable_cells_pct"])) == sorted(
            zip(unstable["erk_pct"], unstable["erc_pct"], strict=True)
        )
        assert meta["nominal"]["erk_pct"] == 0.0 and meta["nominal"]["erc_pct"] == 0.0
    err = capsys.readouterr().err
    assert codes == {15.0: 0, 1000.0: 3}
    assert err.count("\n") == 1 and "nominal cell (ErK 0 %, ErC 0 %) is unstable" in err
    assert 0 < len(pd.read_csv(tmp_path / "rob15" / "robustness.csv").query("~stable")) < 9


def test_simulated_cells_of_a_diverging_loop_have_no_reduction() -> None:
    """--method simulate: an unstable cell's run diverges; no H1 estimate is taken of it."""
    cfg = _cfg(controller={"gain_scale": 10.0}, simulation={"duration": 1.0})
    rmap = robustness_map(cfg, [0.0, 2.0], [0.0], method="simulate")
    by_erk = rmap.table.set_index("erk_pct")
    assert bool(by_erk.loc[0.0, "stable"]) and not bool(by_erk.loc[200.0, "stable"])
    assert np.isnan(by_erk.loc[200.0, rmap.reduction_columns()[0]])
    assert rmap.nominal["stable"] is True
