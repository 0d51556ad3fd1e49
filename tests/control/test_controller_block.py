"""Controller protocol, the discrete state-space block and controller.json."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vco_cosim.control import (
    Controller,
    DiscreteStateSpaceController,
    NoController,
    controller_from_dict,
    load_controller,
    save_controller,
)
from vco_cosim.errors import ConfigError, SimulationError

TS = 5e-5


def _random_block(n: int = 3, seed: int = 0) -> DiscreteStateSpaceController:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, n)) * 0.3
    return DiscreteStateSpaceController(
        a, rng.normal(size=(n, 1)), rng.normal(size=(1, n)), [[0.1 / 3]], TS, {"x": 1}
    )


def test_step_implements_the_contract() -> None:
    c = _random_block()
    ys = np.random.default_rng(2).normal(size=20)
    xi = np.zeros(3)
    for y in ys:
        expected = (c.C @ xi)[0] + c.D[0, 0] * y
        assert c.step(float(y)) == pytest.approx(expected, rel=1e-14, abs=1e-15)
        xi = c.A @ xi + c.B[:, 0] * y
    np.testing.assert_allclose(c.state, xi, rtol=1e-14)


def test_reset_restarts_from_zero_state() -> None:
    c = _random_block()
    first = [c.step(1.0) for _ in range(5)]
    c.reset()
    assert [c.step(1.0) for _ in range(5)] == first


def test_is_a_controller() -> None:
    assert isinstance(_random_block(), Controller)
    assert isinstance(NoController(TS), Controller)


def test_no_controller_outputs_zero() -> None:
    n = NoController(TS)
    assert [n.step(y) for y in (1.0, -3.0, 1e6)] == [0.0, 0.0, 0.0]
    assert n.order == 0 and n.sample_time == TS


def test_non_finite_input_is_refused() -> None:
    with pytest.raises(SimulationError, match="not finite"):
        _random_block().step(math.nan)


def test_json_round_trip_is_exact(tmp_path) -> None:
    c = _random_block(4, seed=5)
    path = save_controller(c, tmp_path / "controller.json")
    back = load_controller(path)
    for name in "ABCD":
        np.testing.assert_array_equal(getattr(back, name), getattr(c, name))
    assert back.sample_time == c.sample_time and back.meta == c.meta and back.kind == c.kind
    data = json.loads(path.read_text())
    assert set(data) == {"kind", "sample_time", "A", "B", "C", "D", "design"}
    assert not list(tmp_path.glob(".*tmp"))


def test_no_controller_round_trip() -> None:
    back = DiscreteStateSpaceController.from_dict(
        json.loads(json.dumps(NoController(TS).to_dict()))
    )
    assert isinstance(back, NoController) and back.step(2.0) == 0.0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"A": [[1.0, 2.0]]}, "shape"),
        ({"B": [[1.0], [math.nan]]}, "non-finite"),
        ({"sample_time": 0.0}, "sample_time"),
        ({"C": "abc"}, "C"),
        ({"extra": 1}, "unknown key"),
    ],
)
def test_bad_descriptions_raise_config_error(change, message) -> None:
    data = {"kind": "x", "sample_time": TS, "A": [[0.5, 0], [0, 0.2]], "B": [[1.0], [0.0]]}
    data |= {"C": [[1.0, 1.0]], "D": [[0.0]]}
    data |= change
    with pytest.raises(ConfigError, match=message):
        controller_from_dict(data)


def test_missing_key_is_named() -> None:
    with pytest.raises(ConfigError, match="D"):
        controller_from_dict({"kind": "x", "sample_time": TS, "A": [], "B": [], "C": [[]]})


def test_unreadable_file_names_the_file(tmp_path) -> None:
    bad = tmp_path / "controller.json"
    bad.write_text("{not json")
    with pytest.raises(ConfigError, match="controller.json"):
        load_controller(bad)
