"""`vco-cosim export controller.json --fmu / --c`: outputs, markers, refusals."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from vco_cosim.cli import main
from vco_cosim.control.base import load_controller
from vco_cosim.outputs import MARKER_NAME


@pytest.fixture
def controller_json(rig_toml, tmp_path):
    out = tmp_path / "controller.json"
    assert main(["design", str(rig_toml), "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_export_fmu_writes_a_valid_fmu_and_replaces_its_own(controller_json, tmp_path, fmi):
    out = tmp_path / "ctl.fmu"
    args = ["export", str(controller_json), "--fmu", str(out), "--fmi", fmi]
    assert main(args) == 0
    assert validate_fmu(str(out)) == []
    first = out.read_bytes()
    assert main(args) == 0  # a previous output of vco-cosim: replaced
    assert out.read_bytes() == first  # reproducible build of the same law


def test_export_fmu_refuses_a_foreign_file(controller_json, tmp_path, capsys):
    out = tmp_path / "ctl.fmu"
    out.write_bytes(b"PK\x03\x04 not ours")
    assert main(["export", str(controller_json), "--fmu", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not written by vco-cosim" in err[0]
    assert f"--fmu {out}:" in err[0]  # the option as given
    assert out.read_bytes() == b"PK\x03\x04 not ours"


def test_export_fmu_of_a_bad_controller_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "controller.json"
    bad.write_text(json.dumps({"kind": "lqr"}))
    assert main(["export", str(bad), "--fmu", str(tmp_path / "ctl.fmu")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "controller.json" in err[0]
    assert not (tmp_path / "ctl.fmu").exists()


def test_export_c_writes_a_marked_folder_whose_program_equals_the_block(controller_json, tmp_path):
    out = tmp_path / "c"
    assert main(["export", str(controller_json), "--c", str(out)]) == 0
    assert (out / MARKER_NAME).is_file()
    exe = tmp_path / "vco_ctl_test"
    sources = [str(out / n) for n in ("vco_ctl.c", "vco_ctl_params.c", "vco_ctl_test.c")]
    subprocess.run(["gcc", "-std=c99", "-O2", "-o", str(exe), *sources, "-lm"], check=True)
    ys = np.random.default_rng(5).normal(size=500)
    text = "".join(f"{float(y)!r}\n" for y in ys)
    run = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True)
    got = np.array([float(v) for v in run.stdout.split()])
    controller = load_controller(controller_json)
    want = np.array([controller.step(float(y)) for y in ys])
    assert np.linalg.norm(got - want) <= 1e-12 * np.linalg.norm(want)


def test_float32_applies_to_c_only(controller_json, tmp_path, capsys):
    args = ["export", str(controller_json), "--fmu", str(tmp_path / "c.fmu"), "--float32"]
    assert main(args) == 2
    assert "--float32" in capsys.readouterr().err
