"""Quick variants of Tables 4.3 and 4.4, and the acceptance of the LQR-Manual peaks."""

from __future__ import annotations

import math

import pytest

from vco_cosim.reproduce import run_reproduction


def _finite(rows, key="ours"):
    return all(isinstance(r[key], float) and math.isfinite(r[key]) for r in rows)


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    base = tmp_path_factory.mktemp("ch4")
    t43 = run_reproduction("table4.3", base / "table4.3", {"quick": True})
    t44 = run_reproduction("table4.4", base / "table4.4", {"quick": True})  # reuses 4.3
    return t43, t44


def test_table_4_3_quick_rows(quick):
    t43, _ = quick
    keys = [r["quantity"] for r in t43.rows]
    assert {"J0", "J_final", "q1", "q2", "q3", "q4", "r"} <= set(keys)
    assert _finite(t43.rows)
    assert all({"quantity", "thesis", "ours", "unit"} <= set(r) for r in t43.rows)
    j0 = next(r for r in t43.rows if r["quantity"] == "J0_expected")["ours"]
    assert j0 == pytest.approx(2.0176, rel=0.10)  # acceptance: J0 within ±10 %
    assert all(p.is_file() for p in t43.figures)


def test_table_4_4_quick_rows_and_lqr_manual_acceptance(quick):
    _, t44 = quick
    peaks = [r for r in t44.rows if r["peak_hz"] is not None]
    assert {(r["controller"], r["structure"], r["peak_hz"]) for r in peaks} >= {
        ("LQR-Manual", "RCO", 146.0), ("LQR-SPSA", "S5", 156.0),
        ("LQR-SPSA (thesis weights)", "S5", 407.0),
    }  # fmt: skip
    assert _finite(t44.rows)
    tol = {146.0: 1.5, 156.0: 2.0, 407.0: 0.5}
    for r in peaks:
        if r["controller"] == "LQR-Manual":
            assert abs(r["ours"] - r["thesis"]) <= tol[r["peak_hz"]], r
            assert abs(r["peak_hz_ours"] - r["peak_hz"]) < 2.0


@pytest.mark.slow
def test_table_4_3_acceptance_full_length(tmp_path):
    """4 trials of the full 1500 iterations (the table uses 16): J0 within ±10 % of the
    thesis, tuned E[J] <= 0.89 (about 1 min on two idle cores)."""
    rep = run_reproduction("table4.3", tmp_path / "table4.3", {"trials": 4, "workers": 2})
    by = {r["quantity"]: r["ours"] for r in rep.rows}
    assert by["J0_expected"] == pytest.approx(2.0176, rel=0.10)
    assert by["J_final_expected"] <= 0.89
