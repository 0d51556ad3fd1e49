"""Where the project's data lives: the Modelica library, the prebuilt FMUs, the caches.

From a checkout (an editable install, or tests run in the repository) the data are the
repository's own ``modelica/`` and ``fmus/``. An installed package (``pip install .``, a
wheel) carries copies in ``vco_cosim/_data/`` (made by ``setup.py`` when the wheel is
built) and uses those. ``VCO_COSIM_HOME`` names another folder holding both.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
PACKAGED_DATA = PACKAGE_DIR / "_data"  # copies of modelica/ and fmus/ in a built package
DATA_FOLDERS = ("modelica", "fmus")


def checkout_root() -> Path | None:
    """The repository this package is imported from, or None for an installed package."""
    root = PACKAGE_DIR.parent
    markers = (root / "pyproject.toml", root / "modelica" / "build.toml", root / "fmus")
    return root if all(m.exists() for m in markers) else None


def repo_root() -> Path:
    """The folder holding `modelica/` and `fmus/` (``VCO_COSIM_HOME`` overrides it).

    The checkout when there is one, else the package's own copies (``vco_cosim/_data``).
    """
    env = os.environ.get("VCO_COSIM_HOME")
    if env:
        return Path(env).resolve()
    return checkout_root() or PACKAGED_DATA


def is_installed_copy() -> bool:
    """True when the data are the installed package's copies (not to be written)."""
    return repo_root() == PACKAGED_DATA


def modelica_dir() -> Path:
    return repo_root() / "modelica"


def fmus_dir() -> Path:
    return repo_root() / "fmus"


# --- per-user caches ---------------------------------------------------------------------


def user_cache_dir(name: str) -> Path:
    """A per-user cache folder ``name``, created if needed, that this process can write.

    ``$XDG_CACHE_HOME/vco-cosim/<name>`` (default ``~/.cache/vco-cosim/<name>``); where
    that cannot be written (read-only or missing home), ``<tmp>/vco-cosim-<uid>/<name>``,
    a folder private to the user. OSError if neither can be had.
    """
    try:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        folder = Path(base) / "vco-cosim" / name
        folder.mkdir(parents=True, exist_ok=True)
        if os.access(folder, os.W_OK | os.X_OK):
            return folder
    except (OSError, RuntimeError):  # RuntimeError: no home folder at all
        pass
    folder = private_temp_dir() / name
    folder.mkdir(mode=0o700, exist_ok=True)
    return folder


def private_temp_dir() -> Path:
    """``<tmp>/vco-cosim-<uid>``: created with mode 0700; OSError if another user owns it."""
    uid = os.getuid()
    folder = Path(tempfile.gettempdir()) / f"vco-cosim-{uid}"
    folder.mkdir(mode=0o700, exist_ok=True)
    info = os.lstat(folder)
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != uid or info.st_mode & 0o077:
        raise OSError(f"{folder}: not a private folder of this user (owner, mode or a link)")
    return folder
