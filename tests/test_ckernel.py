"""The kernel cache: names that carry machine and flags, rebuilt when not ours, race-free."""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from vco_cosim import ckernel

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc")

ANSWER = "double vco_test_answer(void) { return 42.0; }\n"


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / "cache"
    monkeypatch.setenv("VCO_COSIM_CACHE", str(folder))
    return folder


@pytest.fixture
def source(tmp_path: Path) -> Path:
    path = tmp_path / "answer.c"
    path.write_text(ANSWER)
    return path


def answer(lib: ctypes.CDLL) -> float:
    fn = lib.vco_test_answer
    fn.restype = ctypes.c_double
    return fn()


def libraries(cache: Path) -> list[Path]:
    return sorted(cache.glob("*.so"))


def test_name_carries_platform_machine_flags_and_source(cache, source, monkeypatch) -> None:
    name = ckernel.kernel_path(source, "answer", "-O2").name
    assert name.startswith(f"answer-{sys.platform}-{ckernel.platform.machine()}-O2-")
    assert ckernel.kernel_path(source, "answer", "-O3").name != name
    with monkeypatch.context() as m:
        m.setattr(ckernel.platform, "machine", lambda: "aarch64")
        assert f"-{sys.platform}-aarch64-O2-" in ckernel.kernel_path(source, "answer").name
    source.write_text(ANSWER.replace("42.0", "41.0"))
    assert ckernel.kernel_path(source, "answer", "-O2").name != name


def test_built_once_then_reused(cache, source) -> None:
    assert answer(ckernel.load_kernel(source, "answer")) == 42.0
    (built,) = libraries(cache)
    inode = built.stat().st_ino
    assert answer(ckernel.load_kernel(source, "answer")) == 42.0
    assert libraries(cache) == [built] and built.stat().st_ino == inode
    assert not [p for p in cache.iterdir() if p.name.startswith(".")]  # no leftovers


def test_library_of_another_machine_is_left_alone(cache, source, monkeypatch) -> None:
    with monkeypatch.context() as m:
        m.setattr(ckernel.platform, "machine", lambda: "aarch64")
        foreign = ckernel.kernel_path(source, "answer")
    foreign.parent.mkdir(parents=True)
    foreign.write_bytes(b"\x7fELF built for aarch64")
    lib = ckernel.load_kernel(source, "answer")
    assert answer(lib) == 42.0
    assert foreign.read_bytes() == b"\x7fELF built for aarch64"
    assert ckernel.kernel_path(source, "answer") in libraries(cache)


@pytest.mark.parametrize("damage", ["truncated", "other source", "not ours"])
def test_unusable_cached_library_is_rebuilt(cache, source, tmp_path, damage) -> None:
    target = ckernel.kernel_path(source, "answer")
    if damage == "truncated":
        target.parent.mkdir(parents=True)
        target.write_bytes(b"\x7fELF\x02\x01\x01")
    else:  # a valid library under this name, built from something else or by another user
        other = tmp_path / "other.c"
        other.write_text(ANSWER.replace("42.0", "7.0"))
        ident = ckernel.kernel_id(source, ("-O2", *ckernel.BASE_FLAGS))
        ckernel.compile_shared(other, target, "-O2", ident if damage == "not ours" else "stale")
        if damage == "not ours":
            if os.getuid() != 0:
                pytest.skip("changing a file's owner needs root")
            os.chown(target, 4242, -1)
    assert answer(ckernel.load_kernel(source, "answer")) == 42.0
    assert target.stat().st_uid == os.getuid()
    ident = ckernel.kernel_id(source, ("-O2", *ckernel.BASE_FLAGS))
    assert ident.encode() in target.read_bytes()  # the rebuilt library replaced it


def test_concurrent_cold_builds_agree(cache, source) -> None:
    script = textwrap.dedent(
        f"""
        import ctypes, sys
        from pathlib import Path
        from vco_cosim.ckernel import load_kernel
        fn = load_kernel(Path({str(source)!r}), "answer").vco_test_answer
        fn.restype = ctypes.c_double
        print(fn())
        """
    )
    env = {**os.environ, "VCO_COSIM_CACHE": str(cache)}
    procs = [
        subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, text=True)
        for _ in range(4)
    ]
    outputs = [p.communicate()[0].strip() for p in procs]
    assert [p.returncode for p in procs] == [0] * 4 and outputs == ["42.0"] * 4
    assert len(libraries(cache)) == 1
    assert not [p for p in cache.iterdir() if p.name.startswith(".")]


def test_unwritable_home_still_gets_a_cache(tmp_path, source, monkeypatch) -> None:
    monkeypatch.delenv("VCO_COSIM_CACHE", raising=False)
    blocker = tmp_path / "home-is-a-file"
    blocker.write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker / ".cache"))
    monkeypatch.setattr(ckernel.tempfile, "tempdir", str(tmp_path))
    assert answer(ckernel.load_kernel(source, "answer")) == 42.0
    assert libraries(tmp_path / f"vco-cosim-{os.getuid()}" / "kernels")


def _cpu_has(*flags: str) -> bool:
    try:
        info = Path("/proc/cpuinfo").read_text().split()
    except OSError:
        return False
    return all(f in info for f in flags)


MUL_ADD = "double vco_test_mul_add(double a, double b, double c) { return a * b + c; }\n"


@pytest.mark.skipif(not _cpu_has("fma", "avx2"), reason="needs a CPU with FMA to run the build")
def test_a_compiler_whose_target_has_fma_does_not_fuse(cache, tmp_path, monkeypatch) -> None:
    """A gcc whose default target has FMA (here -march=x86-64-v3, as distributions with an
    x86-64-v3 baseline build): a * b + c rounds the product, as on plain x86-64. With
    a = 1 + 2^-30, b = 1 - 2^-30, c = -1 the exact product 1 - 2^-60 rounds to 1 (a
    product, then a sum: 0), where one fused rounding gives -2^-60."""
    wrapper = tmp_path / "gcc-v3"
    wrapper.write_text(f'#!/bin/sh\nexec {shutil.which("gcc")} -march=x86-64-v3 "$@"\n')
    wrapper.chmod(0o755)
    probe = subprocess.run([str(wrapper), "-E", "-x", "c", os.devnull], capture_output=True)
    if probe.returncode != 0:
        pytest.skip("gcc without -march=x86-64-v3 (older than 11)")
    monkeypatch.setenv("CC", str(wrapper))
    source = tmp_path / "mul_add.c"
    source.write_text(MUL_ADD)
    fn = ckernel.load_kernel(source, "mul_add").vco_test_mul_add
    fn.restype, fn.argtypes = ctypes.c_double, [ctypes.c_double] * 3
    a, b = 1.0 + 2.0**-30, 1.0 - 2.0**-30
    assert a * b - 1.0 == 0.0  # Python: the product rounded first
    assert fn(a, b, -1.0) == 0.0
