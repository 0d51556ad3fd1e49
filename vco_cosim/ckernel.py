"""Small C kernels (the compiled master loop, the linear-rig loss loop), built on first use.

Each kernel is one C file shipped with the package, compiled with gcc into a per-user cache
folder under a name that carries the source hash, so an edited source is rebuilt and
concurrent processes never load half a library (the build is renamed into place).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path


def cache_dir() -> Path:
    """Per-user folder for compiled kernels (``VCO_COSIM_CACHE`` overrides it)."""
    env = os.environ.get("VCO_COSIM_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "vco-cosim"


def compile_shared(source: Path, target: Path, optimisation: str = "-O2") -> None:
    """gcc ``source`` into the shared library ``target`` (atomically); OSError on failure."""
    gcc = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if gcc is None:
        raise OSError("no C compiler (gcc) found")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=target.parent)
    os.close(fd)
    try:
        cmd = [gcc, optimisation, "-shared", "-fPIC", "-o", tmp, str(source), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise OSError(f"gcc failed: {proc.stderr.strip()[:500]}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def load_kernel(source: Path, stem: str, optimisation: str = "-O2") -> ctypes.CDLL:
    """The compiled ``source`` (building it if this source version has not been built)."""
    digest = hashlib.sha256(source.read_bytes()).hexdigest()[:16]
    target = cache_dir() / f"{stem}-{digest}.so"
    if not target.is_file():
        compile_shared(source, target, optimisation)
    return ctypes.CDLL(str(target))
