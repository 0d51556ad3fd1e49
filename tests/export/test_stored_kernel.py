"""smc and adaptive-lqr: `design` writes controller.json's ``kernel``, `export` builds from it."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from export_helpers import write_rig
from fmu_driver import run_controller_fmu

from vco_cosim.cli import main
from vco_cosim.cosim.config import load_config
from vco_cosim.cosim.rig import build_rig
from vco_cosim.cosim.runner import design_from_config

TS = 5e-5
N_STEPS = 4000
#: the C kernel and the Python block evaluate the same sums in double; a different
#: summation order moves u_k by a few ulps (~1e-16 relative), far below the brief's bound
RTOL = 1e-12
#: windows of m = 200 samples: several SPSA iterations (three windows each) within the run
PARAMS = {"smc": "", "adaptive-lqr": "m = 200"}


def _acceleration(n: int) -> np.ndarray:
    """A broadband acceleration record (m/s2): two tones and white noise."""
    rng = np.random.default_rng(13)
    t = np.arange(n) * TS
    return 2.0 * np.sin(2 * np.pi * 146.0 * t) + np.sin(2 * np.pi * 407.0 * t) + rng.normal(size=n)


def _designed(tmp_path: Path, kind: str) -> tuple[Path, Path]:
    """The rig config of ``kind`` and the controller.json `design` writes from it."""
    cfg = write_rig(tmp_path, kind=kind, params=PARAMS[kind])
    out = tmp_path / f"{kind}.json"
    assert main(["design", str(cfg), "--out", str(out)]) == 0
    return cfg, out


def _reference(cfg_path: Path, ys: np.ndarray) -> np.ndarray:
    """u_k of the Python block designed from the same configuration."""
    cfg = load_config(cfg_path)
    with build_rig(cfg) as rig:
        controller = design_from_config(cfg, rig)
    controller.reset()
    u = np.array([controller.step(float(y)) for y in ys])
    if controller.kind == "adaptive-lqr":  # the run crossed several SPSA gain updates
        assert len(controller.history) >= 3
    return u


def _assert_close(got: np.ndarray, want: np.ndarray) -> None:
    assert got.shape == want.shape and np.any(want != 0.0)
    assert np.linalg.norm(got - want) <= RTOL * np.linalg.norm(want)


@pytest.mark.parametrize("fmi", ["2", "3"])
@pytest.mark.parametrize("kind", sorted(PARAMS))
def test_design_then_export_fmu_equals_the_block(tmp_path, kind, fmi):
    cfg, doc = _designed(tmp_path, kind)
    fmu_path = tmp_path / f"ctl{fmi}.fmu"
    assert main(["export", str(doc), "--fmu", str(fmu_path), "--fmi", fmi]) == 0
    ys = _acceleration(N_STEPS)
    got = run_controller_fmu(fmu_path, tmp_path, ys, TS)
    _assert_close(got, _reference(cfg, ys))


@pytest.mark.parametrize("kind", sorted(PARAMS))
def test_design_then_export_c_equals_the_block(tmp_path, kind):
    cfg, doc = _designed(tmp_path, kind)
    out = tmp_path / "c"
    assert main(["export", str(doc), "--c", str(out)]) == 0
    exe = tmp_path / "vco_ctl_test"
    sources = [str(out / n) for n in ("vco_ctl.c", "vco_ctl_params.c", "vco_ctl_test.c")]
    subprocess.run(["gcc", "-std=c99", "-O2", "-o", str(exe), *sources, "-lm"], check=True)
    ys = _acceleration(N_STEPS)
    text = "".join(f"{float(y)!r}\n" for y in ys)
    run = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True)
    got = np.array([float(v) for v in run.stdout.split()])
    _assert_close(got, _reference(cfg, ys))


def _spoiled(kernel: dict, how: str) -> object:
    spoiled = {"version": dict(kernel, version=2), "missing": None, "list": kernel["params"]}
    params = kernel["params"]
    spoiled["short"] = dict(kernel, params=params[:-1])
    spoiled["text"] = dict(kernel, params=[*params[:-1], "1.0"])
    spoiled["kind"] = dict(kernel, params=[params[0], 1.0, *params[2:]])
    spoiled["ts"] = dict(kernel, params=[*params[:2], 2 * params[2], *params[3:]])
    spoiled["seed"] = dict(kernel, params=[*params[:-4], 0.5, *params[-3:]])
    return spoiled[how]


@pytest.mark.parametrize(
    "how", ["version", "missing", "list", "short", "text", "kind", "ts", "seed"]
)
def test_a_bad_kernel_entry_is_one_line_naming_file_and_key(tmp_path, capsys, how):
    _, doc = _designed(tmp_path, "adaptive-lqr")
    data = json.loads(doc.read_text())
    data["kernel"] = _spoiled(data["kernel"], how)
    if data["kernel"] is None:
        del data["kernel"]
    doc.write_text(json.dumps(data))
    capsys.readouterr()
    out = tmp_path / "ctl.fmu"
    assert main(["export", str(doc), "--fmu", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(doc) in err[0] and "'kernel'" in err[0]
    assert not out.exists()


def test_the_kernel_round_trips_exactly(tmp_path):
    from vco_cosim.control.cexport import controller_params
    from vco_cosim.export.stored import load_exportable

    cfg_path, doc = _designed(tmp_path, "smc")
    cfg = load_config(cfg_path)
    with build_rig(cfg) as rig:
        controller = design_from_config(cfg, rig)
    stored = load_exportable(doc)
    assert stored.kind == "smc" and stored.sample_time == controller.sample_time
    assert np.array_equal(controller_params(stored), controller_params(controller))
