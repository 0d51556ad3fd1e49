"""Helpers of the regression tests."""

from __future__ import annotations

from pathlib import Path


def edit(suite: Path, old: str, new: str) -> None:
    """Replace one exact line fragment of the suite (the test fails if it is not there)."""
    text = suite.read_text()
    assert text.count(old) == 1, f"{old!r} not found exactly once in {suite}"
    suite.write_text(text.replace(old, new))
