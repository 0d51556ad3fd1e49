"""FMI 3.0 output of the builder (`build-fmus --fmi 3`): validation, and equality with FMI 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from vco_cosim.cli import main
from vco_cosim.cosim.config import RigConfig
from vco_cosim.fmu.build import build_all

REPO = Path(__file__).resolve().parents[2]
#: the test library of tests/fmu/conftest.py (named here: `conftest` is ambiguous under xdist)
TEST_TOML = Path(__file__).parent / "data" / "build.toml"
H = 5e-5
RCO = {"m": 1.2, "k": 1.0e6, "c": 10.95}  # the rco preset (Table 4.1)


@pytest.fixture(scope="session")
def built3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The FMUs of tests/fmu/data/build.toml built as FMI 3.0."""
    out = tmp_path_factory.mktemp("fmus3")
    build_all(TEST_TOML, out, progress=lambda msg: None, fmi=3)
    return out


def test_every_fmi3_build_validates(built3: Path) -> None:
    fmus = sorted(built3.glob("*.fmu"))
    assert len(fmus) == 4
    for path in fmus:
        md = read_model_description(str(path))
        assert md.fmiVersion == "3.0" and md.coSimulation and md.modelExchange, path
        assert validate_fmu(str(path)) == [], path


class _Cs:
    """One CS instance, FMI 2 or 3, with the calls the master makes."""

    def __init__(self, path: Path, unzip: Path) -> None:
        md = read_model_description(str(path))
        self.fmi3 = md.fmiVersion.startswith("3")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        cls = FMU3Slave if self.fmi3 else FMU2Slave
        self.fmu = cls(
            guid=md.guid,
            unzipDirectory=extract(str(path), unzipdir=str(unzip)),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="t",
        )
        self.fmu.instantiate()
        if self.fmi3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def set(self, values: dict[str, float], slopes: dict[str, float]) -> None:
        if self.fmi3:
            names = list(values) + [f"der({n})" for n in slopes]
            vals = list(values.values()) + list(slopes.values())
            self.fmu.setFloat64([self.vr[n] for n in names], vals)
            return
        self.fmu.setReal([self.vr[n] for n in values], list(values.values()))
        if slopes:
            vrs = [self.vr[n] for n in slopes]
            self.fmu.setRealInputDerivatives(vrs, [1] * len(vrs), list(slopes.values()))

    def get(self, *names: str) -> list[float]:
        vrs = [self.vr[n] for n in names]
        return list(self.fmu.getFloat64(vrs) if self.fmi3 else self.fmu.getReal(vrs))

    def step(self, t: float) -> None:
        self.fmu.doStep(t, H)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def _coupled_run(folder: Path, tmp: Path, n: int = 2000) -> np.ndarray:
    """sdof + actuator in the master's step order (predictor coupling, host slopes)."""
    s, a = _Cs(folder / "sdof.fmu", tmp / "s"), _Cs(folder / "actuator.fmu", tmp / "a")
    rng = np.random.default_rng(5)
    d, u = rng.normal(size=n + 1), 0.2 * rng.normal(size=n)
    rows = []
    try:
        for k in range(n):
            t = k * H
            x, v, acc = s.get("x", "v", "a")
            a.set({"u": u[k], "x_host": x, "v_host": v}, {"x_host": v, "v_host": acc})
            (force,) = a.get("F")
            a.step(t)
            (f_end,) = a.get("F")
            slopes = {"F_actuator": (f_end - force) / H, "F_disturbance": (d[k + 1] - d[k]) / H}
            s.set({"F_actuator": force, "F_disturbance": d[k]}, slopes)
            s.step(t)
            rows.append([x, v, acc, force])
    finally:
        s.close()
        a.close()
    return np.array(rows)


def test_fmi3_and_fmi2_builds_give_the_same_coupled_run(
    built: Path, built3: Path, tmp_path: Path
) -> None:
    two = _coupled_run(built, tmp_path / "fmi2")
    three = _coupled_run(built3, tmp_path / "fmi3")
    scale = np.max(np.abs(two), axis=0)
    assert np.all(scale > 0)
    assert np.max(np.abs(three - two) / scale) <= 1e-12


def test_fmi3_needs_an_output_folder_other_than_fmus(capsys: pytest.CaptureFixture) -> None:
    assert main(["build-fmus", "--fmi", "3", "--out", str(REPO / "fmus")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--fmi 3" in err[0]


@pytest.mark.slow
def test_library_builds_as_fmi3(tmp_path: Path) -> None:
    """Every library FMU builds as FMI 3.0 (build_all validates each with fmpy)."""
    results = build_all(REPO / "modelica" / "build.toml", tmp_path, progress=lambda m: None, fmi=3)
    assert len(results) == 13
    assert all(r.entry["fmi_version"] == "3.0" for r in results)


def _rco_config(folder: Path) -> RigConfig:
    """RCO + actuator, LQR-Manual, inputs held (FMI 3 CS slaves take no input slopes)."""
    return RigConfig.from_dict(
        {
            "simulation": {"step": H, "duration": 0.1, "seed": 3, "coupling": "zoh"},
            "structure": {"fmu": str(folder / "sdof.fmu"), "parameters": RCO},
            "actuator": {"fmu": str(folder / "actuator.fmu")},
            "disturbance": {"kind": "white-noise", "variance": 1.0, "interpolation": "hold"},
            "controller": {"kind": "lqr", "Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4},
        },
        source="test",
    )


def test_rco_rig_from_fmi3_fmus_equals_the_fmi2_run(built: Path, built3: Path) -> None:
    from vco_cosim.cosim.master import simulate
    from vco_cosim.cosim.rig import build_rig
    from vco_cosim.cosim.runner import design_from_config

    runs = []
    for folder in (built, built3):
        cfg = _rco_config(folder)
        with build_rig(cfg) as rig:
            runs.append(simulate(rig, design_from_config(cfg, rig)).data)
    for col in ("acceleration", "control", "displacement", "force"):
        two, three = runs[0][col].to_numpy(), runs[1][col].to_numpy()
        assert np.max(np.abs(two)) > 0, col
        assert np.max(np.abs(three - two)) <= 1e-12 * np.max(np.abs(two)), col
