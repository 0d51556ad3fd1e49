"""The tolerance tube: value and time tolerance, NaN, truncated results, reference files."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from vco_cosim.errors import ConfigError
from vco_cosim.regress.reference import config_changes, read_reference, write_reference
from vco_cosim.regress.tube import Tolerance, check_signal, tube

H = 1e-3
T = np.arange(400) * H
Y = np.sin(2 * np.pi * 7.0 * T)  # range 2, smooth on the grid


def check(y_act, t_act=T, tol=None):
    return check_signal("x", T, Y, t_act, y_act, tol or Tolerance(rel_tol=1e-3))


def test_identical_result_passes_with_zero_violation():
    c = check(Y.copy())
    assert c.passed and c.max_violation == 0.0 and c.worst_time is None


def test_value_offset_inside_delta_passes_and_outside_fails():
    delta = 1e-3 * 2.0  # rel_tol x range
    assert check(Y + 0.9 * delta).passed
    c = check(Y + 1.5 * delta)
    assert not c.passed
    assert c.max_violation == pytest.approx(0.5 * delta, rel=1e-3)
    assert c.relative_violation == pytest.approx(0.5, rel=1e-2)


def test_time_shift_within_time_tol_passes_and_beyond_fails():
    ref = 1.0 - np.cos(2 * np.pi * 7.0 * T)  # starts from rest, like a co-simulation
    late = 1.0 - np.cos(2 * np.pi * 7.0 * (T - 2 * H))  # the same, 2 ms late

    def passes(time_tol: float) -> bool:
        return check_signal("x", T, ref, T, late, Tolerance(rel_tol=1e-4, time_tol=time_tol)).passed

    assert passes(2 * H)
    assert not passes(0.0)
    assert not passes(1 * H)


def test_tube_is_window_min_max_of_the_piecewise_linear_reference():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    y = np.array([0.0, 4.0, -2.0, 1.0])
    lo, hi = tube(t, y, Tolerance(rel_tol=0.0, abs_tol=0.5, time_tol=0.5))
    # at t=1 the window [0.5, 1.5] holds 2 (interp), 4 and 1 (interp)
    assert lo[1] == pytest.approx(1.0 - 0.5) and hi[1] == pytest.approx(4.0 + 0.5)
    # at t=0 the window is clipped to [0, 0.5]: values 0 and 2
    assert lo[0] == pytest.approx(-0.5) and hi[0] == pytest.approx(2.5)


def test_nan_in_both_is_equal_nan_in_one_is_infinite():
    ref = Y.copy()
    ref[10] = np.nan
    act = ref.copy()
    assert check_signal("f", T, ref, T, act, Tolerance()).passed
    act[20] = np.nan
    c = check_signal("f", T, ref, T, act, Tolerance())
    assert not c.passed and math.isinf(c.max_violation) and c.worst_time == pytest.approx(T[20])


def test_result_ending_early_fails_from_where_it_stops():
    c = check(Y[:300], t_act=T[:300])
    assert not c.passed
    assert np.all(np.isinf(c.violation[300:])) and np.all(c.violation[:300] == 0)


def test_decimated_reference_is_checked_at_its_own_times():
    ref_t, ref_y = T[::10], Y[::10]
    noisy = Y + np.where(np.arange(T.size) % 10 == 0, 0.0, 1.0)  # wrong only between samples
    assert check_signal("x", ref_t, ref_y, T, noisy, Tolerance(time_tol=0.0)).passed
    assert not check_signal("x", ref_t, ref_y, T, Y + 0.1, Tolerance(time_tol=0.0)).passed


def test_reference_file_round_trip(tmp_path):
    data = pd.DataFrame({"time": T, "x": Y * 1e-6, "f": np.full(T.size, np.nan)})
    meta = {"case": "c", "step": H, "config": {"structure": {"preset": "sdof"}}}
    path = tmp_path / "ref" / "c.csv"
    write_reference(path, data, meta)
    back, meta_back = read_reference(path)
    assert meta_back == meta
    assert np.allclose(back["x"], data["x"], rtol=1e-9, atol=0)
    assert back["f"].isna().all()
    assert [p.name for p in path.parent.iterdir()] == ["c.csv"]  # no temporary left


def test_reference_file_that_is_not_one_is_a_clear_error(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("time,a\n0,1\n")
    with pytest.raises(ConfigError, match="not a vco-cosim regression reference"):
        read_reference(path)


def test_config_changes_name_the_flattened_key():
    old = {"structure": {"preset": "sdof"}, "controller": {"kind": "lqr", "R": 1e-4}}
    new = {
        "structure": {"preset": "sdof", "parameters": {"k": 1.05e6}},
        "controller": {"kind": "lqr", "R": 1e-4},
    }
    assert config_changes(old, new) == ["structure.parameters.k: <unset> -> 1050000.0"]
    assert config_changes(old, old) == []
