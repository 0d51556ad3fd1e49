"""Coupled co-simulation (structure FMU + actuator FMU) against the monolithic rig FMU, in
the frequency domain: the H1 peaks of the same seeded noise runs agree within 0.2 dB and
0.5 % in frequency, passive and under the LQR, for the SDOF and the 2-DOF rigs."""

from __future__ import annotations

import pytest

from vco_cosim.analysis.frf import estimate_from_result, frf_db
from vco_cosim.analysis.peaks import find_peaks_db
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import build_rig
from vco_cosim.cosim.runner import design_from_config

CASES = [("rco", "rig_sdof", 1), ("structure5", "rig_chain2dof", 2)]


def _doc(section: str, preset: str, controller: str) -> dict:
    return {
        "simulation": {"step": 5e-5, "duration": 20.0, "seed": 7},
        section: {"preset": preset},
        "actuator": {"preset": "proof-mass"},
        "disturbance": {"kind": "white-noise", "variance": 1.0},
        "controller": {"kind": controller},
    }


def _peaks(section: str, preset: str, controller: str) -> list:
    cfg = RigConfig.from_dict(_doc(section, preset, controller), source="test")
    with build_rig(cfg) as rig:
        result = simulate(rig, design_from_config(cfg, rig))
    f, h, _ = estimate_from_result(result.data)
    return find_peaks_db(f, frf_db(h), 50.0, 1000.0)


@pytest.mark.parametrize("controller", ["none", "lqr"])
@pytest.mark.parametrize(("structure", "rig", "n_peaks"), CASES)
def test_coupled_frf_peaks_match_the_monolithic_rig(structure, rig, n_peaks, controller):
    coupled = _peaks("structure", structure, controller)
    mono = _peaks("rig", rig, controller)
    assert len(coupled) == len(mono) >= n_peaks
    for pc, pm in zip(coupled, mono, strict=True):
        assert pc.freq_hz == pytest.approx(pm.freq_hz, rel=5e-3)
        assert pc.mag_db == pytest.approx(pm.mag_db, abs=0.2)
