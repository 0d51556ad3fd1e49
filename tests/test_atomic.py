"""Atomic outputs: complete or absent, and an error leaves the old version in place."""

from __future__ import annotations

import pytest

from vco_cosim.atomic import atomic_path, write_text


def test_file_replaced_on_success_and_kept_on_error(tmp_path):
    path = tmp_path / "a" / "out.txt"
    write_text(path, "one")
    assert path.read_text() == "one"
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("boom")
    assert path.read_text() == "one"
    assert [p.name for p in path.parent.iterdir()] == ["out.txt"]


def test_write_json_and_csv_round_trip_and_leave_no_temporary(tmp_path) -> None:
    import json

    import pandas as pd

    from vco_cosim.atomic import write_csv, write_json

    doc = {"a": [1.5, 2], "b": "x"}
    write_json(tmp_path / "d" / "doc.json", doc)
    assert json.loads((tmp_path / "d" / "doc.json").read_text()) == doc
    frame = pd.DataFrame({"k": [0, 1], "J": [0.25, 1.0 / 3.0]})
    write_csv(tmp_path / "d" / "t.csv", frame)
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "d" / "t.csv"), frame)
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == ["doc.json", "t.csv"]
