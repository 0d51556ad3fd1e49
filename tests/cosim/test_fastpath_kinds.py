"""The compiled loop runs every library kind through its C kernel (control/c/vco_ctl.c):
same record as the Python loop; a user's own controller still runs in the Python loop."""

from __future__ import annotations

import numpy as np
import pytest
from test_cosim_fmu_runs import config

from vco_cosim.cosim import fastpath
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import build_rig
from vco_cosim.cosim.runner import design_from_config

#: both loops evaluate the same law in the same order; what differs is the rounding of
#: a few sums (~1e-16) carried through a stable loop over 0.2 s: 1e-12 of each signal's
#: peak leaves a margin of > 1e3.
REL_TOL = 1e-12


def kind_config(kind: str, duration: float = 0.2, **params):
    return config(
        {"structure": {"preset": "rco"}},
        duration,
        disturbance={"kind": "white-noise"},
        sensor={"noise_std": 0.02},
        controller={"kind": kind, **params},
    )


def both_loops(cfg):
    if fastpath.load_library() is None:
        pytest.skip("no C compiler")
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        fast = simulate(rig, ctrl, fast_path=True)
        slow = simulate(rig, ctrl, fast_path=False)
    return ctrl, fast, slow


def assert_same_record(fast, slow) -> None:
    assert fast.fast_path and not slow.fast_path and len(fast.data) == len(slow.data)
    for column in fast.data.columns:
        a, b = fast.data[column].to_numpy(), slow.data[column].to_numpy()
        scale = max(np.max(np.abs(b)), 1e-300)
        assert np.max(np.abs(a - b)) <= REL_TOL * scale, column


def test_smc_runs_compiled_as_in_python(fmus) -> None:
    _, fast, slow = both_loops(kind_config("smc"))
    assert fast.stable and np.max(np.abs(slow.data["control"])) > 0.0
    assert_same_record(fast, slow)


def test_a_users_python_controller_runs_in_the_python_loop(fmus) -> None:
    class Damper:
        sample_time = 5e-5

        def reset(self) -> None:
            pass

        def step(self, y: float) -> float:
            return -0.01 * y

    cfg = kind_config("none", duration=0.01)
    with build_rig(cfg) as rig:
        res = simulate(rig, Damper(), fast_path=True)
    assert res.stable and not res.fast_path


def assert_same_frame(a, b) -> None:
    assert list(a.columns) == list(b.columns) and len(a) == len(b) > 0
    for column in a.columns:
        x, y = a[column].to_numpy(), b[column].to_numpy()
        if x.dtype.kind in "fc":
            assert np.allclose(x, y, rtol=REL_TOL, atol=0.0, equal_nan=True), column
        else:
            assert (x == y).all(), column


def test_adaptive_lqr_runs_compiled_as_in_python(fmus) -> None:
    """Evaluations of 230 samples (not a divisor of the 4000-step chunk: windows span
    chunks), the guard on: record, history and evaluations as from the Python loop."""
    cfg = kind_config("adaptive-lqr", duration=0.25, m=230, guard=True)
    if fastpath.load_library() is None:
        pytest.skip("no C compiler")
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        fast = simulate(rig, ctrl, fast_path=True)
        fast_frames = ctrl.history, ctrl.evaluations
        slow = simulate(rig, ctrl, fast_path=False)
    assert_same_record(fast, slow)
    assert len(fast_frames[0]) == 5000 // 460
    assert_same_frame(fast_frames[0], ctrl.history)
    assert_same_frame(fast_frames[1], ctrl.evaluations)
