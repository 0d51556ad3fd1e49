"""`campaign --scheduler`: the time limit holds for any peer, and every failure is one line.

Each fake peer listens on localhost: a closed port, an HTTP server, a server that accepts
and never answers, one that sends random bytes, one whose first 8 bytes claim a 3 EiB
message, one that sends a valid Dask handshake and then stays silent. Before the probe of
:mod:`vco_cosim.campaign.scheduler`, the HTTP server held the client past 100 s and the
huge length prefix ended in a MemoryError traceback.

The thread guard of :func:`_bounded` turns a hang into a failure after 120 s (a limit 24×
the promised 5 s): it is a guard against a stuck suite, not a speed measurement.
"""

from __future__ import annotations

import http.server
import os
import socket
import struct
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from vco_cosim.campaign.runner import SCHEDULER_TIMEOUT_S, connect
from vco_cosim.campaign.scheduler import (
    MAX_HANDSHAKE_BYTES,
    Deadline,
    probe_handshake,
    tcp_target,
)
from vco_cosim.cli import main
from vco_cosim.errors import VcoCosimError

HANG_GUARD_S = 120.0
TIMEOUT_S = 1.0  # short limit for the unit tests; the CLI test uses the default


def _handshake_bytes() -> bytes:
    """A scheduler's first message, framed as distributed's TCP comm frames it."""
    from distributed.protocol.core import dumps
    from distributed.protocol.utils import pack_frames

    payload = pack_frames(dumps({"compression": None, "python": (3, 11, 0), "pickle-protocol": 5}))
    return struct.pack("Q", len(payload)) + payload


@contextmanager
def _raw_server(on_accept: Callable[[socket.socket], None]) -> Iterator[str]:
    """A TCP server on localhost calling ``on_accept`` for each connection (one thread each)."""
    server = socket.create_server(("127.0.0.1", 0))
    stop = threading.Event()
    held: list[socket.socket] = []

    def serve() -> None:
        server.settimeout(0.1)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            held.append(conn)
            threading.Thread(target=on_accept, args=(conn,), daemon=True).start()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        stop.set()
        thread.join()
        server.close()
        for conn in held:
            conn.close()


def _silent(conn: socket.socket) -> None:
    """Accept and never answer (the connection stays open until the test ends)."""


def _random_bytes(conn: socket.socket) -> None:
    conn.sendall(os.urandom(4096))


def _garbage_message(conn: socket.socket) -> None:
    """A plausible length, then bytes that are no Dask message."""
    conn.sendall(struct.pack("Q", 64) + b"GET / HTTP/1.1\r\n" * 4)


def _huge_prefix(conn: socket.socket) -> None:
    conn.sendall(struct.pack("Q", 3 << 60) + b"\0" * 16)


def _handshake_then_silence(conn: socket.socket) -> None:
    conn.sendall(_handshake_bytes())


@pytest.fixture()
def closed_port() -> str:
    with socket.create_server(("127.0.0.1", 0)) as sock:
        port = sock.getsockname()[1]
    return f"tcp://127.0.0.1:{port}"


@pytest.fixture()
def http_server() -> Iterator[str]:
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


PEERS: dict[str, Callable[[socket.socket], None]] = {
    "silent": _silent,
    "random": _random_bytes,
    "garbage_message": _garbage_message,
    "huge_prefix": _huge_prefix,
    "handshake_then_silence": _handshake_then_silence,
}


@pytest.fixture(params=sorted(PEERS))
def fake_peer(request: pytest.FixtureRequest) -> Iterator[tuple[str, str]]:
    with _raw_server(PEERS[request.param]) as address:
        yield request.param, address


def _bounded(call: Callable[[], Any]) -> BaseException | Any:
    """``call()``'s result or exception; fails the test if it has not returned in the guard."""
    outcome: dict[str, Any] = {}

    def target() -> None:
        try:
            outcome["value"] = call()
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            outcome["value"] = exc

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(HANG_GUARD_S)
    assert not thread.is_alive(), f"still connecting after {HANG_GUARD_S} s"
    return outcome["value"]


#: peer -> what the one-line error must say
EXPECTED = {
    "closed": "connection refused",
    "http": "no Dask handshake within 1 s",
    "silent": "no Dask handshake within 1 s",
    "random": "not a Dask scheduler",
    "garbage_message": "not a Dask handshake",
    "huge_prefix": f"claims {3 << 60} bytes",
    "handshake_then_silence": "",
}


def _check(peer: str, address: str, error: BaseException | Any) -> None:
    assert isinstance(error, VcoCosimError), repr(error)
    message = str(error)
    assert "\n" not in message
    assert message.startswith(f"cannot use the Dask scheduler at {address}: ")
    assert EXPECTED[peer] in message


def test_closed_port(closed_port: str) -> None:
    _check("closed", closed_port, _bounded(lambda: connect(closed_port, TIMEOUT_S)))


def test_http_server(http_server: str) -> None:
    _check("http", http_server, _bounded(lambda: connect(http_server, TIMEOUT_S)))


def test_misbehaving_peers(fake_peer: tuple[str, str]) -> None:
    peer, address = fake_peer
    _check(peer, address, _bounded(lambda: connect(address, TIMEOUT_S)))


def test_probe_reads_a_scheduler_handshake() -> None:
    with _raw_server(_handshake_then_silence) as address:
        host, port = tcp_target(address)

        def fail(cause: str) -> VcoCosimError:
            return VcoCosimError(cause)

        message = probe_handshake(host, port, Deadline(5.0), fail)
        assert message["pickle-protocol"] == 5 and "compression" in message
    assert len(_handshake_bytes()) < MAX_HANDSHAKE_BYTES


def test_addresses_and_schemes() -> None:
    assert tcp_target("tcp://127.0.0.1:8786") == ("127.0.0.1", 8786)
    assert tcp_target("127.0.0.1") == ("127.0.0.1", 8786)  # distributed's default scheme/port
    assert tcp_target("tcp://[::1]:9000") == ("::1", 9000)
    assert tcp_target("tls://127.0.0.1:8786") is None  # guarded by the thread deadline only
    with pytest.raises(VcoCosimError, match="not a scheduler address"):
        tcp_target("tcp://127.0.0.1:port")


def test_cli_gives_one_line_for_an_http_server(
    http_server: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = Path(__file__).resolve().parents[2] / "examples" / "rco_lqr.toml"
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        f'base = "{base}"\n[grid]\n"simulation.seed" = [1]\n"simulation.duration" = [0.05]\n'
    )
    argv = ["campaign", str(sweep), "--out", str(tmp_path / "o"), "--scheduler", http_server]
    assert _bounded(lambda: main(argv)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert http_server in err[0] and f"within {SCHEDULER_TIMEOUT_S:g} s" in err[0]
    assert not (tmp_path / "o").exists()
