"""A controller block that runs a stored law in its C kernel (``control/c/vco_ctl.c``).

`vco-cosim design` stores smc and adaptive-lqr laws as the kernel's parameter vector
(:mod:`vco_cosim.export.stored`), not as a Python block. :class:`KernelBlock` makes such a
file runnable: ``step`` calls ``vco_ctl_step`` (the same arithmetic the compiled loop and
the exported C code run), ``reset`` re-initialises the kernel, and ``kernel_params`` lets
the compiled master loop take the law directly. An adaptive-lqr kernel tunes itself
(NLSPSA (5.5)-(5.8) online, with its guard if the file enables it); the block has no
Python history, so a run of it writes no ``adaptation_history.csv``.

The block is picklable (an isolated run sends it to a worker): the kernel is loaded again
on the far side.
"""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np

from vco_cosim.export.stored import StoredKernel


class KernelBlock:
    """A stored smc / adaptive-lqr law as a controller block (``reset``, ``step``)."""

    def __init__(self, stored: StoredKernel) -> None:
        self.kind = stored.kind
        self.sample_time = stored.sample_time
        self.kernel_params = list(stored.kernel_params)
        self.meta = dict(stored.meta)
        self._kernel: Any = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_kernel"] = None  # ctypes memory does not pickle; rebuilt on first use
        return state

    def _loaded(self) -> Any:
        if self._kernel is None:
            from vco_cosim.cosim import fastpath  # the compiled loop's library holds the kernel

            lib = fastpath.load_library()
            if lib is None:
                raise RuntimeError("the controller kernel could not be built (no C compiler?)")
            lib.vco_ctl_step.restype = ctypes.c_double
            lib.vco_ctl_step.argtypes = [ctypes.c_void_p, ctypes.c_double]
            self._kernel = fastpath.KernelController(lib, np.array(self.kernel_params))
        return self._kernel

    def reset(self) -> None:
        """The law's initial state (a fresh ``vco_ctl_init`` of the stored parameters)."""
        self._kernel = None
        self._loaded()

    def step(self, y: float) -> float:
        """u_k for the measured acceleration y_k (the kernel's output, then its update)."""
        kernel = self._loaded()
        return float(kernel.lib.vco_ctl_step(kernel.address, float(y)))
