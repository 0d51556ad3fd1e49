"""vco_cosim.paths: the checkout's data or the installed copy, and the per-user caches."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

from vco_cosim import paths

REPO = Path(__file__).resolve().parents[1]


def installed_layout(root: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Make paths believe it lives in ``root/site-packages/vco_cosim`` (no checkout)."""
    package = root / "site-packages" / "vco_cosim"
    (package / "_data" / "fmus").mkdir(parents=True)
    monkeypatch.setattr(paths, "PACKAGE_DIR", package)
    monkeypatch.setattr(paths, "PACKAGED_DATA", package / "_data")
    monkeypatch.delenv("VCO_COSIM_HOME", raising=False)
    return package / "_data"


def test_a_checkout_uses_the_repository_folders(monkeypatch) -> None:
    monkeypatch.delenv("VCO_COSIM_HOME", raising=False)
    assert paths.checkout_root() == REPO
    assert paths.fmus_dir() == REPO / "fmus" and paths.modelica_dir() == REPO / "modelica"
    assert not paths.is_installed_copy()


def test_an_installed_package_uses_its_own_copies(tmp_path, monkeypatch) -> None:
    data = installed_layout(tmp_path, monkeypatch)
    assert paths.checkout_root() is None
    assert paths.repo_root() == data and paths.fmus_dir() == data / "fmus"
    assert paths.is_installed_copy()


def test_vco_cosim_home_overrides_both(tmp_path, monkeypatch) -> None:
    installed_layout(tmp_path / "inst", monkeypatch)
    monkeypatch.setenv("VCO_COSIM_HOME", str(tmp_path / "home"))
    assert paths.fmus_dir() == (tmp_path / "home" / "fmus").resolve()
    assert not paths.is_installed_copy()


def test_user_cache_dir_is_under_xdg_cache_home(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    folder = paths.user_cache_dir("kernels")
    assert folder == tmp_path / "xdg" / "vco-cosim" / "kernels" and folder.is_dir()


def test_unwritable_cache_home_falls_back_to_a_private_temp_folder(tmp_path, monkeypatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker / "cache"))  # mkdir fails, even as root
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    folder = paths.user_cache_dir("ssp")
    assert folder == tmp_path / "tmp" / f"vco-cosim-{os.getuid()}" / "ssp" and folder.is_dir()
    assert (folder.parent.stat().st_mode & 0o777) == 0o700


@pytest.mark.parametrize("squat", ["open folder", "symlink"])
def test_private_temp_folder_made_by_someone_else_is_refused(tmp_path, monkeypatch, squat) -> None:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    target = tmp_path / f"vco-cosim-{os.getuid()}"
    if squat == "symlink":
        (tmp_path / "elsewhere").mkdir()
        target.symlink_to(tmp_path / "elsewhere")
    else:
        target.mkdir()
        target.chmod(0o777)
    with pytest.raises(OSError, match="not a private folder"):
        paths.private_temp_dir()


def _no_home(cls: type) -> Path:
    raise RuntimeError("Could not determine home directory.")


def test_no_home_at_all_still_gets_a_cache(tmp_path, monkeypatch) -> None:
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setattr(paths.Path, "home", classmethod(_no_home))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    assert paths.user_cache_dir("kernels") == tmp_path / f"vco-cosim-{os.getuid()}" / "kernels"
