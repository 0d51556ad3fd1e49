"""Installs other than editable: a wheel and ``pip install .``, each in a fresh venv.

Each venv sees this environment's third-party packages through a ``.pth`` line (no
network; a path line does not run this environment's own ``.pth`` files, so the editable
finder of the checkout is not picked up). Commands run from a folder outside the
checkout, and the FMUs, Modelica sources and C kernels must come from the installed copy.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import venv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PROJECT = ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md")
PROJECT += ("vco_cosim", "modelica", "fmus")
JUNK = shutil.ignore_patterns("__pycache__", "*.pyc", "*.so", "build", "*.egg-info", "_data")

pytestmark = pytest.mark.slow


def project_copy(dst: Path) -> Path:
    """The files a build needs, copied (a build writes build/ and egg-info beside them)."""
    dst.mkdir()
    for name in PROJECT:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dst / name, ignore=JUNK)
        else:
            shutil.copy2(src, dst / name)
    return dst


def pip(*args: str, python: Path) -> None:
    """This environment's pip, acting on the interpreter ``python``."""
    cmd = [sys.executable, "-m", "pip", "--python", str(python), *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]


def fresh_venv(path: Path) -> Path:
    """A venv without pip that imports this environment's third-party packages."""
    venv.EnvBuilder(with_pip=False).create(path)
    python = path / "bin" / "python"
    purelib = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    outer = [p for p in site.getsitepackages() if Path(p).is_dir()]
    (Path(purelib) / "_outer_site.pth").write_text("\n".join(outer) + "\n")
    return python


class Installed:
    """Runs the installed ``vco-cosim`` from ``cwd`` with a private kernel cache."""

    def __init__(self, env: Path, cwd: Path) -> None:
        self.env, self.cwd = env, cwd
        self.cache = cwd / "kernel-cache"
        self.vars = {
            k: v for k, v in os.environ.items() if k not in ("VCO_COSIM_HOME", "PYTHONPATH")
        }
        self.vars["VCO_COSIM_CACHE"] = str(self.cache)
        self.vars["XDG_CACHE_HOME"] = str(cwd / "xdg-cache")

    def run(self, *args: str) -> subprocess.CompletedProcess:
        exe = self.env / "bin" / "vco-cosim"
        return subprocess.run(
            [str(exe), *args],
            cwd=self.cwd,
            env=self.vars,
            capture_output=True,
            text=True,
            check=False,
        )

    def ok(self, *args: str) -> str:
        proc = self.run(*args)
        assert proc.returncode == 0, f"vco-cosim {' '.join(args)}: {proc.stderr[-3000:]}"
        return proc.stdout


def check_installed(env: Path, tmp: Path) -> None:
    """The installed package works from elsewhere and reads only its own data."""
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    cli = Installed(env, elsewhere)
    site_dir = Path(
        subprocess.run(
            [str(env / "bin" / "python"), "-c", "import vco_cosim; print(vco_cosim.__file__)"],
            cwd=elsewhere,
            env=cli.vars,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    ).parent
    assert site_dir.is_relative_to(env) and site_dir.name == "vco_cosim"
    data = site_dir / "_data"
    assert (data / "modelica" / "build.toml").is_file()
    assert (data / "fmus" / "manifest.json").is_file()

    presets = json.loads(cli.ok("presets", "--json"))
    assert "rco" in {p["name"] for p in presets}
    fmus = json.loads(cli.ok("fmus", "--json"))
    assert fmus and all(Path(f["path"]).is_relative_to(data / "fmus") for f in fmus)
    assert "ModelExchange" in cli.ok("inspect", str(data / "fmus" / "sdof.fmu"))

    cli.ok("demo", "--duration", "0.2", "--out", str(elsewhere / "demo"))
    assert (elsewhere / "demo" / "frf.png").stat().st_size > 1000
    assert list(cli.cache.glob("fastloop-*.so")), "the compiled loop's C source did not ship"

    before = sorted(p.name for p in (data / "fmus").iterdir())
    refused = cli.run("build-fmus", "--only", "sdof")
    assert refused.returncode == 2 and "--out" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in (data / "fmus").iterdir()) == before
    cli.ok("build-fmus", "--only", "sdof", "--out", str(elsewhere / "built"))
    assert (elsewhere / "built" / "sdof.fmu").is_file()
    assert "up to date" in cli.ok("build-fmus", "--check")
    assert not (elsewhere / "fmus").exists() and not (elsewhere / "modelica").exists()


def test_wheel_installs_a_working_package(tmp_path: Path) -> None:
    src = project_copy(tmp_path / "src")
    wheels = tmp_path / "wheels"
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation"]
    proc = subprocess.run(
        [*cmd, "--wheel-dir", str(wheels), str(src)], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    (wheel,) = wheels.glob("vco_cosim-*.whl")
    env = tmp_path / "env"
    pip("install", "--no-deps", str(wheel), python=fresh_venv(env))
    check_installed(env, tmp_path)


def test_pip_install_dot_installs_a_working_package(tmp_path: Path) -> None:
    src = project_copy(tmp_path / "src")
    env = tmp_path / "env"
    pip("install", "--no-deps", "--no-build-isolation", str(src), python=fresh_venv(env))
    assert not list((env / "lib").glob("**/__editable__*"))  # a real copy, not a link to src
    shutil.rmtree(src)  # nothing may still point into the source folder
    check_installed(env, tmp_path)
