"""FMUs of .ssp archives: a per-user cache, checked by content, safe for concurrent runs."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from test_ssp import build_ssp

from vco_cosim.cosim.ssp import load_ssp, ssp_cache_dir


@pytest.fixture
def ssp(fmus: Path, tmp_path: Path) -> Path:
    return build_ssp(tmp_path / "rig.ssp", fmus)


def test_default_cache_is_per_user_not_the_shared_temp_dir(tmp_path, monkeypatch) -> None:
    monkeypatch.delenv("VCO_COSIM_SSP_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert ssp_cache_dir() == tmp_path / "xdg" / "vco-cosim" / "ssp"


def test_damaged_cached_fmu_is_extracted_again(ssp, fmus, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("VCO_COSIM_SSP_CACHE", str(tmp_path / "cache"))
    extracted = Path(load_ssp(ssp)["structure"]["fmu"])
    extracted.write_bytes(extracted.read_bytes()[:100])  # truncated by a killed process
    assert Path(load_ssp(ssp)["structure"]["fmu"]) == extracted
    assert extracted.read_bytes() == (fmus / "sdof.fmu").read_bytes()


def test_processes_extracting_the_same_ssp_at_once(ssp, fmus, tmp_path) -> None:
    cache = tmp_path / "cache"
    script = textwrap.dedent(
        f"""
        from vco_cosim.cosim.ssp import load_ssp
        for _ in range(5):
            print(load_ssp({str(ssp)!r}, validate=False)["structure"]["fmu"])
        """
    )
    env = {**os.environ, "VCO_COSIM_SSP_CACHE": str(cache)}
    procs = [
        subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, text=True)
        for _ in range(3)
    ]
    outputs = [p.communicate()[0].split() for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0]
    paths = {Path(line) for out in outputs for line in out}
    assert len(paths) == 1 and len(outputs[0]) == 5
    assert paths.pop().read_bytes() == (fmus / "sdof.fmu").read_bytes()
    assert not [p for p in cache.rglob("*") if p.name.startswith(".")]  # no .part left
