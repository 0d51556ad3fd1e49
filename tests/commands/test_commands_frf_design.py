"""The frf, design, demo, vco-check and presets commands, end to end through the CLI."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vco_cosim.cli import main
from vco_cosim.control.base import load_controller

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _peaks(out: Path) -> pd.DataFrame:
    return pd.read_csv(out / "peaks.csv")


def test_frf_lqr_manual_on_the_rco_reproduces_table_4_4(tmp_path, capsys):
    out = tmp_path / "frf"
    assert main(["frf", str(EXAMPLES / "rco_lqr.toml"), "--out", str(out), "--no-estimate"]) == 0
    peaks = _peaks(out)
    assert len(peaks) == 1
    assert peaks.peak_hz[0] == pytest.approx(146.0, abs=1.5)
    assert peaks.reduction_db[0] == pytest.approx(-22.33, abs=1.5)  # Table 4.4
    frf = pd.read_csv(out / "frf.csv")
    assert list(frf.columns) == ["freq_hz", "open_db", "closed_db"]
    assert (out / "frf.png").stat().st_size > 10_000
    assert "reduction_db" in capsys.readouterr().out


def test_frf_lqr_manual_on_structure5_reproduces_table_4_4(tmp_path):
    out = tmp_path / "frf"
    assert main(["frf", str(EXAMPLES / "structure5_lqr.toml"), "--out", str(out)]) == 0
    peaks = _peaks(out)
    assert list(np.round(peaks.peak_hz)) == [156.0, 407.0]
    assert peaks.reduction_db[0] == pytest.approx(-18.21, abs=2.0)
    assert peaks.reduction_db[1] == pytest.approx(-3.02, abs=0.5)


def test_frf_estimate_agrees_with_the_exact_response(tmp_path):
    """The simulated sweep estimate and the exact sampled-data FRF give the same peaks."""
    out = tmp_path / "frf"
    assert main(["frf", str(EXAMPLES / "structure5_lqr.toml"), "--out", str(out)]) == 0
    est = pd.read_csv(out / "frf_estimate.csv")
    exact = pd.read_csv(out / "frf.csv")
    for peak in _peaks(out).itertuples():
        sel = (est.freq_hz - peak.peak_hz).abs() < 3.0
        for col, ref in (("open_db", peak.open_db), ("closed_db", peak.closed_db)):
            assert est[col][sel].max() == pytest.approx(ref, abs=0.5), (peak.peak_hz, col)
    mid = (exact.freq_hz > 60) & (exact.freq_hz < 900)
    est_on_exact = np.interp(exact.freq_hz[mid], est.freq_hz, est.open_db)
    assert np.median(np.abs(est_on_exact - exact.open_db[mid])) < 0.1


def test_design_writes_a_controller_that_replays(tmp_path):
    path = tmp_path / "controller.json"
    assert main(["design", str(EXAMPLES / "rco_lqr.toml"), "--out", str(path)]) == 0
    doc = json.loads(path.read_text())
    for key in ("kind", "sample_time", "A", "B", "C", "D", "design"):
        assert key in doc
    assert doc["kind"] == "lqr" and doc["sample_time"] == 5e-5
    ctrl = load_controller(path)
    assert np.all(np.abs(np.linalg.eigvals(ctrl.A)) < 1.0)


def test_design_is_identical_whatever_the_structure(tmp_path):
    """VCO-MFC: the controller comes from the actuator model and the VCO only."""
    base = (EXAMPLES / "rco_lqr.toml").read_text()
    docs = []
    for preset in ("rco", "structure5", "plate1", "plate4", "s2", "tv2dof-t3.5"):
        cfg = tmp_path / f"{preset}.toml"
        cfg.write_text(base.replace('preset = "rco"', f'preset = "{preset}"'))
        out = tmp_path / f"{preset}.json"
        assert main(["design", str(cfg), "--out", str(out)]) == 0
        doc = json.loads(out.read_text())
        docs.append({k: doc[k] for k in ("A", "B", "C", "D", "sample_time", "kind")})
    assert all(d == docs[0] for d in docs[1:])


def test_vco_violating_the_band_is_refused_unless_forced(tmp_path, capsys):
    cfg = tmp_path / "bad_vco.toml"
    text = (EXAMPLES / "rco_lqr.toml").read_text() + "\n[vco]\nmv = 1.0\n"
    cfg.write_text(text)
    out = tmp_path / "c.json"
    assert main(["design", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "VCO unsuitable" in err and "--force" in err and "Traceback" not in err
    assert not out.exists()
    with pytest.warns(UserWarning, match="VCO unsuitable"):
        assert main(["design", str(cfg), "--out", str(out), "--force"]) == 0
    assert out.exists()


def test_vco_check_command(tmp_path, capsys):
    png = tmp_path / "t.png"
    assert main(["vco-check", "--out", str(png)]) == 0
    text = capsys.readouterr().out
    for name in ("2.17", "2.18", "2.19", "2.20"):
        assert f"[ok] {name}" in text
    assert png.stat().st_size > 10_000
    assert main(["vco-check", "--mv", "1.0", "--band", "50", "1000", "--out", str(png)]) == 1
    assert "FAIL" in capsys.readouterr().out


def test_demo_runs_on_built_in_defaults(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--duration", "2"]) == 0
    text = capsys.readouterr().out
    assert "reduction_db" in text and "-22.33" in text
    assert {p.name for p in out.iterdir()} >= {"frf.csv", "peaks.csv", "frf.png"}


def test_presets_lists_the_thesis_structures(capsys):
    assert main(["presets", "--json"]) == 0
    names = {row["name"] for row in json.loads(capsys.readouterr().out)}
    required = {"rco", "sdof-t3.1", "tv2dof-t3.5", "structure5", "proof-mass"}
    required |= {f"s{i}" for i in range(1, 6)} | {f"plate{i}" for i in range(1, 5)}
    assert required <= names


def test_frf_of_a_time_varying_rig_needs_the_estimate(tmp_path, capsys):
    cfg = tmp_path / "tv.toml"
    cfg.write_text(
        (EXAMPLES / "rco_lqr.toml").read_text().replace('preset = "rco"', 'preset = "s2"')
    )
    assert main(["frf", str(cfg), "--out", str(tmp_path / "o"), "--method", "exact"]) == 2
    assert "no exact FRF" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    shutil.rmtree(tmp_path / "o", ignore_errors=True)


def _scaled(tmp_path: Path, gain: float, duration: float | None = None) -> Path:
    text = (EXAMPLES / "rco_lqr.toml").read_text() + f"gain_scale = {gain}\n"  # [controller]
    if duration is not None:
        text = text.replace("duration = 2.0 ", f"duration = {duration} ")
    path = tmp_path / f"gain{gain:g}.toml"
    path.write_text(text)
    return path


def test_frf_of_an_unstable_loop_reports_no_reduction(tmp_path, capsys):
    """gain_scale = 1000: the sampled closed loop has spectral radius 1.59; before, frf
    exited 0 with a -80.5 dB 'reduction'."""
    out = tmp_path / "frf"
    assert (
        main(["frf", str(_scaled(tmp_path, 1000.0)), "--out", str(out), "--method", "exact"]) == 3
    )
    std = capsys.readouterr()
    assert std.err.count("\n") == 1 and "closed loop unstable, no reduction" in std.err
    assert "spectral radius of the sampled closed loop 1.5" in std.err
    assert "unstable" in std.out and "-80" not in std.out
    peaks = _peaks(out)
    assert len(peaks) == 1 and not peaks.stable[0] and np.isnan(peaks.reduction_db[0])
    assert pd.read_csv(out / "frf.csv").closed_db.isna().all()
    assert main(["frf", str(EXAMPLES / "rco_lqr.toml"), "--out", str(out), "--no-estimate"]) == 0
    assert bool(_peaks(out).stable[0])


def test_frf_estimate_of_a_growing_loop_reports_no_reduction(tmp_path, capsys):
    """gain_scale = -1, 0.2 s: L grows ~100x per interval below the divergence bound; the
    estimate used to report -19.7 dB or an amplification."""
    out = tmp_path / "frf"
    cfg = _scaled(tmp_path, -1.0, duration=0.2)
    assert main(["frf", str(cfg), "--out", str(out), "--method", "estimate"]) == 3
    err = capsys.readouterr().err
    assert "closed loop unstable" in err and "sustained growth of L (3.57)" in err
    peaks = _peaks(out)
    assert not peaks.stable[0] and np.isnan(peaks.reduction_db[0])
    assert pd.read_csv(out / "frf_estimate.csv").closed_db.isna().all()
