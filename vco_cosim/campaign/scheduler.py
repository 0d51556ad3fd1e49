"""Connecting to a Dask scheduler within a time limit, whatever answers at the address.

``dask.distributed`` bounds the TCP connect by its timeout, but not the handshake that
follows: a peer that accepts and stays silent (an HTTP server waiting for a request, a
hung process) holds the client until the peer gives up, and a peer that sends garbage can
make it allocate whatever length its first 8 bytes claim. So :func:`connect_client`

1. probes a ``tcp://`` address itself, with a socket deadline: connect, read the 8-byte
   length of the scheduler's first message (its handshake, which a scheduler sends on
   accept, unasked), refuse a length above :data:`MAX_HANDSHAKE_BYTES`, read it and decode
   it with distributed's own frame and message decoders; then
2. creates the ``Client`` in a daemon thread and waits for it no longer than the time left,
   abandoning the thread (and closing its client if one appears later) past the deadline.

Every failure is a :class:`VcoCosimError` of one line naming the address and the cause.
"""

from __future__ import annotations

import socket
import struct
import threading
import time
from collections.abc import Callable
from typing import Any

from vco_cosim.errors import VcoCosimError

#: a scheduler's handshake is ~60 bytes (compression, python version, pickle protocol)
MAX_HANDSHAKE_BYTES = 64 * 1024
#: keys of the handshake dict every distributed version since 2022 sends
HANDSHAKE_KEYS = ("compression", "python", "pickle-protocol")
DEFAULT_PORT = 8786
_LENGTH = struct.Struct("Q")  # the TCP comm's frame-length prefix (native, like distributed)

#: makes the one-line error of a cause ("connection refused") naming the address
Fail = Callable[[str], VcoCosimError]


class Deadline:
    """Seconds left until a fixed point in (monotonic) time."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self.end = time.monotonic() + seconds

    def left(self) -> float:
        return max(self.end - time.monotonic(), 0.0)


def connect_client(address: str, timeout: float) -> Any:
    """A ``dask.distributed.Client`` on ``address`` within ``timeout`` s, else VcoCosimError."""
    deadline = Deadline(timeout)

    def fail(cause: str) -> VcoCosimError:
        return VcoCosimError(f"cannot use the Dask scheduler at {address}: {cause}")

    target = tcp_target(address)
    if target is not None:
        probe_handshake(*target, deadline, fail)
    return _client_in_thread(address, deadline, fail)


def tcp_target(address: str) -> tuple[str, int] | None:
    """(host, port) of a ``tcp://`` (or scheme-less) address; None for other schemes
    (tls, ws, ucx, inproc), which only the thread deadline of step 2 guards."""
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
        if scheme != "tcp":
            return None
        host, port = parse_host_port(location, default_port=DEFAULT_PORT)
    except ValueError as exc:
        raise VcoCosimError(f"--scheduler {address}: not a scheduler address ({exc})") from None
    return host, int(port)


def probe_handshake(host: str, port: int, deadline: Deadline, fail: Fail) -> dict[str, Any]:
    """The scheduler's handshake message, read with a deadline and a length bound."""
    try:
        sock = socket.create_connection((host, port), timeout=max(deadline.left(), 1e-3))
    except ConnectionRefusedError:
        raise fail("connection refused (no scheduler listens there)") from None
    except socket.gaierror as exc:
        raise fail(f"unknown host {host} ({exc.strerror})") from None
    except TimeoutError:
        raise fail(f"no answer to the connection within {deadline.seconds:g} s") from None
    except OSError as exc:
        raise fail(f"cannot connect ({exc.strerror or exc})") from None
    with sock:
        (length,) = _LENGTH.unpack(_read(sock, _LENGTH.size, deadline, fail))
        if not 0 < length <= MAX_HANDSHAKE_BYTES:
            raise fail(
                f"its first message claims {length} bytes, a Dask handshake has about 60 "
                "(not a Dask scheduler)"
            )
        message = _decode(_read(sock, length, deadline, fail))
    if not isinstance(message, dict) or not all(k in message for k in HANDSHAKE_KEYS):
        raise fail("its first message is not a Dask handshake (not a Dask scheduler)")
    return message


def _read(sock: socket.socket, n: int, deadline: Deadline, fail: Fail) -> bytes:
    """Exactly ``n`` bytes from ``sock`` before the deadline."""
    chunks, got = [], 0
    while got < n:
        left = deadline.left()
        if left <= 0:
            raise fail(_silent(deadline))
        sock.settimeout(left)
        try:
            chunk = sock.recv(min(n - got, 65536))
        except TimeoutError:
            raise fail(_silent(deadline)) from None
        except OSError as exc:
            raise fail(f"the connection failed ({exc.strerror or exc})") from None
        if not chunk:
            raise fail("the peer closed the connection without a Dask handshake")
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def _silent(deadline: Deadline) -> str:
    return (
        f"no Dask handshake within {deadline.seconds:g} s (the peer accepted the connection "
        "but is not a Dask scheduler, or one too busy to answer)"
    )


def _decode(payload: bytes) -> Any:
    """distributed's decoding of one TCP message; None when it is not one."""
    from distributed.protocol.core import loads
    from distributed.protocol.utils import unpack_frames

    try:
        frames, missing = unpack_frames(payload, partial=True)
        return None if missing else loads(frames)
    except Exception:  # noqa: BLE001 - any decoding failure means "not a handshake"
        return None


def _client_in_thread(address: str, deadline: Deadline, fail: Fail) -> Any:
    """``Client(address)`` made in a daemon thread that is abandoned at the deadline."""
    outcome: dict[str, Any] = {}
    lock = threading.Lock()

    def make() -> None:
        try:
            from dask.distributed import Client

            result = Client(address, timeout=f"{max(deadline.left(), 1e-3)}s")
            key = "client"
        except BaseException as exc:  # noqa: BLE001 - reported by the waiting thread
            result, key = exc, "error"
        with lock:
            late = outcome.get("abandoned", False)
            outcome[key] = result
        if late and key == "client":
            result.close()

    worker = threading.Thread(target=make, name="vco-cosim-dask-connect", daemon=True)
    worker.start()
    worker.join(deadline.left())
    with lock:
        if not ("client" in outcome or "error" in outcome):
            outcome["abandoned"] = True
            raise fail(f"the scheduler did not accept this client within {deadline.seconds:g} s")
    if "error" in outcome:
        exc = outcome["error"]
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise fail(f"{type(exc).__name__}{': ' + text if text else ''}")
    return outcome["client"]
