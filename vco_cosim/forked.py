"""One half of a job in a forked child while this process does the other (two cores).

Used where the output is the same either way (the CSV text of a record, independent PNGs):
a child that fails or is killed gives ``None`` and the caller does its half itself.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import tempfile
import threading
from collections.abc import Callable
from typing import IO, NoReturn, TypeVar

T = TypeVar("T")


def can_fork() -> bool:
    """``os.fork`` exists and no other thread runs (a fork would copy their locks)."""
    return hasattr(os, "fork") and threading.active_count() <= 1


def beside_a_child(child: Callable[[], bytes], here: Callable[[], T]) -> tuple[T, bytes | None]:
    """Run ``child()`` in a forked process and ``here()`` in this one at the same time:
    (``here``'s result, the child's bytes or None if it failed). The child's bytes come
    back through an unlinked temporary file. The child is killed if this process stops
    waiting for it (an exception, Ctrl-C); it runs no clean-up of this process (os._exit)
    and leaves SIGINT/SIGTERM to this process (their defaults in the child)."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    with tempfile.TemporaryFile() as spill:
        pid = os.fork()
        if pid == 0:
            _run_child(child, spill)
        reaped = False
        try:
            result = here()
            status = os.waitpid(pid, 0)[1]
            reaped = True
        finally:
            if not reaped:
                with contextlib.suppress(OSError):
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
        if os.waitstatus_to_exitcode(status) != 0:
            return result, None
        spill.seek(0)
        return result, spill.read()


def _run_child(job: Callable[[], bytes], spill: IO[bytes]) -> NoReturn:
    """The forked child: write ``job()``'s bytes, exit 0 (1 on any failure)."""
    status = 1
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        spill.write(job())
        spill.flush()
        status = 0
    except BaseException:  # noqa: BLE001, S110 - the parent does the child's part again
        pass
    finally:
        os._exit(status)
