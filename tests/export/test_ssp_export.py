"""`vco-cosim export CONFIG --ssp`: the archive's layout, its run in vco-cosim and libcosim."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from export_helpers import LQR, write_rig
from fmpy.validation import validate_fmu
from lxml import etree

from vco_cosim.cli import main
from vco_cosim.cosim.config import load_config
from vco_cosim.cosim.runner import run_config

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
}
COMPONENTS = ("actuator", "controller", "disturbance", "structure")


def _export(config: Path, out: Path) -> Path:
    assert main(["export", str(config), "--ssp", str(out)]) == 0
    return out


def _ssd(archive: Path) -> bytes:
    with zipfile.ZipFile(archive) as zf:
        return zf.read("SystemStructure.ssd")


def test_the_archive_has_the_layout_libcosim_reads(rig_toml, tmp_path):
    from fmpy.ssp.ssd import validate_tree

    archive = _export(rig_toml, tmp_path / "rig.ssp")
    with zipfile.ZipFile(archive) as zf:
        names = sorted(zf.namelist())
        assert names == ["SystemStructure.ssd", *(f"resources/{c}.fmu" for c in COMPONENTS)]
        for c in COMPONENTS:
            (tmp_path / f"{c}.fmu").write_bytes(zf.read(f"resources/{c}.fmu"))
            assert validate_fmu(str(tmp_path / f"{c}.fmu")) == []
    text = _ssd(archive)
    root = etree.fromstring(text)
    validate_tree(root, "SystemStructureDescription.xsd")  # raises on a schema error
    assert b"<ssd:System " in text and b"<ssv:ParameterSet " in text  # literal prefixes
    system = root.find("ssd:System", NS)
    assert system.find("ssd:Connectors", NS) is None  # no system connectors
    connectors = system.findall("ssd:Elements/ssd:Component/ssd:Connectors/ssd:Connector", NS)
    assert connectors and all(c.find("ssc:Real", NS) is not None for c in connectors)
    links = system.findall("ssd:Connections/ssd:Connection", NS)
    assert len(links) == 6
    assert all(link.get("startElement") and link.get("endElement") for link in links)
    bound = {
        el.get("name")
        for el in system.findall("ssd:Elements/ssd:Component", NS)
        if el.find("ssd:ParameterBindings/ssd:ParameterBinding", NS) is not None
    }
    assert bound == {"structure", "actuator"}


@pytest.mark.parametrize("kind", ["lqr", "smc", "adaptive-lqr", "none"])
def test_run_of_the_archive_gives_the_record_of_the_toml_run(tmp_path, kind):
    params = {"lqr": LQR, "adaptive-lqr": "m = 200"}.get(kind, "")
    config = write_rig(tmp_path, kind, params=params)
    archive = _export(config, tmp_path / "rig.ssp")
    want = run_config(load_config(config)).data
    got = run_config(load_config(archive)).data
    assert list(got.columns) == list(want.columns) and len(got) == len(want)
    for column in want.columns:
        x, y = want[column].to_numpy(), got[column].to_numpy()
        scale = max(float(np.nanmax(np.abs(x))), np.finfo(float).tiny)
        # the controller FMU equals the block to 1e-12 (test_fmu.py); the rest is the same
        # FMUs, parameters and disturbance samples (17 digits: exact)
        assert float(np.nanmax(np.abs(x - y))) <= 1e-9 * scale, column


def test_vco_cosim_run_of_the_archive_summarises_as_the_toml_run(rig_toml, tmp_path):
    archive = _export(rig_toml, tmp_path / "rig.ssp")
    for source, out in ((rig_toml, "toml"), (archive, "ssp")):
        assert main(["run", str(source), "--out", str(tmp_path / out)]) == 0
    want = json.loads((tmp_path / "toml" / "summary.json").read_text())
    got = json.loads((tmp_path / "ssp" / "summary.json").read_text())
    assert got["steps"] == want["steps"]
    for key in ("rms_acceleration", "rms_control"):
        assert got[key] == pytest.approx(want[key], rel=1e-9)


def test_an_archive_cannot_carry_sensor_noise(tmp_path, capsys):
    config = write_rig(tmp_path)
    config.write_text(config.read_text() + "\n[sensor]\nnoise_std = 0.01\n")
    assert main(["export", str(config), "--ssp", str(tmp_path / "rig.ssp")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "noise_std" in err[0]
    assert not (tmp_path / "rig.ssp").exists()


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.mark.slow
def test_libcosim_runs_the_archive_within_2_percent_of_vco_cosim(tmp_path):
    pytest.importorskip("libcosimpy")
    from libcosim_run import run_libcosim

    config = write_rig(tmp_path, duration=0.5)
    archive = _export(config, tmp_path / "rig.ssp")
    cfg = load_config(config)
    ours = run_config(cfg).data["acceleration_true"].to_numpy()
    theirs = run_libcosim(archive, cfg.step, cfg.n_steps, ("structure", "a"))
    assert theirs.size == ours.size
    # Jacobi coupling (u_k reaches the actuator a step later) and a held disturbance move the
    # loop's gain by far less than the 2 % the brief allows (the record is 10^4 samples)
    assert abs(_rms(theirs) / _rms(ours) - 1.0) <= 0.02


def test_an_archive_takes_fmi_2_co_simulation_fmus_only(fmus):
    from vco_cosim.errors import ConfigError
    from vco_cosim.export.ssp import check_engine_fmu

    check_engine_fmu(fmus / "sdof.fmu", "structure")  # the library's: FMI 2.0 CS
    fmi3 = Path(__file__).parent / "data" / "Dahlquist3.fmu"  # Reference FMUs (BSD)
    with pytest.raises(ConfigError, match=r"\[structure\] .*FMI 3\.0"):
        check_engine_fmu(fmi3, "structure")
