"""vco_cosim.forked: half a job in a forked child, the other half here."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from vco_cosim import forked


@pytest.fixture(autouse=True)
def _single_threaded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(threading, "active_count", lambda: 1)  # threads of other tests


def test_both_halves_run_at_once_and_the_child_s_bytes_come_back() -> None:
    here = os.getpid()
    result, child = forked.beside_a_child(lambda: str(os.getpid()).encode(), lambda: "here")
    assert result == "here"
    assert child is not None and int(child) != here


def test_a_child_that_fails_gives_none() -> None:
    def fails() -> bytes:
        raise MemoryError("the child could not")

    assert forked.beside_a_child(fails, lambda: 3) == (3, None)


def test_the_child_is_killed_when_this_side_raises(tmp_path: Path) -> None:
    mark = tmp_path / "child-finished"

    def slow_child() -> bytes:
        import time

        time.sleep(5)
        mark.write_text("done")
        return b""

    def fails_here() -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        forked.beside_a_child(slow_child, fails_here)
    assert not mark.exists()  # reaped (killed), not left running


def test_no_fork_with_other_threads(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(threading, "active_count", lambda: 2)
    assert not forked.can_fork()
