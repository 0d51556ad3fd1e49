"""Fixtures of the co-simulation tests: library FMUs, vendor-style FMUs, configs."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from vco_cosim.paths import fmus_dir

DATA = Path(__file__).resolve().parent / "data"


def _generator():
    spec = importlib.util.spec_from_file_location("make_vendor_fmu", DATA / "make_vendor_fmu.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


make_vendor_fmu = _generator().make_vendor_fmu


@pytest.fixture(scope="session")
def fmus() -> Path:
    """The library FMU folder (tests needing FMUs skip without a manifest)."""
    folder = fmus_dir()
    if not (folder / "manifest.json").is_file() or not (folder / "sdof.fmu").is_file():
        pytest.skip("library FMUs not built (vco-cosim build-fmus)")
    return folder


@pytest.fixture(scope="session")
def vendor_fmus(fmus: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Vendor-style variants of sdof.fmu, made fresh by the generator: CS and ME-only."""
    out = tmp_path_factory.mktemp("vendor")
    return {
        "cs": make_vendor_fmu(fmus / "sdof.fmu", out / "vendor_frame.fmu"),
        "me": make_vendor_fmu(fmus / "sdof.fmu", out / "vendor_frame_me.fmu", me_only=True),
        "nointerp": make_vendor_fmu(
            fmus / "sdof.fmu", out / "vendor_nointerp.fmu", interpolate=False
        ),
    }


@pytest.fixture(scope="session")
def vendor3_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Vendor-style FMI 3.0 FMUs with array ports and parameters: CS+ME and ME-only."""
    from vendor3_fmus import build_vendor3_fmu

    out = tmp_path_factory.mktemp("vendor3")
    try:
        return {
            "both": build_vendor3_fmu(out / "vendor3.fmu"),
            "me_only": build_vendor3_fmu(out / "vendor3_me.fmu", me_only=True),
        }
    except OSError:
        pytest.skip("no C compiler")
