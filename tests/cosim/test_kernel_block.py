"""cosim/kernel_block.py: a stored smc / adaptive-lqr law stepped in its C kernel equals
the Python block it was designed as."""

from __future__ import annotations

import pickle
import platform

import numpy as np
import pytest

from vco_cosim.control import cexport
from vco_cosim.control.design import design_controller
from vco_cosim.cosim import fastpath
from vco_cosim.cosim.kernel_block import KernelBlock
from vco_cosim.export.stored import StoredKernel

TS = 5e-5

pytestmark = pytest.mark.skipif(fastpath.load_library() is None, reason="no C compiler")


def _stored(block) -> StoredKernel:
    params = cexport.controller_params(block)
    return StoredKernel(block.kind, block.sample_time, params.tolist())


def _signal(n: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.standard_normal(n)) * 1e-2 + rng.standard_normal(n)


def _outputs(controller, y: np.ndarray) -> np.ndarray:
    controller.reset()
    return np.array([controller.step(v) for v in y])


@pytest.mark.parametrize("kind", ["smc", "adaptive-lqr"])
def test_kernel_block_steps_as_the_designed_block(kind: str) -> None:
    # issue 12's line for the kernels: equal to their Python blocks to 1e-12 over 20,000
    # steps (the kernel's order of operations differs only at rounding level)
    params = {"m": 500} if kind == "adaptive-lqr" else {}
    block = design_controller(kind, params, TS)
    y = _signal(20_000)
    expected = _outputs(block, y)
    got = _outputs(KernelBlock(_stored(block)), y)
    scale = np.max(np.abs(expected))
    assert scale > 0 and np.max(np.abs(got - expected)) <= 1e-12 * scale


def test_reset_and_pickle_restart_the_law() -> None:
    block = KernelBlock(_stored(design_controller("smc", {}, TS)))
    y = _signal(500)
    first = _outputs(block, y)
    again = _outputs(block, y)
    copy = pickle.loads(pickle.dumps(block))  # as an isolated run's worker receives it
    assert np.array_equal(first, again) and np.array_equal(first, _outputs(copy, y))
    assert copy.kind == "smc" and copy.sample_time == TS
    assert np.array_equal(fastpath.kernel_params(copy), np.array(block.kernel_params))


def _linear_reference(a, b, c, d, y: np.ndarray) -> np.ndarray:
    """u_k = C x_k + D y_k, x_{k+1} = A x_k + B y_k with vco_ctl.c's sums: each product
    added to a 0.0 in index order, then the y term (Python floats, IEEE double)."""
    n = a.shape[0]
    x, out = [0.0] * n, []
    for v in y.tolist():
        s = 0.0
        for j in range(n):
            s += float(c[0, j]) * x[j]
        out.append(s + float(d[0, 0]) * v)
        rows = []
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += float(a[i, j]) * x[j]
            rows.append(s + float(b[i, 0]) * v)
        x = rows
    return np.array(out)


@pytest.mark.skipif(platform.machine() != "x86_64", reason="other ISAs may fuse multiply-adds")
@pytest.mark.parametrize("n", [1, 2, 4, 6, 7, 9])
def test_the_linear_law_is_its_sums_in_order_unrolled_or_not(n: int) -> None:
    """The kernel's linear law, spelt out for n <= 6 (ctl_step) or looped (n > 6), adds
    the same products in the same order: bit for bit the sequential sums (x86-64 without
    -march has no FMA, so nothing is contracted)."""
    from cosim_helpers import LinearController

    rng = np.random.default_rng(n)
    a = rng.standard_normal((n, n))
    a *= 0.9 / max(abs(np.linalg.eigvals(a)))  # stable: the state stays of one scale
    b, c, d = rng.standard_normal((n, 1)), rng.standard_normal((1, n)), rng.standard_normal((1, 1))
    y = _signal(3000, seed=n)
    block = KernelBlock(_stored(LinearController(a, b, c, d, TS)))
    np.testing.assert_array_equal(_outputs(block, y), _linear_reference(a, b, c, d, y))
