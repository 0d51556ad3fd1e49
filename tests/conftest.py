"""Shared fixtures: paths to the repository's data."""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

# The CLI's one BLAS thread (vco_cosim.cli.one_blas_thread) for the tests that call the
# library directly, before anything imports numpy: the suite's matrices are small.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from vco_cosim.paths import fmus_dir, repo_root


@pytest.fixture(scope="session")
def repo() -> Path:
    return repo_root()


@pytest.fixture(scope="session")
def fmus() -> Path:
    return fmus_dir()


@pytest.fixture(autouse=True)
def _default_signal_state() -> Iterator[None]:
    """Every test starts with Ctrl-C and SIGTERM unblocked and at their default handlers.

    Signal tests send SIGINT to this process; a handler or mask left behind by an earlier
    test in the same xdist worker would turn them into a hang, so the state is reset here.
    """
    if threading.current_thread() is threading.main_thread():
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    yield
