"""design_controller: registry, parameter validation, purity and independence of structures."""

from __future__ import annotations

import ast
import inspect
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vco_cosim.control as control_pkg
import vco_cosim.control.design as design
from vco_cosim.control import (
    LQR_MANUAL,
    DiscreteStateSpaceController,
    NoController,
    available_kinds,
    controller_from_dict,
    design_controller,
    register,
)
from vco_cosim.control.lqr import lqr_gain
from vco_cosim.errors import DesignError
from vco_cosim.vco import ActuatorParams, VCOParams, design_plant

TS = 5e-5


def test_kinds() -> None:
    assert {"lqr", "none"} <= set(available_kinds())
    assert isinstance(design_controller("none", {}, TS), NoController)


def test_signature_takes_no_structure() -> None:
    """The design sees the actuator model and the VCO only (the point of VCO-MFC)."""
    params = list(inspect.signature(design_controller).parameters)
    assert params == ["kind", "params", "sample_time", "actuator", "vco", "force"]
    assert inspect.signature(design_controller).parameters["force"].kind.name == "KEYWORD_ONLY"


def test_design_is_pure_and_deterministic() -> None:
    a = design_controller("lqr", dict(LQR_MANUAL), TS, ActuatorParams(), VCOParams())
    b = design_controller("lqr", dict(LQR_MANUAL), TS, ActuatorParams(), VCOParams())
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())
    params = {"Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4}
    design_controller("lqr", params, TS)
    assert params == {"Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4}  # caller's dict untouched


def test_control_package_never_imports_cosim_or_structures() -> None:
    root = Path(control_pkg.__file__).parent
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert not name.startswith(("vco_cosim.cosim", "vco_cosim.fmu")), (path, name)
    code = (
        "import json, sys, vco_cosim.control; "
        "print(json.dumps([m for m in sys.modules if m.startswith('vco_cosim.')]))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = json.loads(out.stdout)
    assert "vco_cosim.control.design" in loaded
    assert not [m for m in loaded if m.startswith(("vco_cosim.cosim", "vco_cosim.fmu"))]


def test_meta_records_the_design() -> None:
    c = design_controller("lqr", {"Q": [1, 1, 1.5, 1], "R": 1e-4}, TS)
    d = c.to_dict()["design"]
    assert d["actuator"] == ActuatorParams().to_dict() and d["vco"] == VCOParams().to_dict()
    assert d["Q"] == [1.0, 1.0, 1.5, 1.0] and d["R"] == 1e-4
    k = lqr_gain(design_plant(), np.array([1, 1, 1.5, 1.0]), 1e-4).K[0]
    np.testing.assert_allclose(d["K"], k, rtol=1e-12)
    assert d["discretization"] == "tustin" and d["noise_ratio"] == 1e-4


def test_json_round_trip_gives_the_same_outputs() -> None:
    c = design_controller("lqr", {}, TS)
    back = controller_from_dict(json.loads(json.dumps(c.to_dict())))
    ys = np.sin(np.arange(200) * 0.05)
    assert [c.step(y) for y in ys] == [back.step(y) for y in ys]


@pytest.mark.parametrize(
    ("params", "key"),
    [
        ({"Q": [1.0, 0.0, 1.5, 1.0]}, "Q"),
        ({"Q": [1.0, -1.0, 1.5, 1.0]}, "Q"),
        ({"Q": [1.0, 1.0, 1.5]}, "Q"),
        ({"Q": [1.0, math.nan, 1.5, 1.0]}, "Q"),
        ({"Q": "1111"}, "Q"),
        ({"R": 0.0}, "R"),
        ({"R": -1e-4}, "R"),
        ({"R": math.inf}, "R"),
        ({"R": "1e-4"}, "R"),
        ({"noise_ratio": 0.0}, "noise_ratio"),
        ({"discretization": "euler"}, "discretization"),
        ({"band_hz": [1000.0, 50.0]}, "band_hz"),
        ({"Qq": [1, 1, 1, 1]}, "Qq"),
    ],
)
def test_bad_parameters_are_named(params, key) -> None:
    with pytest.raises(DesignError, match=key):
        design_controller("lqr", params, TS)


def test_noise_ratio_alias() -> None:
    a = design_controller("lqr", {"kalman_noise_ratio": 1e-3}, TS)
    b = design_controller("lqr", {"noise_ratio": 1e-3}, TS)
    np.testing.assert_array_equal(a.A, b.A)
    assert a.meta["noise_ratio"] == 1e-3
    with pytest.raises(DesignError, match="not both"):
        design_controller("lqr", {"kalman_noise_ratio": 1e-3, "noise_ratio": 1e-3}, TS)


def test_bad_kind_and_sample_time() -> None:
    with pytest.raises(DesignError, match="hinf-x"):
        design_controller("hinf-x", {}, TS)
    with pytest.raises(DesignError, match="sample_time"):
        design_controller("lqr", {}, 0.0)
    with pytest.raises(DesignError, match="Nyquist"):
        design_controller("lqr", {}, 1.0 / 1500.0)
    with pytest.raises(DesignError, match="unknown parameter"):
        design_controller("none", {"R": 1.0}, TS)


def test_vco_violating_2_20_is_refused() -> None:
    with pytest.raises(DesignError, match="2.20"):
        design_controller("lqr", {}, TS, vco=VCOParams(mv=1e-3, kv=1e4))


def test_registering_a_kind(monkeypatch) -> None:
    # a private copy of the registry: the kind must not leak into other tests
    # (the regression suite designs every registered kind)
    monkeypatch.setattr(design, "_REGISTRY", dict(design._REGISTRY))

    @register("test-gain")
    def _design(params, sample_time, actuator, vco):
        return DiscreteStateSpaceController(
            np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[-params["g"]]], sample_time
        )

    assert design_controller("test-gain", {"g": 2.0}, TS).step(1.5) == -3.0
    with pytest.raises(ValueError, match="twice"):
        register("test-gain")(lambda *a: None)
