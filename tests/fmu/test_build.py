"""The FMU build: manifest, --check, reproducibility, and clear errors for bad Modelica."""

from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from vco_cosim.cli import main
from vco_cosim.errors import BuildError
from vco_cosim.fmu.build import build_all, check_all

DATA = Path(__file__).parent / "data"
TEST_TOML = DATA / "build.toml"
REPO = Path(__file__).resolve().parents[2]
REPO_TOML = REPO / "modelica" / "build.toml"
REPO_FMUS = REPO / "fmus"

SDOF_PORTS = """[fmu.ports]
force_input = "F_actuator"
disturbance_input = "F_disturbance"
displacement = "x"
velocity = "v"
acceleration = "a"
"""


def _variables(path: Path) -> list[tuple]:
    md = read_model_description(str(path))
    return [
        (
            v.name,
            v.valueReference,
            v.type,
            v.causality,
            v.variability,
            v.initial,
            v.start,
            v.nominal,
            v.derivative.name if v.derivative else None,
        )
        for v in md.modelVariables
    ]


def _copy_testlib(tmp_path: Path) -> Path:
    """A private copy of the test library + build.toml (to edit)."""
    dst = tmp_path / "lib"
    shutil.copytree(DATA, dst)
    return dst / "build.toml"


def _one_model_lib(tmp_path: Path, body: str, ports: str = "") -> Path:
    """A library with one model ``Bad.M`` and a build.toml building it as ``bad``."""
    lib = tmp_path / "modelica"
    (lib / "Bad").mkdir(parents=True)
    (lib / "Bad" / "package.mo").write_text(f"package Bad\n{body}\nend Bad;\n")
    (lib / "build.toml").write_text(
        f'[[fmu]]\nname = "bad"\nclass = "Bad.M"\nrole = "structure"\n{ports}'
    )
    return lib / "build.toml"


# ---- the build manifest and the FMU manifest ----------------------------------------------


def test_manifest_records_every_fmu(built: Path) -> None:
    data = json.loads((built / "manifest.json").read_text())
    names = [e["name"] for e in data["fmus"]]
    assert names == ["sdof", "actuator", "chain", "features"]
    sdof = data["fmus"][0]
    assert sdof["file"] == "sdof.fmu" and (built / "sdof.fmu").is_file()
    assert sdof["class"] == "TestLib.SDOF" and sdof["role"] == "structure"
    assert sdof["parameters"] == {"m": 1.2, "k": 1.0e6, "c": 10.95}
    assert sdof["ports"]["acceleration"] == "a"
    assert sdof["fmi_types"] == ["CoSimulation", "ModelExchange"]
    assert set(sdof["tools"]) == {"pymoca", "casadi", "gcc"}
    assert len(sdof["source_sha256"]) == 64
    assert data["presets"]["rco"]["parameters"]["c"] == 10.95
    # Integer parameters are structural: not settable, so not in "parameters"
    chain = data["fmus"][2]
    assert "n" not in chain["parameters"] and chain["parameters"]["m[3]"] == 0.25


def test_check_passes_then_notices_edits(tmp_path: Path) -> None:
    toml = _copy_testlib(tmp_path)
    out = tmp_path / "fmus"
    assert check_all(toml, out)  # nothing built yet: manifest missing
    build_all(toml, out, progress=lambda m: None)
    assert check_all(toml, out) == []
    # an edit of a Modelica source makes every FMU stale
    mo = toml.parent / "TestLib" / "package.mo"
    mo.write_text(mo.read_text().replace("= 1e6", "= 2e6"))
    problems = check_all(toml, out)
    assert any(p.startswith("sdof: stale") for p in problems)
    assert len(problems) == 4
    build_all(toml, out, only=["sdof"], progress=lambda m: None)
    problems = check_all(toml, out)
    assert not any(p.startswith("sdof") for p in problems) and len(problems) == 3
    # an edit of one build.toml entry makes that FMU stale
    build_all(toml, out, progress=lambda m: None)
    toml.write_text(toml.read_text().replace("max_step = 2e-5", "max_step = 1e-5"))
    assert [p.split(":")[0] for p in check_all(toml, out)] == ["features"]
    # a missing FMU is reported, and the CLI exits non-zero listing it
    (out / "chain.fmu").unlink()
    rc = main(["build-fmus", "--check", "--manifest", str(toml), "--out", str(out)])
    assert rc == 1


def test_check_cli_output(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    toml = _copy_testlib(tmp_path)
    out = tmp_path / "fmus"
    assert main(["build-fmus", "--manifest", str(toml), "--out", str(out), "--only", "sdof"]) == 0
    err = capsys.readouterr().err
    assert "[1/1] sdof" in err and "built" in err
    assert main(["build-fmus", "--check", "--manifest", str(toml), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "actuator: missing" in err and "chain: missing" in err and "sdof" not in err


@pytest.mark.skipif(not REPO_TOML.is_file(), reason="no modelica/build.toml yet")
def test_checked_in_fmus_are_current() -> None:
    assert check_all(REPO_TOML, REPO_FMUS) == []


def test_build_is_reproducible(built: Path, tmp_path: Path) -> None:
    build_all(TEST_TOML, tmp_path, only=["sdof", "chain"], progress=lambda m: None)
    for name in ("sdof", "chain"):
        assert _variables(tmp_path / f"{name}.fmu") == _variables(built / f"{name}.fmu")
        a = read_model_description(str(tmp_path / f"{name}.fmu"))
        b = read_model_description(str(built / f"{name}.fmu"))
        assert a.guid == b.guid
        with (
            zipfile.ZipFile(tmp_path / f"{name}.fmu") as za,
            zipfile.ZipFile(built / f"{name}.fmu") as zb,
        ):
            assert za.namelist() == zb.namelist()
            for item in za.namelist():
                if item != "modelDescription.xml":
                    assert za.read(item) == zb.read(item), item


@pytest.mark.skipif(not REPO_TOML.is_file(), reason="no modelica/build.toml yet")
def test_rebuild_of_library_matches_checked_in(tmp_path: Path) -> None:
    """Building modelica/build.toml into an empty folder reproduces fmus/ (about 15 s)."""
    build_all(REPO_TOML, tmp_path, progress=lambda m: None)
    recorded = json.loads((REPO_FMUS / "manifest.json").read_text())
    rebuilt = json.loads((tmp_path / "manifest.json").read_text())
    assert [e["name"] for e in rebuilt["fmus"]] == [e["name"] for e in recorded["fmus"]]
    assert rebuilt["presets"] == recorded["presets"]
    for entry in recorded["fmus"]:
        new, old = tmp_path / entry["file"], REPO_FMUS / entry["file"]
        assert _variables(new) == _variables(old), entry["name"]
        inputs = [
            v for v in read_model_description(str(new)).modelVariables if v.causality == "input"
        ]
        start = {inputs[-1].name: 1.0}
        r_new = simulate_fmu(str(new), stop_time=0.02, output_interval=5e-5, start_values=start)
        r_old = simulate_fmu(str(old), stop_time=0.02, output_interval=5e-5, start_values=start)
        for col in r_old.dtype.names:
            np.testing.assert_allclose(r_new[col], r_old[col], rtol=1e-12, atol=0)


# ---- bad input ---------------------------------------------------------------------------


BAD_MODELS = {
    "syntax": (
        "model M\n  Real x(start = 1);\nequation\n  der(x) = -x\nend M;",
        "syntax error",
    ),
    "when": (
        "model M\n  Real x(start = 1);\nequation\n  der(x) = -x;\n"
        "  when x < 0.5 then\n    reinit(x, 1);\n  end when;\nend M;",
        "unsupported construct: when-equation",
    ),
    "if_equation": (
        "model M\n  input Real u;\n  Real x(start = 1);\nequation\n"
        "  if u > 0 then\n    der(x) = -x;\n  else\n    der(x) = -2 * x;\n  end if;\nend M;",
        "unsupported construct: if-equation",
    ),
    "nonlinear_loop": (
        "model M\n  Real x(start = 1);\n  Real y;\n  Real z;\nequation\n  der(x) = -z;\n"
        "  y * z = x;\n  y + z = 1;\nend M;",
        "unsupported construct: nonlinear algebraic loop",
    ),
    "nonlinear_equation": (
        "model M\n  Real x(start = 1);\n  Real z;\nequation\n  der(x) = -z;\n"
        "  z ^ 3 + z = x;\nend M;",
        "nonlinear implicit equation in z",
    ),
    "index_problem": (
        "model M\n  Real x1(start = 1);\n  Real x2(start = 1);\n  Real f;\nequation\n"
        "  der(x1) = f;\n  der(x2) = -f;\n  x1 = x2;\nend M;",
        "structurally singular system (index problem",
    ),
    "algorithm": (
        "model M\n  Real x(start = 1);\n  Real y;\nequation\n  der(x) = -y;\n"
        "algorithm\n  y := 2 * x;\nend M;",
        "algorithm section",
    ),
    "pre": (
        "model M\n  Real x(start = 1);\n  Real y;\nequation\n  der(x) = -x + pre(y);\n"
        "  y = x;\nend M;",
        "unsupported construct: pre()",
    ),
    "boolean_variable": (
        "model M\n  Real x(start = 1);\n  Boolean b;\nequation\n  b = x > 0.5;\n"
        "  der(x) = if b then -x else 0;\nend M;",
        "unsupported construct: Boolean variable 'b'",
    ),
    "initial_equation": (
        "model M\n  Real x;\ninitial equation\n  x = 2;\nequation\n  der(x) = -x;\nend M;",
        "unsupported construct: initial equation",
    ),
    "singular_at_defaults": (
        "model M\n  parameter Real m = 0;\n  Real x(start = 1);\n  Real v;\nequation\n"
        "  der(x) = v;\n  m * der(v) = -x;\nend M;",
        "der(v) not finite at the default parameters",
    ),
    "discrete": (
        "model M\n  Real x(start = 1);\n  discrete Real y;\nequation\n  der(x) = -x + y;\n"
        "  y = 1;\nend M;",
        "discrete variable 'y'",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_MODELS))
def test_bad_model_gives_one_clear_error(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    body, problem = BAD_MODELS[case]
    toml = _one_model_lib(tmp_path, body)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("untouched")
    rc = main(["build-fmus", "--manifest", str(toml), "--out", str(out), "--overwrite"])
    assert rc == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "error" in ln]
    assert len(lines) == 1
    msg = lines[0]
    assert "model bad" in msg and "package.mo" in msg and problem in msg, msg
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]  # nothing half-written


def test_bad_port_name_names_the_build_manifest(tmp_path: Path) -> None:
    body = (
        "model M\n  input Real F_actuator;\n  input Real F_disturbance;\n  output Real x;\n"
        "  output Real v;\n  output Real acc;\nequation\n  der(x) = v;\n"
        "  der(v) = F_actuator + F_disturbance - x;\n  acc = der(v);\nend M;"
    )
    toml = _one_model_lib(tmp_path, body, SDOF_PORTS)
    with pytest.raises(BuildError, match=r"model bad: .*build.toml: port acceleration = 'a'"):
        build_all(toml, tmp_path / "out", progress=lambda m: None)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_failing_model_does_not_stop_the_others(tmp_path: Path) -> None:
    toml = _copy_testlib(tmp_path)
    text = toml.read_text().replace('class = "TestLib.Chain"', 'class = "TestLib.NoSuchModel"')
    toml.write_text(text)
    out = tmp_path / "fmus"
    with pytest.raises(BuildError, match="model chain: .*NoSuchModel") as info:
        build_all(toml, out, progress=lambda m: None)
    assert "sdof" not in str(info.value)
    assert sorted(p.name for p in out.iterdir()) == [
        "actuator.fmu",
        "features.fmu",
        "manifest.json",
        "sdof.fmu",
    ]
    names = [e["name"] for e in json.loads((out / "manifest.json").read_text())["fmus"]]
    assert names == ["sdof", "actuator", "features"]


def test_preset_with_unknown_parameter_is_reported(tmp_path: Path) -> None:
    toml = _copy_testlib(tmp_path)
    toml.write_text(toml.read_text().replace("m = 1.2, k = 1.0e6", "mass = 1.2, k = 1.0e6"))
    out = tmp_path / "fmus"
    with pytest.raises(BuildError, match="preset 'rco': 'mass' is not a parameter of FMU 'sdof'"):
        build_all(toml, out, only=["sdof"], progress=lambda m: None)
    assert (out / "sdof.fmu").is_file()  # the FMU itself is fine
    assert any("'mass' is not a parameter" in p for p in check_all(toml, out))


def test_bad_build_manifest(tmp_path: Path) -> None:
    toml = tmp_path / "build.toml"
    toml.write_text('[[fmu]]\nname = "x"\nclass = "A.B"\nrole = "bridge"\n')
    with pytest.raises(BuildError, match="build.toml: fmu 'x': role must be one of"):
        build_all(toml, tmp_path / "out")
    toml.write_text('[[fmu]]\nname = "x"\nclass = "A.B"\nrole = "rig"\nmaxstep = 1\n')
    with pytest.raises(BuildError, match=r"unknown key\(s\): maxstep"):
        build_all(toml, tmp_path / "out")
    with pytest.raises(BuildError, match="no FMU named nope"):
        build_all(TEST_TOML, tmp_path / "out", only=["nope"])


def test_models_without_states_inputs_or_parameters(tmp_path: Path) -> None:
    lib = tmp_path / "modelica"
    (lib / "E").mkdir(parents=True)
    (lib / "E" / "package.mo").write_text(
        "package E\n"
        "  block Gain\n    parameter Real k = 2;\n    input Real u;\n    output Real y;\n"
        "  equation\n    y = k * u;\n  end Gain;\n"
        "  model Free\n    Real x(start = 1);\n  equation\n    der(x) = -x;\n  end Free;\n"
        "end E;\n"
    )
    toml = lib / "build.toml"
    toml.write_text(
        '[[fmu]]\nname = "gain"\nclass = "E.Gain"\nrole = "actuator"\n'
        '[[fmu]]\nname = "free"\nclass = "E.Free"\nrole = "structure"\n'
    )
    out = tmp_path / "out"
    build_all(toml, out, progress=lambda m: None)
    for fmi_type in ("CoSimulation", "ModelExchange"):
        gain = simulate_fmu(
            str(out / "gain.fmu"),
            fmi_type=fmi_type,
            stop_time=0.1,
            output_interval=0.01,
            start_values={"u": 3.0, "k": 4.0},
        )
        assert np.all(gain["y"] == 12.0)
        free = simulate_fmu(
            str(out / "free.fmu"),
            fmi_type=fmi_type,
            stop_time=1.0,
            output_interval=0.01,
            relative_tolerance=1e-8,
            output=["x"],
        )
        assert free["x"][-1] == pytest.approx(np.exp(-1.0), rel=1e-6)
