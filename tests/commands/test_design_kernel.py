"""`vco-cosim design` of the kinds that are not state-space blocks: smc and adaptive-lqr."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vco_cosim.cli import main
from vco_cosim.control.cexport import VERSION

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _with_kind(tmp_path: Path, kind: str) -> Path:
    """examples/rco_lqr.toml with its controller replaced by ``kind`` (defaults)."""
    text = (EXAMPLES / "rco_lqr.toml").read_text()
    head = text.split("[controller]")[0]
    cfg = tmp_path / f"{kind}.toml"
    cfg.write_text(f'{head}[controller]\nkind = "{kind}"\n')
    return cfg


@pytest.mark.parametrize("kind", ["smc", "adaptive-lqr"])
def test_design_writes_the_kernel_params_with_their_version(tmp_path, kind, capsys):
    out = tmp_path / "controller.json"
    assert main(["design", str(_with_kind(tmp_path, kind)), "--out", str(out)]) == 0
    assert "order" not in capsys.readouterr().out  # no state-space order to report
    doc = json.loads(out.read_text())
    assert doc["kind"] == kind and "A" not in doc
    kernel = doc["kernel"]
    assert kernel["version"] == VERSION
    params = kernel["params"]
    assert params[0] == VERSION and params[2] == doc["sample_time"]
    assert all(isinstance(v, float) for v in params)
    assert doc["design"]["written_by"]
