"""FMU isolation: a command's FMU work runs in a forked worker; FMU faults become errors.

:func:`call_isolated` forks a worker that runs ``fn`` and sends back its result (or its
exception) through a pipe; the parent supervises it (libcosim's proxy-fmu does the same
per FMU, here it is per command or per run):

- the worker dies by a signal (an FMU's segfault, abort) or exits: :class:`FmuCrashError`
  naming the FMU, the FMI call and the simulated time from the breadcrumb
  (:mod:`vco_cosim.cosim.breadcrumb`), e.g. ``crash.fmu (structure) crashed (SIGSEGV) in
  fmi2DoStep at t = 0.0100 s``;
- an FMI call has not returned for ``fmu_timeout`` s: the worker is killed,
  :class:`FmuTimeoutError`;
- Ctrl-C (SIGINT) in the parent: the worker is killed, KeyboardInterrupt; SIGTERM: the
  worker is killed, then the parent ends by the same signal.

Warnings the worker would show are shown by the parent when the worker has finished.
Meanwhile the parent may do work of its own in a thread (``meanwhile``: e.g. the imports
it needs next), started once the worker is forked and joined before the result returns.
Every FMU extraction of the worker goes under one temporary folder (:func:`temp_root`)
that the parent creates and removes once the worker has ended, however it ended. The
worker runs in its own process group (killed as a whole, with any processes it started)
and dies with the parent (Linux). Without ``os.fork`` (Windows), with ``isolate=False``
or inside a worker already, ``fn`` runs in this process.
"""

from __future__ import annotations

import contextlib
import faulthandler
import os
import pickle
import select
import shutil
import signal
import struct
import sys
import tempfile
import threading
import time
import traceback
import warnings
from collections.abc import Callable, Iterator
from typing import Any, NoReturn, TypeVar

from vco_cosim.cosim.breadcrumb import Breadcrumb, Where, activate
from vco_cosim.errors import FmuCrashError, FmuTimeoutError, VcoCosimError

T = TypeVar("T")
#: environment variable naming the run's temporary folder (inherited by spawned helpers)
TEMP_ENV = "VCO_COSIM_RUN_TMP"
#: seconds a worker may take to exit after it has sent its result
EXIT_GRACE_S = 10.0
_in_worker = False


class _Terminated(BaseException):
    """SIGTERM arrived while a worker was supervised."""


def temp_root() -> str | None:
    """The folder for this run's FMU extractions (in an isolated worker), else None."""
    root = os.environ.get(TEMP_ENV)
    return root if root and os.path.isdir(root) else None


def isolation_options(cfg: Any) -> dict[str, Any]:
    """``fmu_timeout`` and ``isolate`` of a RigConfig's [simulation], for call_isolated."""
    return {
        "fmu_timeout": getattr(cfg, "fmu_timeout", None),
        "isolate": getattr(cfg, "isolate", True),
    }


def call_isolated(
    fn: Callable[..., T],
    *args: Any,
    fmu_timeout: float | None = None,
    isolate: bool = True,
    meanwhile: Callable[[], object] | None = None,
    **kwargs: Any,
) -> T:
    """``fn(*args, **kwargs)`` run in a supervised worker process (see the module doc).

    The result must be picklable (large numpy arrays travel out of band, without copies);
    an exception of the worker is raised here (VcoCosimError as it is, others with the
    worker's traceback as a note). ``fmu_timeout``: seconds an FMI call may take.
    ``meanwhile()`` runs in a thread of this process while the worker works (after the
    fork, so the worker never inherits the thread), and is joined before this returns or
    raises; what it raises is dropped (the caller meets it again when it does that work
    itself). Without a worker it is not called: there is nothing to overlap.
    """
    if not isolate or _in_worker or not hasattr(os, "fork"):
        return fn(*args, **kwargs)
    with _sigterm_raises():
        root = tempfile.mkdtemp(prefix="vco-cosim-run-")
        try:
            return _Worker(root, fmu_timeout).run(fn, args, kwargs, meanwhile)
        finally:
            with _signals_deferred():  # a second Ctrl-C does not stop the clean-up
                shutil.rmtree(root, ignore_errors=True)


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM wait (blocked, not lost) until the block ends."""
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While supervising, SIGTERM unwinds (killing the worker); then it ends this process."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.getsignal(signal.SIGTERM)
    if old is signal.SIG_IGN or old is None:
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise _Terminated

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    except _Terminated:
        signal.signal(signal.SIGTERM, old)
        signal.raise_signal(signal.SIGTERM)
        raise KeyboardInterrupt from None  # the previous handler returned
    finally:
        signal.signal(signal.SIGTERM, old)


class _Worker:
    """One forked worker: start, supervise, collect."""

    def __init__(self, root: str, fmu_timeout: float | None) -> None:
        self.root = root
        self.timeout = fmu_timeout
        self.crumb = Breadcrumb()
        self.pid = 0
        self.reaped = False

    def run(
        self,
        fn: Callable[..., T],
        args: tuple,
        kwargs: dict,
        meanwhile: Callable[[], object] | None = None,
    ) -> T:
        r, w = os.pipe()
        open_fds = {r, w}  # an interrupt may come anywhere: never close one twice
        helper = None
        try:
            self._start(r, w, fn, args, kwargs)
            open_fds.discard(w)
            os.close(w)
            helper = _in_thread(meanwhile)
            payload = self._collect(r)
        finally:
            with _signals_deferred():
                for fd in open_fds:
                    os.close(fd)
                if self.pid and not self.reaped:
                    self._kill_and_reap()
            if helper is not None:  # the worker is gone first; then the thread's own work
                helper.join()
        return _unpack(payload)

    def _start(self, r: int, w: int, fn: Callable, args: tuple, kwargs: dict) -> None:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        parent = os.getpid()
        # no Ctrl-C between the fork and knowing the worker's pid (it would run on alone)
        with _signals_deferred():
            pid = _fork()
            if pid == 0:
                _worker_main(self, parent, r, w, fn, args, kwargs)
            self.pid = pid
        with contextlib.suppress(OSError):  # also done by the child: no race on kill
            os.setpgid(pid, pid)

    def _collect(self, r: int) -> Any:
        """The worker's payload; FmuCrashError / FmuTimeoutError when there is none."""
        watch = _Watchdog(self.crumb, self.timeout)
        with _PidFd(self.pid) as pidfd:
            while True:
                readable, _, _ = select.select([r, *pidfd.fds], [], [], watch.tick)
                if r in readable:
                    break
                if self._exited():
                    if not select.select([r], [], [], 0)[0]:  # nothing sent: no read that
                        self._raise_death(self._reap())  # a stray pipe holder could block
                    break
                watch.check()
            try:
                payload = _receive(r)
            except (EOFError, pickle.UnpicklingError, struct.error):
                payload = None
            if payload is None:
                self._raise_death(self._reap())
            self._wait_exit(pidfd)
        return payload

    def _exited(self) -> bool:
        flags = os.WEXITED | os.WNOHANG | os.WNOWAIT  # look, leave the zombie
        return os.waitid(os.P_PID, self.pid, flags) is not None

    def _reap(self) -> int:
        """Kill what is left of the worker's group, then collect its exit status."""
        with contextlib.suppress(OSError):
            self._exited() or os.kill(self.pid, signal.SIGKILL)
            os.killpg(self.pid, signal.SIGKILL)  # the zombie still holds the group id
        _, status = os.waitpid(self.pid, 0)
        self.reaped = True
        return status

    def _wait_exit(self, pidfd: _PidFd) -> None:
        """Reap the worker once it has sent its result (killed if it does not exit)."""
        deadline = time.monotonic() + EXIT_GRACE_S
        while not self._exited() and time.monotonic() < deadline:
            select.select(pidfd.fds, [], [], 0.01 if not pidfd.fds else EXIT_GRACE_S)
        if self._exited():
            os.waitpid(self.pid, 0)
            self.reaped = True
        else:
            self._reap()

    def _kill_and_reap(self) -> None:
        with contextlib.suppress(OSError):
            self._reap()

    def _raise_death(self, status: int) -> NoReturn:
        if os.WIFSIGNALED(status):
            sig = os.WTERMSIG(status)
            name = signal.Signals(sig).name if sig in signal.valid_signals() else f"signal {sig}"
            raise FmuCrashError(_crash_text(self.crumb.where(), f"crashed ({name})"))
        code = os.WEXITSTATUS(status) if os.WIFEXITED(status) else status
        where = self.crumb.where()
        text = f"ended the process (exit status {code})"
        raise FmuCrashError(_crash_text(where, text, f"exited (status {code})"))


def _in_thread(work: Callable[[], object] | None) -> threading.Thread | None:
    """``work()`` started in a daemon thread, its exceptions dropped (None: no thread)."""
    if work is None:
        return None

    def quietly() -> None:
        with contextlib.suppress(Exception):
            work()

    thread = threading.Thread(target=quietly, name="vco-cosim-meanwhile", daemon=True)
    thread.start()
    return thread


class _PidFd:
    """A pidfd of the worker where the kernel has them (readable once it exits)."""

    def __init__(self, pid: int) -> None:
        try:
            self.fds = [os.pidfd_open(pid)]
        except (AttributeError, OSError):
            self.fds = []

    def __enter__(self) -> _PidFd:
        return self

    def __exit__(self, *exc: object) -> None:
        for fd in self.fds:
            os.close(fd)


class _Watchdog:
    """Kills nothing itself: raises FmuTimeoutError when one call outlasts the timeout."""

    def __init__(self, crumb: Breadcrumb, timeout: float | None) -> None:
        self.crumb, self.timeout = crumb, timeout
        self.tick = 0.2 if timeout is None else min(0.2, timeout / 10.0)
        self.seen = crumb.progress()
        self.since = time.monotonic()

    def check(self) -> None:
        if self.timeout is None:
            return
        now, seen = time.monotonic(), self.crumb.progress()
        if seen != self.seen:
            self.seen, self.since = seen, now
            return
        where = self.crumb.where()
        if where is not None and where.in_call and now - self.since >= self.timeout:
            when = where.time_text()
            raise FmuTimeoutError(
                f"{where.label} did not return from {where.call} within {self.timeout:g} s"
                + (f" ({when})" if when else "")
            )


def _crash_text(where: Where | None, what: str, worker_what: str = "") -> str:
    """'<label> <what> in <call> at t = ...', or what is known when no call was running."""
    worker = f"the FMU worker process {worker_what or what}"
    if where is None:
        return f"{worker} before any FMU call"
    when = where.time_text()
    at = f" at {when}" if when else ""
    if where.in_call:
        return f"{where.label} {what} in {where.call}{at}"
    return f"{worker} after {where.label} returned from {where.call}{at}"


# --- the worker side ----------------------------------------------------------------------


def _fork() -> int:
    with warnings.catch_warnings():  # Python >= 3.12 warns on fork with threads
        warnings.simplefilter("ignore", DeprecationWarning)
        return os.fork()


def _worker_main(
    worker: _Worker,
    parent: int,
    r: int,
    w: int,
    fn: Callable,
    args: tuple,
    kwargs: dict,
) -> NoReturn:
    """Run ``fn`` in the forked child and send the outcome; never returns."""
    global _in_worker
    status = 1
    try:
        os.close(r)
        _detach(parent)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
        _in_worker = True
        activate(worker.crumb)
        os.environ[TEMP_ENV] = worker.root
        shown = _collect_warnings()
        _send(w, (*_outcome(fn, args, kwargs), shown))
        status = 0
    except BaseException:  # noqa: BLE001 - nothing may escape a forked child
        status = 1
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(status)


def _detach(parent: int) -> None:
    """Own process group, no SIGINT (the parent decides), no fault dump, die with the
    parent (Linux)."""
    with contextlib.suppress(OSError):
        os.setpgid(0, 0)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    faulthandler.disable()  # the parent reports a crash, in one line
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(Exception):
            ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _collect_warnings() -> list[tuple]:
    """Warnings the worker would show, kept to be shown by the parent (in its order)."""
    shown: list[tuple] = []

    def keep(message: Any, category: type, filename: str, lineno: int, *_: Any) -> None:
        module = sys.modules.get(category.__module__)
        if getattr(module, category.__qualname__, None) is not category:
            category = UserWarning  # not importable, so not picklable
        shown.append((str(message), category, filename, lineno))

    warnings.showwarning = keep
    return shown


def _outcome(fn: Callable, args: tuple, kwargs: dict) -> tuple:
    try:
        return ("ok", fn(*args, **kwargs))
    except BaseException as exc:  # noqa: BLE001 - sent to the parent
        return ("error", _portable(exc), traceback.format_exc())


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling, else a RuntimeError with its text."""
    try:
        copy = pickle.loads(pickle.dumps(exc))
        if type(copy) is type(exc):
            return exc
    except Exception:  # noqa: BLE001
        pass
    return RuntimeError(f"{type(exc).__name__}: {exc}")


def _unpack(payload: tuple) -> Any:
    for text, category, filename, lineno in payload[-1]:
        warnings.warn_explicit(text, category, filename, lineno)
    if payload[0] == "ok":
        return payload[1]
    _, exc, tb, _ = payload
    if not isinstance(exc, VcoCosimError):
        exc.add_note(f"raised in the isolated FMU worker:\n{tb}")
    raise exc


# --- transfer: pickle protocol 5, big buffers out of band ---------------------------------


def _send(fd: int, payload: tuple) -> None:
    buffers: list[pickle.PickleBuffer] = []
    try:
        meta = pickle.dumps(payload, protocol=5, buffer_callback=buffers.append)
    except Exception as exc:  # noqa: BLE001 - an unpicklable result is an error of fn
        buffers = []
        err = RuntimeError(f"the result cannot be sent back from the FMU worker ({exc})")
        meta = pickle.dumps(("error", err, traceback.format_exc(), payload[-1]), protocol=5)
    views = [b.raw() for b in buffers]
    head = struct.pack(f"<QQ{len(views)}Q", len(meta), len(views), *(v.nbytes for v in views))
    for part in (head, meta, *views):
        _write_all(fd, memoryview(part).cast("B"))


def _write_all(fd: int, data: memoryview) -> None:
    while data:
        data = data[os.write(fd, data) :]


def _receive(fd: int) -> Any:
    """The payload, or None when the pipe closes before any byte (the worker died)."""
    with open(fd, "rb", buffering=0, closefd=False) as f:
        first = f.read(16)
        if not first:
            return None
        n_meta, n_buf = struct.unpack("<QQ", first + _read_exact(f, 16 - len(first)))
        sizes = struct.unpack(f"<{n_buf}Q", _read_exact(f, 8 * n_buf))
        meta = _read_exact(f, n_meta)
        buffers = [_read_exact(f, n) for n in sizes]
    return pickle.loads(meta, buffers=buffers)


def _read_exact(f: Any, n: int) -> bytearray:
    out = bytearray(n)
    view, pos = memoryview(out), 0
    while pos < n:
        got = f.readinto(view[pos:])
        if not got:
            raise EOFError("the FMU worker's result ended early")
        pos += got
    return out
