"""`vco-cosim bench`: the loop variants, from one run, and a naive loop that does the
master's exact FMI calls (issue 12 item 5)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vco_cosim.cli import main
from vco_cosim.commands import _bench_variants as bv
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import build_rig
from vco_cosim.cosim.runner import design_from_config
from vco_cosim.fmu import build
from vco_cosim.paths import fmus_dir


def test_the_naive_loop_makes_the_masters_calls_so_its_record_is_the_masters(fmus) -> None:
    """Same FMUs, same inputs, same slopes, same order: the same acceleration samples."""
    cfg = RigConfig.from_dict(bv.bench_dict(0.02), source="test")
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        master = simulate(rig, ctrl, fast_path=False)
        _, acc = bv.naive_loop(rig, ctrl, bv.naive_disturbance(master), cfg.step)
    assert rig.coupling_flags() & 2  # the predictor coupling: slopes are part of the calls
    np.testing.assert_array_equal(acc, master.data["acceleration"].to_numpy())


def test_bench_json_lists_every_variant_with_figures_or_a_note(fmus, capsys) -> None:
    args = ["bench", "--json", "--duration", "0.1", "--variant-wall", "0"]
    assert main([*args, "--isolation-wall", "0.05"]) == 0
    r = json.loads(capsys.readouterr().out)
    rows = {v["name"]: v for v in r["variants"]}
    assert list(rows) == list(bv.VARIANTS)
    for row in rows.values():
        assert ("note" in row) != ("rtf" in row), row
        if "rtf" in row:
            assert row["us_per_step"] > 0 and row["runs"] >= bv.VARIANT_MIN_RUNS
            assert row["rtf"] == pytest.approx(0.1 / (2000 * row["us_per_step"] * 1e-6))
    for name in ("fast", "python", "fmpy-naive", "smc", "adaptive-lqr"):
        assert "rtf" in rows[name], rows[name]
    assert r["naive_rtf"] == rows["fmpy-naive"]["rtf"]
    assert r["rtf"] >= rows["fast"]["rtf"] and r["speedup"] == pytest.approx(
        r["rtf"] / r["naive_rtf"]
    )


def test_fast_rk4_runs_the_master_on_the_variant_folders_fmus(fmus, monkeypatch) -> None:
    """With a variant folder (here the library's own FMUs) fast-rk4 is timed from it."""
    seen = []

    def variant_dir(stepping: str):
        seen.append(stepping)
        return fmus_dir()

    monkeypatch.setattr(build, "library_variant_dir", variant_dir, raising=False)
    timing = bv.time_variant("fast-rk4", 0.01, 0.0, 1)
    assert seen == ["rk4"] and isinstance(timing, bv.Timing) and timing.best_wall_s > 0


def test_without_the_rk4_builder_fast_rk4_is_skipped_with_a_note(monkeypatch) -> None:
    monkeypatch.delattr(build, "library_variant_dir", raising=False)
    assert "library_variant_dir" in bv.rk4_folder()


def test_the_table_states_ratios_against_fast_rk4_else_fast() -> None:
    rows = [
        {"name": "fast", "us_per_step": 2.0, "rtf": 10.0, "runs": 3, "wall_s": 1.0},
        {"name": "python", "us_per_step": 8.0, "rtf": 2.5, "runs": 2, "wall_s": 1.0},
        {"name": "me-cvode", "note": "skipped: no"},
    ]
    text = bv.format_variants(rows)
    assert "vs fast" in text and "0.25x" in text and "skipped: no" in text
    rows.append({"name": "fast-rk4", "us_per_step": 4.0, "rtf": 5.0, "runs": 2, "wall_s": 1.0})
    assert bv.baseline(rows)["name"] == "fast-rk4" and "2.00x" in bv.format_variants(rows)


def test_best_of_runs_until_both_the_wall_and_the_run_count_are_reached() -> None:
    walls = iter([0.3, 0.1, 0.4, 0.2])
    timing = bv.best_of(lambda: next(walls), min_wall=0.75, min_runs=2)
    assert timing == bv.Timing(0.1, 3, pytest.approx(0.8))
