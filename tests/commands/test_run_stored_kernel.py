"""`vco-cosim run --controller` with an smc / adaptive-lqr controller.json (kernel params)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vco_cosim.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _config(tmp_path: Path, kind: str) -> Path:
    """examples/rco_lqr.toml, 0.5 s, with its controller replaced by ``kind``."""
    head = (EXAMPLES / "rco_lqr.toml").read_text().split("[controller]")[0]
    head = head.replace("duration = 2.0", "duration = 0.5")
    cfg = tmp_path / f"{kind}.toml"
    extra = "m = 500\n" if kind == "adaptive-lqr" else ""
    cfg.write_text(f'{head}[controller]\nkind = "{kind}"\n{extra}')
    return cfg


def _columns(folder: Path) -> dict[str, np.ndarray]:
    lines = (folder / "timeseries.csv").read_text().splitlines()
    names = lines[0].split(",")
    values = np.array([[float(v) for v in row.split(",")] for row in lines[1:]])
    return {name: values[:, i] for i, name in enumerate(names)}


@pytest.mark.parametrize("kind", ["smc", "adaptive-lqr"])
def test_run_with_a_stored_kernel_law_equals_the_designed_run(fmus, tmp_path, kind) -> None:
    cfg = _config(tmp_path, kind)
    stored = tmp_path / "controller.json"
    assert main(["design", str(cfg), "--out", str(stored)]) == 0
    common = ["--no-plots"]
    assert main(["run", str(cfg), "--out", str(tmp_path / "designed"), *common]) == 0
    args = ["run", str(cfg), "--controller", str(stored), "--out", str(tmp_path / "stored")]
    assert main([*args, *common]) == 0
    designed, ran = _columns(tmp_path / "designed"), _columns(tmp_path / "stored")
    for name, column in designed.items():  # the kernel is the block to 1e-12 (issue 12)
        scale = max(np.max(np.abs(column)), 1e-300)
        assert np.max(np.abs(ran[name] - column)) <= 1e-12 * scale, name
    summary = json.loads((tmp_path / "stored" / "summary.json").read_text())
    assert summary["stable"] is True and summary["controller_kind"] == kind
