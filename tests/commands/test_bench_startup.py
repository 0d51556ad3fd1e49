"""`vco-cosim bench --startup`: the CLI's start-up, CPU and wall (issue 12 item 3)."""

from __future__ import annotations

import json
import tomllib

import pytest

from vco_cosim.cli import main
from vco_cosim.commands import _bench_startup as bs
from vco_cosim.commands._bench_variants import bench_dict
from vco_cosim.cosim.config import load_config


def test_the_startup_run_is_the_bench_run(tmp_path, fmus) -> None:
    cases = bs.startup_cases(tmp_path)
    config = tmp_path / "rco_lqr.toml"
    assert tomllib.loads(config.read_text()) == bench_dict(2.0)
    assert load_config(config).duration == 2.0
    assert cases["help"] == ["--help"] and cases["inspect"][0] == "inspect"
    assert "--no-plots" in cases["run --no-plots"] and "--no-plots" not in cases["run"]


def test_a_failing_cli_call_raises_with_its_stderr(tmp_path) -> None:
    with pytest.raises(RuntimeError, match="nope.fmu"):
        bs.timed_cli(["inspect", str(tmp_path / "nope.fmu")], tmp_path)


def test_timed_cli_counts_the_childs_cpu(tmp_path) -> None:
    cpu, wall = bs.timed_cli(["--help"], tmp_path)
    assert cpu > 0 and wall > 0


@pytest.mark.slow
def test_bench_startup_json_reports_every_case(fmus, capsys) -> None:
    assert main(["bench", "--startup", "--repeat", "1", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["startup"]
    assert [r["case"] for r in rows] == ["help", "inspect", "run", "run --no-plots"]
    assert all(r["cpu_s"] > 0 and r["wall_s"] > 0 and r["runs"] == 1 for r in rows)


def test_a_baseline_alternates_with_ours_and_gives_the_ratios(tmp_path, monkeypatch) -> None:
    calls = []

    def fake(args, cwd, python="ours"):
        calls.append((python, args[0]))
        return (1.0, 2.0) if python == "ours" else (2.0, 8.0)

    monkeypatch.setattr(bs, "timed_cli", fake)
    rows = bs.measure_startup(2, baseline="base")
    assert [p for p, _ in calls[:4]] == ["ours", "base", "ours", "base"]
    assert {a for p, a in calls if p == "base"} == {"--help", "inspect", "run"}
    assert all(r["cpu_ratio"] == 0.5 and r["wall_ratio"] == 0.25 for r in rows)
    assert rows[0]["baseline_wall_s"] == 8.0
    table = bs.format_startup(rows)
    assert "wall x" in table and table.splitlines()[1].split()[-1] == "0.25"
    assert "wall x" not in bs.format_startup(
        [{k: rows[0][k] for k in ("case", "cpu_s", "wall_s", "runs")}]
    )


def test_a_baseline_that_is_not_a_python_is_one_line(tmp_path, capsys) -> None:
    assert main(["bench", "--startup", "--baseline", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--baseline" in err and "nope" in err
