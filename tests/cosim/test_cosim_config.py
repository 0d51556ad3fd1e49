"""Rig configuration: every documented key, unknown keys, impossible values, presets."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
from cosim_helpers import EXAMPLES, RIG_EXAMPLES

from vco_cosim.cosim.config import RigConfig, load_config
from vco_cosim.cosim.presets import list_presets
from vco_cosim.cosim.signals import DisturbanceSpec, disturbance_samples, rng_streams
from vco_cosim.errors import ConfigError

FULL = {
    "simulation": {"step": 5e-5, "duration": 2.0, "seed": 1},
    "structure": {"preset": "rco", "parameters": {}},
    "actuator": {"preset": "proof-mass", "stiffness_error": 0.0, "damping_error": 0.0},
    "disturbance": {"kind": "white-noise", "variance": 1.0},
    "sensor": {"noise_std": 0.0},
    "controller": {"kind": "lqr", "Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4},
}


def parse(changes: dict | None = None, drop: tuple[str, str] | None = None) -> RigConfig:
    d = copy.deepcopy(FULL)
    for section, values in (changes or {}).items():
        d.setdefault(section, {}).update(values)
    if drop:
        del d[drop[0]][drop[1]]
    return RigConfig.from_dict(d, source="rig.toml")


def test_the_issue_example_parses() -> None:
    cfg = parse()
    assert cfg.step == 5e-5 and cfg.n_steps == 40000 and cfg.seed == 1
    assert cfg.structure.preset == "rco" and cfg.actuator.preset == "proof-mass"
    assert cfg.disturbance.kind == "white-noise" and cfg.controller["R"] == 1e-4
    assert cfg.to_dict() == FULL


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"simulation": {"step": 0.0}}, r"rig.toml: \[simulation\] step: must be > 0"),
        ({"simulation": {"step": -1e-5}}, r"\[simulation\] step: must be > 0"),
        ({"simulation": {"duration": 0}}, r"\[simulation\] duration: must be > 0"),
        ({"simulation": {"step": 3e-5, "duration": 0.1}}, r"step: 3e-05 s does not divide"),
        ({"simulation": {"stepsize": 1e-4}}, r"\[simulation\] stepsize: unknown key"),
        ({"simulation": {"seed": -2}}, r"seed: must be a non-negative integer"),
        ({"simulation": {"divergence_bound": 0}}, r"divergence_bound: must be > 0"),
        ({"simulation": {"coupling": "magic"}}, r"coupling: must be one of"),
        ({"disturbance": {"variance": -1.0}}, r"\[disturbance\] variance: must be >= 0"),
        ({"disturbance": {"kind": "noise"}}, r"\[disturbance\] kind: must be one of"),
        ({"disturbance": {"frequency": 20000.0}}, r"frequency: must be in \(0, fs/2"),
        ({"disturbance": {"kind": "csv"}}, r"\[disturbance\] path: missing"),
        ({"structure": {"parameters": {"m": 0.0}}}, r"\[structure.parameters\] m: a mass must"),
        ({"structure": {"parameters": {"s.m1": -1.0}}}, r"s.m1: a mass must be > 0"),
        ({"structure": {"parameters": {"k": "stiff"}}}, r"parameters\] k: must be a number"),
        ({"structure": {"interface": "fmi3"}}, r"\[structure\] interface: must be one of"),
        ({"structure": {"fmu": "x.fmu"}}, r"\[structure\] fmu: give either preset or fmu"),
        ({"actuator": {"stiffness_error": -1.5}}, r"\[actuator\] stiffness_error: -1.5 \(-150 %\)"),
        ({"actuator": {"gain": 2}}, r"\[actuator\] gain: unknown key"),
        ({"sensor": {"noise_std": -0.1}}, r"\[sensor\] noise_std: must be >= 0"),
        ({"band": {"low": 50.0, "high": 12000.0}}, r"\[band\] high: 12000 Hz is not below"),
        ({"band": {"low": 500.0, "high": 100.0}}, r"\[band\] high: must be > low"),
        ({"vco": {"mv": 0.0}}, r"\[vco\] mv: must be > 0"),
        ({"shaker": {"gain": 1.0}}, r"rig.toml: \[shaker\]: unknown section"),
    ],
)
def test_impossible_values_name_the_key(changes: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse(changes)


@pytest.mark.parametrize(("m", "duration"), [(None, 0.05), (1000, 0.0999), (600, 0.05)])
def test_adaptive_run_shorter_than_one_spsa_iteration_is_refused(m, duration) -> None:
    controller = {"kind": "adaptive-lqr", **({} if m is None else {"m": m})}
    n = round(duration / 5e-5)
    with pytest.raises(ConfigError) as info:
        parse({"simulation": {"duration": duration}, "controller": controller})
    message = str(info.value)
    assert message.startswith(f"rig.toml: [controller] m = {m or 1000}: ")
    assert f"the run has {n} ([simulation] duration {duration:g} s" in message
    ok = parse({"simulation": {"duration": 2 * (m or 1000) * 5e-5}, "controller": controller})
    assert ok.controller["kind"] == "adaptive-lqr"


def test_fs_must_be_above_the_band() -> None:
    with pytest.raises(ConfigError, match=r"\[band\] high: 1000 Hz is not below the Nyquist"):
        parse({"simulation": {"step": 1e-3, "duration": 1.0}})


def test_structure_or_rig_is_required_and_exclusive() -> None:
    with pytest.raises(ConfigError, match=r"\[structure\] \(or \[rig\]\) is missing"):
        RigConfig.from_dict({"simulation": {}}, source="rig.toml")
    with pytest.raises(ConfigError, match="exclude each other"):
        parse({"rig": {"preset": "rig_sdof"}})


def test_controller_keys_pass_through_except_for_none() -> None:
    cfg = parse({"controller": {"kalman_noise_ratio": 1e-3}})
    assert cfg.controller["kalman_noise_ratio"] == 1e-3
    with pytest.raises(ConfigError, match=r"\[controller\] Q: unknown key"):
        parse({"controller": {"kind": "none"}})


def test_relative_paths_resolve_against_the_file(tmp_path: Path) -> None:
    (tmp_path / "d.csv").write_text("force\n1.0\n2.0\n")
    (tmp_path / "rig.toml").write_text(
        '[simulation]\nstep = 0.5e-4\nduration = 1e-4\n[structure]\npreset = "rco"\n'
        '[disturbance]\nkind = "csv"\npath = "d.csv"\n'
    )
    cfg = load_config(tmp_path / "rig.toml")
    assert cfg.disturbance.path == (tmp_path / "d.csv").resolve()
    assert cfg.source == "rig.toml"


def test_bad_toml_and_missing_file(tmp_path: Path) -> None:
    (tmp_path / "bad.toml").write_text("[simulation\nstep = 1")
    with pytest.raises(ConfigError, match="bad.toml: not valid TOML"):
        load_config(tmp_path / "bad.toml")
    with pytest.raises(ConfigError, match="no such configuration file"):
        load_config(tmp_path / "none.toml")


def test_csv_with_nan_names_file_and_row(tmp_path: Path) -> None:
    path = tmp_path / "dist.csv"
    path.write_text("time,force\n0.0,1.0\n0.001,nan\n0.002,0.5\n")
    spec = DisturbanceSpec(kind="csv", path=path, column="force", time_column="time")
    with pytest.raises(ConfigError, match=r"dist.csv: row 2 \(line 3\): column 'force' is not"):
        disturbance_samples(spec, 10, 1e-4, rng_streams(1)[0])
    with pytest.raises(ConfigError, match=r"\(nan\)$"):  # a plain number, not np.float64(nan)
        disturbance_samples(spec, 10, 1e-4, rng_streams(1)[0])


def test_csv_is_interpolated_onto_the_grid(tmp_path: Path) -> None:
    path = tmp_path / "dist.csv"
    path.write_text("time,force\n0.0,0.0\n0.01,1.0\n")
    spec = DisturbanceSpec(kind="csv", path=path, column="force", time_column="time")
    d = disturbance_samples(spec, 100, 1e-4, rng_streams(1)[0])
    np.testing.assert_allclose(d, np.arange(101) * 1e-2)


def test_sweep_and_sine_signals() -> None:
    rng = rng_streams(1)[0]
    sine = disturbance_samples(
        DisturbanceSpec(kind="sine", amplitude=2.0, frequency=100.0), 200, 5e-5, rng
    )
    expected = 2.0 * np.sin(2 * np.pi * 100.0 * np.arange(201) * 5e-5)
    np.testing.assert_allclose(sine, expected, rtol=0, atol=1e-14)
    sweep = disturbance_samples(
        DisturbanceSpec(kind="sweep", f_start=1.0, f_end=1000.0), 20000, 5e-5, rng
    )
    crossings = np.flatnonzero(np.diff(np.signbit(sweep[-2001:])))  # last 0.1 s ~ 950 Hz
    assert 170 < crossings.size < 210


@pytest.mark.parametrize("name", RIG_EXAMPLES)
def test_examples_parse(name: str) -> None:
    cfg = load_config(EXAMPLES / f"{name}.toml")
    assert cfg.n_steps > 0


def test_presets_list_every_library_structure(fmus) -> None:
    names = {p["name"]: p for p in list_presets()}
    for name in ("rco", "structure5", "proof-mass", "rig_sdof", "rig_chain2dof", "s1", "plate1"):
        assert name in names
    assert names["proof-mass"]["role"] == "actuator"
    assert names["rig_sdof"]["role"] == "rig"
