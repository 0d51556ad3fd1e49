"""cosim/kernel_block.py: a stored smc / adaptive-lqr law stepped in its C kernel equals
the Python block it was designed as."""

from __future__ import annotations

import pickle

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
