"""Build step that puts copies of the repository's data folders into the built package.

``modelica/`` and ``fmus/`` stay at the repository root (the layout the builder, the
catalogue and the tests rely on). A wheel, or ``pip install .``, must carry them: this
``build_py`` copies them to ``vco_cosim/_data/`` of the build, where
:mod:`vco_cosim.paths` finds them when the package is not run from a checkout. Editable
installs copy nothing (the package then reads the repository itself). Everything else is
in ``pyproject.toml``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
DATA_FOLDERS = ("modelica", "fmus")  # = vco_cosim.paths.DATA_FOLDERS
SKIP = shutil.ignore_patterns("__pycache__", "*.pyc", ".*")


class BuildPyWithData(build_py):
    """``build_py`` + ``modelica/`` and ``fmus/`` copied to ``<build>/vco_cosim/_data``."""

    def run(self) -> None:
        super().run()
        if not getattr(self, "editable_mode", False):
            self._copy_data()

    def _data_target(self) -> Path:
        return Path(self.build_lib) / "vco_cosim" / "_data"

    def _copy_data(self) -> None:
        target = self._data_target()
        shutil.rmtree(target, ignore_errors=True)  # no stale files from an earlier build
        for name in DATA_FOLDERS:
            source = ROOT / name
            if not source.is_dir():
                raise SystemExit(f"setup.py: {source} is missing; it must travel with the package")
            shutil.copytree(source, target / name, ignore=SKIP)

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        outputs = super().get_outputs(include_bytecode)
        if getattr(self, "editable_mode", False):
            return outputs
        target = self._data_target()
        files = [
            str(target / name / p.relative_to(ROOT / name))
            for name in DATA_FOLDERS
            for p in sorted((ROOT / name).rglob("*"))
            if p.is_file() and "__pycache__" not in p.parts and not p.name.startswith(".")
        ]
        return outputs + files


setup(cmdclass={"build_py": BuildPyWithData})
