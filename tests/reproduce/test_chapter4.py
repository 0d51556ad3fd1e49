"""Quick variants of Tables 4.3 and 4.4, the acceptance of the LQR-Manual peaks, and (slow)
the full-length tuning: J0, the tuned E[J], and our tuned LQR-SPSA against LQR-Manual."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vco_cosim.reproduce import run_reproduction


def _finite(rows, key="ours"):
    return all(isinstance(r[key], float) and math.isfinite(r[key]) for r in rows)


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    base = tmp_path_factory.mktemp("ch4")
    t43 = run_reproduction("table4.3", base / "table4.3", {"quick": True})
    t44 = run_reproduction("table4.4", base / "table4.4", {"quick": True})  # its own tuning
    return t43, t44, json.loads((base / "table4.4" / "tuning_result.json").read_text())


def _ej(rows) -> dict[str, float]:
    """controller -> ours of the E[J] rows (and the ratio rows) of Table 4.4."""
    return {r["controller"]: r["ours"] for r in rows if r["unit"].endswith("E[J] (4.18), 2.56 s")}


def test_table_4_3_quick_rows(quick):
    t43, _, _ = quick
    keys = [r["quantity"] for r in t43.rows]
    assert {"J0", "J_final", "q1", "q2", "q3", "q4", "r"} <= set(keys)
    assert _finite(t43.rows)
    assert all({"quantity", "thesis", "ours", "unit"} <= set(r) for r in t43.rows)
    j0 = next(r for r in t43.rows if r["quantity"] == "J0_expected")["ours"]
    assert j0 == pytest.approx(2.0176, rel=0.10)  # acceptance: J0 within ±10 %
    assert all(p.is_file() for p in t43.figures)


def test_table_4_3_states_the_standard_error_over_trials_of_each_mean(quick):
    """Each Table 4.3 mean carries its standard error over the trials, here recomputed from
    history.csv (each trial's row at C_stop), so a rerun elsewhere can be judged by it."""
    import pandas as pd

    t43, _, _ = quick
    hist = pd.read_csv(t43.figures[0].parent / "history.csv")
    last = hist.sort_values("iteration").groupby("trial").tail(1)
    by = {r["quantity"]: r for r in t43.rows}
    for name in ("q1", "q2", "q3", "q4", "r"):
        values = last[name].to_numpy()
        assert by[name]["ours"] == pytest.approx(values.mean(), rel=1e-12)
        sem = values.std(ddof=1) / math.sqrt(values.size)
        assert by[name]["sem"] == pytest.approx(sem, rel=1e-12) and sem > 0
    j = last["J"].to_numpy()
    assert by["J_final"]["sem"] == pytest.approx(j.std(ddof=1) / math.sqrt(j.size), rel=1e-12)
    assert by["J0_expected"]["sem"] == 0.0  # exact, one θ_0
    assert all(math.isfinite(r["sem"]) for r in t43.rows)


def test_table_4_4_quick_rows_and_lqr_manual_acceptance(quick):
    _, t44, _ = quick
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


def test_table_4_4_tunes_in_its_own_folder_the_same_as_table_4_3(quick, tmp_path):
    """table4.4 runs its own tuning (the same as table4.3's: same key, deterministic) and
    reads no sibling folder: a planted table4.3 result with the right key is ignored."""
    t43, _, data = quick
    by43 = {r["quantity"]: r["ours"] for r in t43.rows}
    assert data["J_final"] == by43["J_final"] and data["psi_final"][4] == by43["r"]
    planted = {**data, "psi_best": [9.0, 9.0, 9.0, 9.0, 9.0]}
    (tmp_path / "table4.3").mkdir()
    (tmp_path / "table4.3" / "tuning_result.json").write_text(json.dumps(planted))
    t44 = run_reproduction("table4.4", tmp_path / "table4.4", {"quick": True})
    note = next(n for n in t44.notes if n.startswith("LQR-SPSA = "))
    assert "9, 9, 9" not in note
    own = json.loads((tmp_path / "table4.4" / "tuning_result.json").read_text())
    assert own["psi_best"] == data["psi_best"]


def test_table_4_4_quick_tuned_is_the_best_trial(quick):
    _, t44, data = quick
    ej = _ej(t44.rows)
    assert {"LQR-Manual", "LQR-SPSA", "LQR-SPSA (mean weights)",
            "LQR-SPSA (thesis weights)"} <= set(ej)  # fmt: skip
    trials = data["J_final_expected_trials"]
    assert data["best_trial"] == int(np.argmin(trials))
    assert ej["LQR-SPSA"] == pytest.approx(min(trials), rel=1e-9)
    assert ej["LQR-SPSA (mean weights)"] == pytest.approx(data["J_of_mean_psi_expected"], rel=1e-9)
    ratio = ej["LQR-SPSA / LQR-Manual E[J]"]
    assert ratio == pytest.approx(ej["LQR-SPSA"] / ej["LQR-Manual"])
    ratio_rows = [r for r in t44.rows if r["controller"].endswith("/ LQR-Manual E[J]")]
    assert len(ratio_rows) == 3 and all(r["thesis"] is None for r in ratio_rows)
    spsa = {r["peak_hz"]: r["thesis"] for r in t44.rows
            if r["controller"] == "LQR-SPSA" and r["peak_hz"] is not None}  # fmt: skip
    assert spsa == {146.0: -23.59, 156.0: -19.35, 407.0: -2.30}


@pytest.fixture(scope="module")
def full_length(tmp_path_factory):
    """4 trials of the full 1500 iterations (the tables use 16), then Table 4.4 from them:
    run in the same folder, table4.4 takes the tuning result table4.3 left there (its own
    folder's cache, same key), so the suite tunes once."""
    base = tmp_path_factory.mktemp("ch4_full")
    opts = {"trials": 4, "workers": 2}
    t43 = run_reproduction("table4.3", base, opts)
    t44 = run_reproduction("table4.4", base, opts)
    return t43, t44


@pytest.mark.slow
def test_table_4_3_acceptance_full_length(full_length):
    """J0 within ±10 % of the thesis, tuned E[J] <= 0.89 (about 1 min on two idle cores)."""
    by = {r["quantity"]: r["ours"] for r in full_length[0].rows}
    assert by["J0_expected"] == pytest.approx(2.0176, rel=0.10)
    assert by["J_final_expected"] <= 0.89


@pytest.mark.slow
def test_table_4_4_acceptance_tuned_vs_manual(full_length):
    """Acceptance: our tuned controller's E[J] no worse than 1.05 x LQR-Manual's on the RCO."""
    ej = _ej(full_length[1].rows)
    assert ej["LQR-SPSA / LQR-Manual E[J]"] <= 1.05
    assert ej["LQR-SPSA"] <= 1.05 * ej["LQR-Manual"]


def test_j_optimal_weights_are_cached_per_key(tmp_path, monkeypatch):
    from vco_cosim.reproduce import chapter4

    calls = []

    def fake() -> dict[str, tuple[float, ...]]:
        calls.append(1)
        return {"J-optimal LQR (exact E[J])": (1.0, 2.0, 3.0, 4.0, 5e-4)}

    monkeypatch.setattr(chapter4, "j_optimal_weights", fake)
    first = chapter4.cached_j_optimal_weights(tmp_path)
    assert chapter4.cached_j_optimal_weights(tmp_path) == first == fake()
    assert len(calls) == 2  # one search by the cache, one by the comparison above
    monkeypatch.setattr(chapter4, "J_OPTIMAL_CACHE_VERSION", -1)
    chapter4.cached_j_optimal_weights(tmp_path)  # another key: searched again
    assert len(calls) == 3
