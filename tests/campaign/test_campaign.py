"""Campaigns: grid/list sweeps, resume, failures, bad input, local processes vs Dask."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd
import pytest

from vco_cosim.campaign import apply_overrides, load_sweep, run_campaign, run_id
from vco_cosim.campaign.runner import TIMING_COLUMNS
from vco_cosim.cli import main
from vco_cosim.errors import ConfigError
from vco_cosim.paths import repo_root

SEEDS = [1, 2, 3, 4]
ERRORS = [-0.5, 0.0, 0.25, 0.5]


def _sweep_file(folder: Path, body: str) -> Path:
    base = os.path.relpath(repo_root() / "examples" / "rco_lqr.toml", folder)
    path = folder / "sweep.toml"
    path.write_text(f'base = "{base}"\n{body}')
    return path


GRID = f"""
[grid]
"simulation.seed" = {SEEDS}
"actuator.stiffness_error" = {ERRORS}
"simulation.duration" = [0.05]
"""


@pytest.fixture()
def grid_sweep(tmp_path: Path) -> Path:
    return _sweep_file(tmp_path, GRID)


def test_apply_overrides_descends_and_keeps_dotted_leaf_names() -> None:
    base = {"simulation": {"seed": 1}, "rig": {"parameters": {"s.m": 1.2}}}
    out = apply_overrides(
        base,
        {"simulation.seed": 7, "rig.parameters.s.k": 2e6, "actuator.stiffness_error": 0.5},
    )
    assert out["simulation"]["seed"] == 7
    assert out["rig"]["parameters"] == {"s.m": 1.2, "s.k": 2e6}
    assert out["actuator"] == {"stiffness_error": 0.5}
    assert base["simulation"]["seed"] == 1  # the base is not modified


def test_run_id_is_a_stable_hash_of_the_overrides() -> None:
    a = run_id({"simulation.seed": 1, "actuator.stiffness_error": 0.5})
    b = run_id({"actuator.stiffness_error": 0.5, "simulation.seed": 1})
    assert a == b and len(a) == 16
    assert a != run_id({"simulation.seed": 2, "actuator.stiffness_error": 0.5})


def test_grid_campaign_resumes_and_runs_only_missing(grid_sweep: Path, tmp_path: Path) -> None:
    sweep = load_sweep(grid_sweep)
    assert len(sweep.runs) == 16
    out = tmp_path / "out"
    first = run_campaign(sweep, out, workers=2, limit=5)
    assert (first.executed, first.skipped) == (5, 0)
    assert len(pd.read_csv(out / "results.csv")) == 5
    second = run_campaign(sweep, out, workers=2)
    assert (second.executed, second.skipped, second.failed) == (11, 5, 0)
    table = pd.read_csv(out / "results.csv")
    assert len(table) == 16 and table["run_id"].is_unique
    assert set(table["run_id"]) == set(sweep.run_ids())
    assert {
        "simulation.seed",
        "actuator.stiffness_error",
        "status",
        "error",
        "rms_acceleration",
        "rms_control",
        "stable",
        "steps",
        "wall_time_s",
        "sum_L",
    } <= set(table.columns)
    assert (table["status"] == "ok").all() and (table["steps"] == 1000).all()
    pairs = set(zip(table["simulation.seed"], table["actuator.stiffness_error"], strict=True))
    assert pairs == {(s, e) for s in SEEDS for e in ERRORS}
    # an interrupted run: delete two rows, rerun -> exactly those two execute
    gone = table["run_id"].iloc[[3, 11]].tolist()
    for rid in gone:
        (out / "runs" / f"{rid}.json").unlink()
    executed: list[str] = []
    third = run_campaign(sweep, out, workers=1, on_row=lambda r: executed.append(r["run_id"]))
    assert third.executed == 2 and sorted(executed) == sorted(gone)
    again = pd.read_csv(out / "results.csv").set_index("run_id").drop(columns=list(TIMING_COLUMNS))
    before = table.set_index("run_id").drop(columns=list(TIMING_COLUMNS))
    pd.testing.assert_frame_equal(again.loc[before.index], before)


def test_seed_and_error_change_the_figures(grid_sweep: Path, tmp_path: Path) -> None:
    sweep = load_sweep(
        _sweep_file(
            tmp_path,
            """
[[list]]
"simulation.seed" = 1
"simulation.duration" = 0.05
[[list]]
"simulation.seed" = 2
"simulation.duration" = 0.05
""",
        )
    )
    run_campaign(sweep, tmp_path / "o", workers=1)
    table = pd.read_csv(tmp_path / "o" / "results.csv")
    assert table["rms_disturbance"].nunique() == 2


def test_failing_run_is_recorded_and_others_complete(tmp_path: Path, capsys) -> None:
    path = _sweep_file(
        tmp_path,
        """
[grid]
"controller.R" = [1e-4, -1.0, 2e-4]
"simulation.duration" = [0.05]
""",
    )
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "2"]) == 4
    table = pd.read_csv(out / "results.csv").set_index("controller.R")
    assert table.loc[-1.0, "status"] == "error"
    assert "'R'" in table.loc[-1.0, "error"]
    assert (table.drop(index=-1.0)["status"] == "ok").all()
    assert "1 failed" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ('[grid]\n"actuator.stiffnes_error" = [0.1]\n', '"actuator.stiffnes_error"'),
        ('[grid]\n"simulation.stepp" = [1e-4]\n', '"simulation.stepp"'),
        ('[grid]\n"structure.parameters.mass" = [1.0]\n', '"structure.parameters.mass"'),
        ('[grid]\n"controller.QQ" = [1.0]\n', '"controller.QQ"'),
        ('[grid]\n"actuator.stiffness_error" = [0.0, -2.0]\n', '"actuator.stiffness_error"'),
        ("[grid]\n", "nothing to run"),
        ('[grid]\n"simulation.seed" = []\n', "non-empty"),
        ('base2 = "x"\n', "unknown key"),
    ],
)
def test_bad_sweep_is_named(tmp_path: Path, body: str, needle: str, capsys) -> None:
    path = _sweep_file(tmp_path, body)
    with pytest.raises(ConfigError, match="sweep.toml") as info:
        load_sweep(path)
    assert needle in str(info.value)
    assert main(["campaign", str(path), "--out", str(tmp_path / "o")]) == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_missing_base_is_named(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('base = "nope.toml"\n[grid]\n"simulation.seed" = [1]\n')
    with pytest.raises(ConfigError, match="nope.toml"):
        load_sweep(path)


def test_unreachable_scheduler_fails_fast(grid_sweep: Path, tmp_path: Path, capsys) -> None:
    import time

    t0 = time.monotonic()
    code = main(
        [
            "campaign",
            str(grid_sweep),
            "--out",
            str(tmp_path / "o"),
            "--scheduler",
            "tcp://127.0.0.1:9",
        ]
    )
    assert code == 2
    assert time.monotonic() - t0 < 20
    err = capsys.readouterr().err
    assert "tcp://127.0.0.1:9" in err and "scheduler" in err
    assert not (tmp_path / "o").exists()


def test_dask_cluster_gives_the_local_rows(grid_sweep: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("dask.distributed")
    sweep = load_sweep(grid_sweep)
    sweep.runs = sweep.runs[::3]  # 6 runs: both executors, same rows
    run_campaign(sweep, tmp_path / "local", workers=2)
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        # a generous limit: this test is about equal rows, not about the time limit
        address = cluster.scheduler_address
        stats = run_campaign(sweep, tmp_path / "dask", scheduler=address, scheduler_timeout=120)
    assert stats.executed == 6 and stats.failed == 0
    local = pd.read_csv(tmp_path / "local" / "results.csv").drop(columns=list(TIMING_COLUMNS))
    dask = pd.read_csv(tmp_path / "dask" / "results.csv").drop(columns=list(TIMING_COLUMNS))
    pd.testing.assert_frame_equal(local, dask)
    row = json.loads(next((tmp_path / "dask" / "runs").glob("*.json")).read_text())
    assert row["status"] == "ok"


def test_folders_given_as_sweep_or_base_are_called_folders(tmp_path: Path, capsys) -> None:
    (tmp_path / "base_dir").mkdir()
    sweep = tmp_path / "s.toml"
    sweep.write_text('base = "base_dir"\n[grid]\n"simulation.seed" = [1]\n')
    with pytest.raises(ConfigError, match=r"s.toml: base: is a folder, not a configuration"):
        load_sweep(sweep)
    assert main(["campaign", str(tmp_path / "base_dir"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "base_dir: is a folder, not a sweep file" in err and "no such" not in err


@pytest.mark.parametrize(
    ("body", "needles"),
    [
        (
            '[grid]\n"simulation.seed" = [1, 2, 1]\n',
            ('[grid] "simulation.seed": value 1 is given twice', "positions 1 and 3"),
        ),
        (
            '[grid]\n"actuator.stiffness_error" = [0.5, 0.25, 0.5]\n',
            ('"actuator.stiffness_error": value 0.5 is given twice',),
        ),
        ('[grid]\n"simulation.seed" = [1, 1.0]\n', ("value 1.0 is given twice",)),
        (
            '[[list]]\n"simulation.seed" = 1\n[[list]]\n"simulation.seed" = 2\n'
            '[[list]]\n"simulation.seed" = 1\n',
            ("[[list]] entry 3 repeats [[list]] entry 1", '{"simulation.seed": 1}'),
        ),
        (
            '[grid]\n"simulation.seed" = [1, 2]\n[[list]]\n"simulation.seed" = 2\n',
            ("[[list]] entry 1 repeats a [grid] run",),
        ),
    ],
)
def test_repeated_runs_are_refused(tmp_path: Path, body: str, needles, capsys) -> None:
    path = _sweep_file(tmp_path, body)
    with pytest.raises(ConfigError, match="sweep.toml") as info:
        load_sweep(path)
    for needle in needles:
        assert needle in str(info.value)
    assert main(["campaign", str(path), "--out", str(tmp_path / "o")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_list_entries_differing_in_one_value_are_distinct(tmp_path: Path) -> None:
    body = (
        '[[list]]\n"simulation.seed" = 1\n"actuator.stiffness_error" = 0.5\n'
        '[[list]]\n"actuator.stiffness_error" = 0.5\n"simulation.seed" = 2\n'
    )
    sweep = load_sweep(_sweep_file(tmp_path, body))
    assert len(set(sweep.run_ids())) == 2
