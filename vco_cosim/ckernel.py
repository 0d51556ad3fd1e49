"""Small C kernels (the compiled master loop, the linear-rig loss loop), built on first use.

Each kernel is one C file shipped with the package, compiled with gcc into a per-user cache
folder (:func:`cache_dir`). The file name carries the platform and machine, the
optimisation flag and a hash of the source and the full compiler flags, e.g.
``fastloop-linux-x86_64-O2-<hash>.so``: an edited source, other flags, or a home folder
shared by machines of another kind (NFS) never load a library built for something else.
The library also carries its hash as the symbol ``vco_kernel_id``; a cached file that does
not load or carries another hash (truncated, foreign, stale) is rebuilt. Builds go to a
temporary name and are renamed into place, so concurrent processes never load half a
library and the last rename wins with an identical file.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from vco_cosim.paths import user_cache_dir

#: no contraction into fused multiply-adds, whatever the compiler's default target: where
#: that has FMA (x86-64-v3 defaults, aarch64) GCC fuses by default, and the kernels' copies
#: (lanes, unrolled laws) would no longer add the same products alike; on plain x86-64
#: (no FMA) the same machine code
BASE_FLAGS = ("-shared", "-fPIC", "-ffp-contract=off")
ID_SYMBOL = "vco_kernel_id"


def cache_dir() -> Path:
    """Per-user folder for compiled kernels (``VCO_COSIM_CACHE`` overrides it)."""
    env = os.environ.get("VCO_COSIM_CACHE")
    if env:
        return Path(env)
    return user_cache_dir("kernels")


def platform_tag() -> str:
    """``linux-x86_64``, ``linux-aarch64``, ...: what a shared library is built for."""
    return f"{sys.platform}-{platform.machine() or 'unknown'}"


def kernel_id(source: Path, flags: tuple[str, ...]) -> str:
    """Hash of the source, the compiler flags and the platform tag."""
    h = hashlib.sha256(source.read_bytes())
    h.update("\0".join((platform_tag(), *flags)).encode())
    return h.hexdigest()[:16]


def kernel_path(source: Path, stem: str, optimisation: str = "-O2") -> Path:
    """Where the kernel ``stem`` built from ``source`` with ``optimisation`` is cached."""
    ident = kernel_id(source, (optimisation, *BASE_FLAGS))
    opt = optimisation.lstrip("-") or "O0"
    return cache_dir() / f"{stem}-{platform_tag()}-{opt}-{ident}.so"


def compile_shared(
    source: Path, target: Path, optimisation: str = "-O2", ident: str | None = None
) -> None:
    """gcc ``source`` into the shared library ``target`` (atomically); OSError on failure.

    With ``ident``, the library also defines ``const char vco_kernel_id[] = ident``.
    """
    gcc = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if gcc is None:
        raise OSError("no C compiler (gcc) found")
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{target.stem}.", dir=target.parent) as work:
        built = Path(work) / target.name
        inputs = [str(source)]
        if ident is not None:
            id_source = Path(work) / "kernel_id.c"
            id_source.write_text(f'const char {ID_SYMBOL}[] = "{ident}";\n')
            inputs.append(str(id_source))
        cmd = [gcc, optimisation, *BASE_FLAGS, "-o", str(built), *inputs, "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise OSError(f"gcc failed: {proc.stderr.strip()[:500]}")
        os.replace(built, target)


def _load_checked(target: Path, ident: str) -> ctypes.CDLL | None:
    """The cached library if it is this user's, loads and carries ``ident``; else None."""
    try:
        if target.stat().st_uid != os.getuid():
            return None
        lib = ctypes.CDLL(str(target))
        found = (ctypes.c_char * (len(ident) + 1)).in_dll(lib, ID_SYMBOL).value
    except (OSError, ValueError):
        return None
    return lib if found == ident.encode() else None


def load_kernel(source: Path, stem: str, optimisation: str = "-O2") -> ctypes.CDLL:
    """The compiled ``source`` (building it if this source, these flags and this machine
    have no valid library in the cache yet); OSError if it cannot be had."""
    ident = kernel_id(source, (optimisation, *BASE_FLAGS))
    target = kernel_path(source, stem, optimisation)
    lib = _load_checked(target, ident)
    if lib is not None:
        return lib
    staged = target.with_name(f".{target.stem}.{os.getpid()}.{threading.get_ident()}.so")
    compile_shared(source, staged, optimisation, ident)
    try:
        lib = _load_checked(staged, ident)  # load the fresh build under its own name:
        if lib is None:  # dlopen of the same path would return a stale handle
            raise OSError(f"{staged}: the library just built does not load")
        os.replace(staged, target)
    finally:
        staged.unlink(missing_ok=True)
    return lib


def kernel_function(
    source: Path, stem: str, name: str, argtypes: list, optimisation: str = "-O2"
) -> ctypes._CFuncPtr | None:
    """The C function ``name`` (int result, ``argtypes``) of the kernel ``source``, or None
    when it cannot be built or loaded (the caller then takes its non-compiled path)."""
    try:
        lib = load_kernel(source, stem, optimisation)
    except OSError:
        return None
    fn = getattr(lib, name)
    fn.restype = ctypes.c_int
    fn.argtypes = argtypes
    return fn
