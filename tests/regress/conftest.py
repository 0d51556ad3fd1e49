"""Fixtures of the regression tests: the shipped suite, copied to a temporary folder."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from vco_cosim.paths import fmus_dir, repo_root


@pytest.fixture(scope="session")
def library() -> Path:
    folder = fmus_dir()
    if not (folder / "manifest.json").is_file():
        pytest.skip("library FMUs not built (vco-cosim build-fmus)")
    return folder


@pytest.fixture
def suite_copy(tmp_path: Path, library: Path) -> Path:
    """regress/ copied to tmp_path (paths into the repository's tests/ made absolute)."""
    dst = tmp_path / "regress"
    shutil.copytree(repo_root() / "regress", dst, ignore=shutil.ignore_patterns("report*"))
    suite = dst / "suite.toml"
    text = suite.read_text()
    assert '"../tests/' in text
    suite.write_text(text.replace('"../tests/', f'"{repo_root() / "tests"}/'))
    return suite
