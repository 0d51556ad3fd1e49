"""`vco-cosim reproduce fig2.4`: the two resonances of |T_xvx1| within 5 % of Fig. 2.4."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from vco_cosim.cli import main


def test_fig2_4_within_five_percent(tmp_path, capsys):
    assert main(["reproduce", "fig2.4", "--out", str(tmp_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["id"] == "fig2.4"
    rows = {r["quantity"]: r for r in doc["rows"]}
    assert set(rows) == {"f1", "f2"}
    for row in rows.values():
        assert row["unit"] == "Hz"
        assert row["ours"] == pytest.approx(row["thesis"], rel=0.05)
    table = pd.read_csv(tmp_path / "fig2.4.csv")
    assert list(table.quantity) == ["f1", "f2"]
    assert (tmp_path / "fig2_4.png").exists()


def test_reproduce_lists_ids_and_rejects_unknown(capsys):
    assert main(["reproduce"]) == 0
    assert "fig2.4" in capsys.readouterr().out
    assert main(["reproduce", "no-such-id", "--out", "/tmp/x"]) == 2
    assert "unknown reproduction" in capsys.readouterr().err


@pytest.fixture(scope="module")
def plates_rows(tmp_path_factory):
    from vco_cosim.reproduce import run_reproduction

    return run_reproduction("plates", tmp_path_factory.mktemp("plates")).rows


def test_plates_rows_and_no_amplification(plates_rows):
    peaks = [r for r in plates_rows if r.get("peak_hz") is not None]
    assert {r["structure"] for r in peaks} == {"#1", "#2", "#3", "#4"}
    assert all(r["unit"] == "dB" and np.isfinite(r["ours"]) for r in plates_rows)
    assert [r["thesis"] for r in peaks if r["structure"] == "#1"] == [-16.1, -12.6]
    at_peaks = [r for r in plates_rows if r.get("quantity", "").endswith("closed-loop peak")]
    assert len(at_peaks) == 4
    assert max(r["ours"] for r in at_peaks) <= 1.0  # no peak in 50-1000 Hz amplified > 1 dB


def test_plates_first_two_peaks_reduced_by_6_db(plates_rows):
    peaks = [r for r in plates_rows if r.get("peak_hz") is not None]
    misses = [
        (r["structure"], r["peak_hz"], round(r["ours"], 2)) for r in peaks if r["ours"] > -6.0
    ]
    assert misses == [], misses


def test_plates_acceptance_line(plates_rows):
    """Issue 4: the single h2hinf controller reduces both first peaks of every plate model by
    >= 6 dB and amplifies no peak in 50-1000 Hz by more than 1 dB."""
    for label in ("#1", "#2", "#3", "#4"):
        mine = [r for r in plates_rows if r["structure"] == label]
        first_two = [r for r in mine if r.get("peak_hz") is not None]
        assert len(first_two) == 2, label
        assert first_two[0]["peak_hz"] < first_two[1]["peak_hz"], label
        assert all(50.0 <= r["peak_hz"] <= 1000.0 for r in first_two), label
        assert max(r["ours"] for r in first_two) <= -6.0, (label, first_two)
        (at_peak,) = [r for r in mine if r.get("quantity", "").endswith("closed-loop peak")]
        assert 50.0 <= at_peak["at_hz"] <= 1000.0, label
        assert at_peak["ours"] <= 1.0, (label, at_peak)
