"""The tuning's loss kernel gives what simulate_linear gives (issue 12 item 4)."""

from __future__ import annotations

import platform
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.linalg as sla

from vco_cosim.ckernel import kernel_function
from vco_cosim.control.design import design_controller
from vco_cosim.cosim.config import RigConfig
from vco_cosim.tuning import fast_loss
from vco_cosim.tuning.linear_rig import LinearRig, simulate_linear

LQR_MANUAL = design_controller("lqr", {"Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4}, 5e-5)
#: the kernel adds the same products in the same order as dss.c; a compiler that fuses
#: multiply-adds differently may change the last bits of a sum, no more
ULPS = 1e-12


def linear_rig(
    noise_std: float = 0.0, bound: float | None = None, preset: str = "rco"
) -> LinearRig:
    sim = {"step": 5e-5, "duration": 0.2, "seed": 7}
    if bound is not None:
        sim["divergence_bound"] = bound
    return LinearRig.from_config(
        RigConfig.from_dict(
            {
                "simulation": sim,
                "structure": {"preset": preset},
                "actuator": {"preset": "proof-mass"},
                "disturbance": {"kind": "white-noise", "variance": 1.0, "interpolation": "hold"},
                "sensor": {"noise_std": noise_std},
            }
        )
    )


@pytest.mark.parametrize("noise_std", [0.0, 0.3])
def test_the_loss_rows_are_simulate_linears(noise_std) -> None:
    lin = linear_rig(noise_std)
    y = fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=3)
    ref = simulate_linear(lin, LQR_MANUAL, 0.2, seed=3)
    for i, column in enumerate(("acceleration_true", "acceleration", "control")):
        scale = np.max(np.abs(ref[column]))
        assert np.max(np.abs(y[:, i] - ref[column])) <= ULPS * scale, column


def test_other_loop_sizes_take_the_general_loop_with_the_same_rows() -> None:
    """Structure#5 closes a loop of another size than the RCO's 10 states (the kernel's
    constant-size copy): the general copy gives simulate_linear's rows too."""
    lin = linear_rig(preset="structure5")
    assert lin.model.close(LQR_MANUAL)[0].shape[0] != 10
    y = fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=5)
    ref = simulate_linear(lin, LQR_MANUAL, 0.2, seed=5)
    for i, column in enumerate(("acceleration_true", "acceleration", "control")):
        scale = np.max(np.abs(ref[column]))
        assert np.max(np.abs(y[:, i] - ref[column])) <= ULPS * scale, column


def test_the_signals_of_a_seed_are_drawn_once_and_a_new_seed_draws_anew(monkeypatch) -> None:
    lin = linear_rig()
    draws = []
    real = fast_loss._signals
    monkeypatch.setattr(fast_loss, "_signals", lambda lin, *a: draws.append(a) or real(lin, *a))
    first = fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=21)
    again = fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=21)
    other = fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=22)
    assert draws == [(4000, 21), (4000, 22)]
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


@pytest.mark.parametrize("noise_std", [0.0, 0.3])
def test_the_signals_are_the_rigs(noise_std) -> None:
    """The disturbance of ``lin.signals`` to the bit; its noise, or None where it is zero."""
    lin = linear_rig(noise_std)
    assert lin.disturbance.kind == "white-noise" and lin.disturbance.variance == 1.0
    d, noise = fast_loss._signals(lin, 4000, 17)
    d_ref, noise_ref = lin.signals(4000, 17)
    np.testing.assert_array_equal(d, d_ref)
    if noise_std == 0.0:
        assert noise is None and not np.any(noise_ref)
    else:
        np.testing.assert_array_equal(noise, noise_ref)


def test_a_diverging_loop_leaves_nan_after_the_stop() -> None:
    """A bound below the response trips the divergence check: both stop at the same step."""
    lin = linear_rig(bound=1e-3)
    y = fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=3)
    ref = simulate_linear(lin, LQR_MANUAL, 0.2, seed=3)
    assert np.isnan(y[:, 1]).any()
    np.testing.assert_array_equal(np.isnan(y[:, 1]), np.isnan(ref["acceleration"]))


# --------------------------------------------------------------------------- dss_loss


#: closed_loop_losses sums y² in sample order, loss_418 by BLAS's ddot (another order): for
#: n positive terms the two sums differ by at most (n - 1) u relative each (Higham, 4.3)
def _sum_order_tol(n: int) -> float:
    return 2 * n * np.finfo(float).eps + ULPS


def _loss_418_of_rows(y: np.ndarray) -> float:
    acc, u = y[:, 1], y[:, 2]
    return float((np.dot(acc, acc) + np.dot(u, u)) / acc.size)


OTHER = design_controller("lqr", {"Q": [3.0, 4.0, 13.0, 4.0], "R": 2e-3}, 5e-5)


@pytest.mark.parametrize("noise_std", [0.0, 0.3])
def test_the_kernel_loss_is_loss_418_of_the_rows(noise_std) -> None:
    lin = linear_rig(noise_std)
    for ctrl in (LQR_MANUAL, OTHER):
        ref = _loss_418_of_rows(fast_loss.loss_outputs(lin, ctrl, 0.2, seed=3))
        (got,) = fast_loss.closed_loop_losses(lin, [ctrl], 0.2, seed=3)
        assert got == pytest.approx(ref, rel=_loop_rounding_tol(lin, ctrl, 4000))


def _loop_rounding_tol(lin: LinearRig, ctrl, n: int) -> float:
    """How far two evaluations of one closed loop that group its sums otherwise (dss_loss:
    the closed-loop matrix; dss_split_loss: rig and controller apart) may differ in (4.18).

    Each step is exact for the loop's data perturbed by gamma_m ~ m u relative (m terms per
    sum, Higham 3.5); the error so put into the state at step j reaches step k through
    A^(k-j), so the states' relative error stays below gamma_m sum_k ||A^k|| (in the
    balanced coordinates, where the states are of one scale), the quadratic loss's twice
    that; x10 for both kernels and the sum order. From the problem: ~1e-8 for these loops
    (spectral radius 0.9999, sum ~3e5), against ~1e-15 found."""
    a = lin.model.close(ctrl)[0]
    balanced, _ = sla.matrix_balance(a, permute=False)
    m = a.shape[0] + 3
    amp, power = 0.0, np.eye(a.shape[0])
    for _ in range(n):
        amp += np.linalg.norm(power)
        power = power @ balanced
    return 10 * 2 * m * np.finfo(float).eps / 2 * amp + _sum_order_tol(n)


@pytest.mark.parametrize("noise_std", [0.0, 0.3])
def test_the_split_loops_give_the_closed_loop_matrixs_loss(noise_std, monkeypatch) -> None:
    """dss_split_loss (rig and controller apart, without LinearRig.close) gives the loss of
    dss_loss on the closed-loop matrix, to the rounding of the loop."""
    lin = linear_rig(noise_std)
    split = fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=8)
    monkeypatch.setattr(fast_loss, "_split_kernel", lambda: None)
    whole = fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=8)
    for ctrl, got, ref in zip((LQR_MANUAL, OTHER), split, whole, strict=True):
        assert got == pytest.approx(ref, rel=_loop_rounding_tol(lin, ctrl, 4000))


def test_the_split_loops_need_no_closed_loop_matrix(monkeypatch) -> None:
    lin = linear_rig()
    expected = fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=2)

    def no_close(controller):
        raise AssertionError("the split kernel closes the loop itself")

    monkeypatch.setattr(type(lin.model), "close", lambda self, c: no_close(c))
    assert fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=2) == expected


@pytest.mark.parametrize("noise_std", [0.0, 0.3])
def test_a_pair_in_one_call_is_two_calls_bit_for_bit(noise_std) -> None:
    lin = linear_rig(noise_std)
    pair = fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=9)
    singles = [fast_loss.closed_loop_losses(lin, [c], 0.2, seed=9)[0] for c in (LQR_MANUAL, OTHER)]
    assert pair == singles and pair[0] != pair[1]


@pytest.mark.parametrize("noise_std", [0.0, 0.3])
def test_two_four_and_eight_lanes_give_the_same_numbers(monkeypatch, noise_std) -> None:
    """The AVX copy (4 lanes) and the AVX-512 copies (8 lanes; the RCO pair's with its
    matrices in registers), where the CPU has them, add the same products in the same order
    as the 2-lane copy: element-wise IEEE arithmetic, no fused multiply-add."""
    lin = linear_rig(noise_std)
    found = {}
    for lanes in (2, 4, 8):
        monkeypatch.setattr(fast_loss, "LANES", lanes)
        pair = fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=4)
        found[lanes] = [*pair, *fast_loss.closed_loop_losses(lin, [OTHER], 0.2, seed=4)]
    assert found[2] == found[4] == found[8]
    assert found[2][1] == found[2][2]


def test_other_loop_sizes_give_the_rows_loss_too() -> None:
    lin = linear_rig(preset="structure5")
    ref = _loss_418_of_rows(fast_loss.loss_outputs(lin, LQR_MANUAL, 0.2, seed=5))
    got = fast_loss.closed_loop_losses(lin, [LQR_MANUAL, LQR_MANUAL], 0.2, seed=5)
    assert got[0] == got[1] == pytest.approx(ref, rel=_loop_rounding_tol(lin, LQR_MANUAL, 4000))


def test_a_diverging_loop_has_infinite_loss_and_leaves_its_partner() -> None:
    lin = linear_rig(bound=1e-3)
    assert fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=3) == [np.inf] * 2
    assert fast_loss.closed_loop_losses(lin, [OTHER], 0.2, seed=3) == [np.inf]
    wide = linear_rig(bound=1e9)
    alone = fast_loss.closed_loop_losses(wide, [OTHER], 0.2, seed=3)[0]
    unstable = _unstable_controller()
    pair = fast_loss.closed_loop_losses(wide, [unstable, OTHER], 0.2, seed=3)
    assert pair == [np.inf, alone]


def _unstable_controller():
    """LQR-Manual with its sign flipped: positive feedback, the loop diverges."""
    from vco_cosim.control.base import DiscreteStateSpaceController

    c = LQR_MANUAL
    return DiscreteStateSpaceController(c.A, c.B, -50.0 * c.C, -50.0 * c.D, c.Ts)


def test_loops_the_kernel_does_not_cover_take_the_rows(monkeypatch) -> None:
    """Where the measured acceleration is not acceleration_true + n_k exactly (another
    sensor model), the loss comes from the general rows, the same value to rounding."""
    lin = linear_rig(0.3)
    monkeypatch.setattr(fast_loss, "_split_kernel", lambda: None)  # the closed-loop matrix
    fast = fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=3)
    monkeypatch.setattr(fast_loss, "_noise_is_added", lambda system: False)
    general = fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=3)
    assert general == pytest.approx(fast, rel=_sum_order_tol(4000))
    rows = fast_loss.loss_outputs(lin, OTHER, 0.2, seed=3)
    assert general[1] == _loss_418_of_rows(rows)


def test_other_disturbances_are_the_rigs_too() -> None:
    """Not unit white noise (here variance 4, mean 0.5): the master's own generation."""
    import dataclasses

    lin = linear_rig()
    spec = dataclasses.replace(lin.disturbance, variance=4.0, mean=0.5)
    lin = dataclasses.replace(lin, disturbance=spec)
    d, noise = fast_loss._signals(lin, 4000, 17)
    np.testing.assert_array_equal(d, lin.signals(4000, 17)[0])
    assert noise is None and abs(np.mean(d) - 0.5) < 0.2


@pytest.mark.parametrize("noise_std", [0.0, 0.3])
def test_two_and_four_lanes_of_the_closed_loop_matrix_give_the_same_numbers(
    monkeypatch, noise_std
) -> None:
    """dss_loss (the closed-loop matrix, the kernel of rigs other than SampledRig): its AVX
    copy, where the CPU has it, adds what the 2-lane copy adds in the same order."""
    lin = linear_rig(noise_std)
    monkeypatch.setattr(fast_loss, "_split_kernel", lambda: None)
    found = {}
    for lanes in (0, 2, 4):
        monkeypatch.setattr(fast_loss, "LANES", lanes)
        found[lanes] = fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=6)
    assert found[0] == found[2] == found[4]


@pytest.mark.parametrize("noise_std", [0.0, 0.3])
def test_without_any_kernel_the_loss_is_simulate_linears(monkeypatch, noise_std) -> None:
    """No C compiler: every kernel None, the loss of simulate_linear's rows (loss_418),
    equal to the compiled loss to the rounding of the loop."""
    lin = linear_rig(noise_std)
    fast = fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=5)
    for name in ("_kernel", "_loss_kernel", "_split_kernel"):
        monkeypatch.setattr(fast_loss, name, lambda: None)
    slow = fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=5)
    for ctrl, got, ref in zip((LQR_MANUAL, OTHER), slow, fast, strict=True):
        run = simulate_linear(lin, ctrl, 0.2, seed=5)
        assert got == _loss_418_of_rows(
            np.column_stack([run[c] for c in ("acceleration_true", "acceleration", "control")])
        )
        assert got == pytest.approx(ref, rel=_loop_rounding_tol(lin, ctrl, 4000))


@pytest.mark.skipif(
    shutil.which("clang") is None or platform.machine() != "x86_64", reason="no clang on x86-64"
)
def test_a_clang_build_gives_the_gcc_builds_numbers(monkeypatch, tmp_path) -> None:
    """clang (no optimize("fp-contract=off"), no __builtin_shuffle) builds the kernel with
    its 2- and 4-lane loops: element-wise IEEE arithmetic, no FMA on x86-64 without -march,
    so the numbers of GCC's build for any lane count asked."""
    lin = linear_rig(0.3)
    monkeypatch.setattr(fast_loss, "LANES", 2)
    ref = fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=4)
    monkeypatch.setenv("CC", "clang")
    monkeypatch.setenv("VCO_COSIM_CACHE", str(tmp_path))
    fn = fast_loss._split_kernel.__wrapped__()
    assert fn is not None, "dss_loop.c does not build with clang"
    monkeypatch.setattr(fast_loss, "_split_kernel", lambda: fn)
    for lanes in (0, 2, 4, 8):
        monkeypatch.setattr(fast_loss, "LANES", lanes)
        assert fast_loss.closed_loop_losses(lin, [LQR_MANUAL, OTHER], 0.2, seed=4) == ref


def _cpu_flags() -> set[str]:
    """This CPU's feature flags as Linux lists them (empty where there is no such list)."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return set()
    return next((set(ln.split(":", 1)[1].split()) for ln in lines if ln.startswith("flags")), set())


@pytest.mark.skipif(fast_loss._split_kernel() is None, reason="no C compiler")
def test_the_lanes_asked_are_the_lanes_run_where_the_cpu_has_them() -> None:
    """The copy dss_loss and dss_split_loss run: the one asked (0: the widest) where the
    CPU has it by its /proc/cpuinfo flags (read apart from __builtin_cpu_supports), else
    the next narrower; 8 lanes only where built and for rows that fill 8-lane vectors."""
    from ctypes import c_long

    def fn(name: str, args: list) -> Any:
        got = kernel_function(fast_loss.SOURCE, "dss_loop", name, args, "-O3")
        assert got is not None
        return got

    flags = _cpu_flags() if platform.machine() in ("x86_64", "AMD64") else set()
    four = 4 if "avx" in flags else 2
    rco = 8 if four == 4 and "avx512f" in flags and fn("dss_v8_built", [])() else four
    loss, split = fn("dss_loss_lanes", [c_long]), fn("dss_split_lanes", [c_long] * 3)
    assert [loss(lanes) for lanes in (0, 2, 4)] == [four, 2, four]
    assert [split(lanes, 6, 4) for lanes in (0, 2, 4, 8)] == [rco, 2, four, rco]  # the RCO's
    assert split(8, 8, 4) == four  # 12 rig rows: not one 8-lane vector per column
