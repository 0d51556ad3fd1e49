"""`vco-cosim reproduce fig2.4`: the two resonances of |T_xvx1| within 5 % of Fig. 2.4."""

from __future__ import annotations

import json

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
