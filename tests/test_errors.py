"""Numbers in error messages read as Python numbers, never as numpy reprs."""

from __future__ import annotations

import numpy as np
import pytest

from vco_cosim.control.base import DiscreteStateSpaceController
from vco_cosim.control.design import design_controller
from vco_cosim.errors import DesignError, SimulationError, plain


@pytest.mark.parametrize(
    ("value", "shown"),
    [
        (np.float64("nan"), "nan"),
        (np.float64(0.1), "0.1"),
        (np.int64(3), "3"),
        (np.array([1.0, np.inf]), "[1.0, inf]"),
        (0.1, "0.1"),
        ([np.float64(2.5), 1], "[2.5, 1]"),
        ((np.float64(50.0), np.float64(1e3)), "(50.0, 1000.0)"),
        ("tustin", "'tustin'"),
    ],
)
def test_plain(value: object, shown: str) -> None:
    assert plain(value) == shown


def test_controller_input_message_is_plain() -> None:
    ctrl = DiscreteStateSpaceController([[0.5]], [[1.0]], [[1.0]], [[0.0]], 5e-5)
    with pytest.raises(SimulationError) as info:
        ctrl.step(np.float64("nan"))
    assert str(info.value) == "controller input y is not finite (nan)"


def test_design_parameter_message_is_plain() -> None:
    with pytest.raises(DesignError) as info:
        design_controller("lqr", {"R": np.float64(-1.0)}, 5e-5)
    assert "got -1.0" in str(info.value) and "np.float64" not in str(info.value)
