"""The controller FMU (FMI 2 and 3): validated, and equal to the vco-cosim block."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from fmu_driver import ControllerFmu, run_controller_fmu

from vco_cosim.control.base import DiscreteStateSpaceController, NoController
from vco_cosim.control.design import design_controller
from vco_cosim.export.fmu import controller_fmu_bytes

TS = 5e-5
N_STEPS = 4000
#: The C kernel and the block evaluate the same sums in double; a different summation order
#: moves each u_k by a few ulps of the largest term (~1e-16 relative, amplified by the
#: controller's own gain over the run by at most its order's condition, far below 1e3):
#: 1e-12 normwise is the brief's bound and holds with a margin of >= 1e3.
RTOL = 1e-12


def _acceleration(n: int) -> np.ndarray:
    """A broadband acceleration record (m/s2): two tones and white noise."""
    rng = np.random.default_rng(11)
    t = np.arange(n) * TS
    return 3.0 * np.sin(2 * np.pi * 146.0 * t) + np.sin(2 * np.pi * 407.0 * t) + rng.normal(size=n)


def _random_stable(order: int) -> DiscreteStateSpaceController:
    rng = np.random.default_rng(order)
    q, _ = np.linalg.qr(rng.normal(size=(order, order)))
    a = q @ np.diag(rng.uniform(0.5, 0.999, order)) @ q.T
    return DiscreteStateSpaceController(
        a, rng.normal(size=(order, 1)), rng.normal(size=(1, order)), [[0.3]], TS, {}, "hinf"
    )


CONTROLLERS = {
    "lqr": lambda: design_controller("lqr", {"Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4}, TS),
    "linear-order-9": lambda: _random_stable(9),
    "smc": lambda: design_controller("smc", {}, TS),
    # windows of m = 200 samples: several SPSA iterations (three windows each) in the run
    "adaptive-lqr": lambda: design_controller("adaptive-lqr", {"m": 200}, TS),
    "none": lambda: NoController(TS, {}),
}


def _write(tmp_path: Path, controller, fmi: str) -> Path:
    path = tmp_path / f"ctl{fmi}.fmu"
    path.write_bytes(controller_fmu_bytes(controller, fmi))
    return path


def _reference(controller, ys: np.ndarray) -> np.ndarray:
    controller.reset()
    return np.array([controller.step(float(y)) for y in ys])


@pytest.mark.parametrize("fmi", ["2", "3"])
@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_fmu_equals_the_block(tmp_path, name, fmi):
    controller = CONTROLLERS[name]()
    path = _write(tmp_path, controller, fmi)
    assert validate_fmu(str(path)) == []
    ys = _acceleration(N_STEPS)
    got = run_controller_fmu(path, tmp_path, ys, TS)
    want = _reference(controller, ys)
    scale = max(np.linalg.norm(want), np.finfo(float).tiny)
    assert np.linalg.norm(got - want) <= RTOL * scale
    if name == "none":
        assert not got.any()
    if name == "adaptive-lqr":  # the run crossed several SPSA iterations (gain updates)
        assert len(controller.history) >= 3


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_a_step_of_k_samples_advances_k_samples_with_the_input_held(tmp_path, fmi):
    controller = CONTROLLERS["lqr"]()
    path = _write(tmp_path, controller, fmi)
    ys = _acceleration(60)[::3]
    coarse, fine = ControllerFmu(path, tmp_path / "a"), ControllerFmu(path, tmp_path / "b")
    for y in ys:
        u_coarse = coarse.output(float(y))
        assert u_coarse == fine.output(float(y))
        coarse.step(3 * TS)
        for _ in range(3):
            fine.output(float(y))
            fine.step(TS)
    assert coarse.output(0.0) == fine.output(0.0) != 0.0


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_a_step_that_is_not_a_multiple_of_ts_is_an_error(tmp_path, fmi):
    from fmpy.fmi1 import FMICallException

    path = _write(tmp_path, CONTROLLERS["lqr"](), fmi)
    fmu = ControllerFmu(path, tmp_path)
    fmu.output(1.0)
    with pytest.raises(FMICallException):
        fmu.step(1.5 * TS)


def test_u_depends_directly_on_the_acceleration(tmp_path):
    from fmpy import read_model_description

    for fmi in ("2", "3"):
        md = read_model_description(str(_write(tmp_path, CONTROLLERS["lqr"](), fmi)))
        (out,) = md.outputs
        assert out.variable.name == "u"
        assert [v.name for v in out.dependencies] == ["acceleration"]
