"""`vco-cosim reproduce`: its --workers option."""

from __future__ import annotations

from vco_cosim.cli import main


def test_non_positive_workers_is_one_line_and_exit_2(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["reproduce", "table4.3", "--workers", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--workers" in err[0]
    assert not out.exists()
