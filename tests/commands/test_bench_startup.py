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
