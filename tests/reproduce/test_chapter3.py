"""Chapter 3 reproductions: Table 3.2 rows, quick Figs 3.12-3.13 (index L, VCO-Hinf vs VCO-SMC)."""

from __future__ import annotations

import math
import time

import pytest

from vco_cosim.reproduce import run_reproduction

ROW_KEYS = {"controller", "erk", "erc", "window", "sem", "thesis", "ours", "unit"}
CONTROLLERS = {"none", "VCO-Hinf", "VCO-SMC"}


def _finite(x) -> bool:
    return isinstance(x, float) and math.isfinite(x)


@pytest.fixture(scope="module")
def fig13(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig3.13")
    t0 = time.perf_counter()
    rep = run_reproduction("fig3.13", out, {"quick": True})
    return rep, time.perf_counter() - t0


def _by(rep):
    return {(r["controller"], r["window"]): r for r in rep.rows}


def test_fig3_13_quick_rows_and_time(fig13) -> None:
    rep, _ = fig13  # the wall time is not asserted: it depends on the machine's load
    assert all(set(r) >= ROW_KEYS for r in rep.rows)
    by = _by(rep)
    assert set(by) == {(c, w) for c in CONTROLLERS for w in ("first third", "last third")}
    for r in rep.rows:
        assert (r["erk"], r["erc"]) == (50.0, -50.0)
        assert r["seeds"] == 4 and r["thesis"] is None and r["unit"] == "(m/s^2)^2 s"
        assert _finite(r["max_vs_none"])
        if r["stable"]:
            assert _finite(r["ours"]) and r["ours"] > 0 and _finite(r["sem"]) and r["sem"] > 0
        else:
            assert r["ours"] is None and r["max_vs_none"] >= 10.0
    assert all(r["stable"] for r in rep.rows if r["controller"] in ("none", "VCO-SMC"))
    assert len(rep.figures) == 1 and rep.figures[0].suffix == ".png"
    assert rep.figures[0].stat().st_size > 10_000


def test_fig3_13_quick_smc_attenuates_and_beats_hinf(fig13) -> None:
    """ErK = 50 %, ErC = -50 %: VCO-SMC is stable and attenuates in both windows, and over
    the last third its L is below VCO-Hinf's by more than the standard error of the
    difference (or VCO-Hinf is unstable)."""
    by = _by(fig13[0])
    for w in ("first third", "last third"):
        smc = by[("VCO-SMC", w)]
        assert smc["stable"] is True and smc["max_vs_none"] < 1.0
        assert smc["ours"] < 0.5 * by[("none", w)]["ours"]
    smc, hinf = by[("VCO-SMC", "last third")], by[("VCO-Hinf", "last third")]
    if hinf["stable"]:
        assert hinf["ours"] - smc["ours"] > math.hypot(smc["sem"], hinf["sem"])


def test_fig3_12_short_both_stable_and_attenuating(tmp_path) -> None:
    """(0, 0), 2 seeds x 2 s (the designs are cached from fig3.13): both controllers stable
    and attenuating."""
    rep = run_reproduction("fig3.12", tmp_path, {"quick": True, "seeds": 2, "duration": 2.0})
    by = _by(rep)
    assert all(set(r) >= ROW_KEYS for r in rep.rows)
    assert {(r["erk"], r["erc"]) for r in rep.rows} == {(0.0, 0.0)}
    for c in ("VCO-Hinf", "VCO-SMC"):
        for w in ("first third", "last third"):
            r = by[(c, w)]
            assert r["stable"] is True and _finite(r["ours"]) and _finite(r["sem"])
            assert r["ours"] < by[("none", w)]["ours"]
    assert rep.figures[0].is_file()


def test_table3_2_rows(tmp_path) -> None:
    rep = run_reproduction("table3.2", tmp_path, {"quick": True})
    keys = {"controller", "kind", "erk", "erc", "stable", "thesis", "ours", "unit"}
    assert all(keys <= set(r) for r in rep.rows)
    pts = {(r["controller"], r["erk"], r["erc"]) for r in rep.rows}
    assert pts == {
        (c, k, e)
        for c in ("#3.1", "#3.2")
        for k, e in ((0, 0), (50, -50), (50, 50), (-50, 50), (-50, -50))
    }
    for r in rep.rows:
        assert r["unit"] == "dB"
        assert (r["ours"] is None) == (not r["stable"])
        if r["stable"]:
            assert _finite(r["ours"])
    nominal = {r["controller"]: r for r in rep.rows if (r["erk"], r["erc"]) == (0, 0)}
    assert nominal["#3.1"]["thesis"] == -31.3 and nominal["#3.2"]["thesis"] == -31.6
    assert nominal["#3.2"]["stable"] and nominal["#3.2"]["ours"] < -10.0
    assert all(p.is_file() for p in rep.figures)
