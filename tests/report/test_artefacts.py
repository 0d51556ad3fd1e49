"""`vco-cosim report --results DIR` lists the exported artefacts of DIR with their SHA-256."""

from __future__ import annotations

import hashlib
import json

from vco_cosim.cli import main
from vco_cosim.control.base import DiscreteStateSpaceController, save_controller
from vco_cosim.report.artefacts import artefact_frame


def _controller(tmp_path):
    ctl = DiscreteStateSpaceController([[0.5]], [[1.0]], [[0.2]], [[0.1]], 5e-5, {}, "lqr")
    path = save_controller(ctl, tmp_path / "controller.json")
    doc = json.loads(path.read_text())
    doc["design"] = {}
    path.write_text(json.dumps(doc))
    return path


def test_the_report_lists_fmu_and_c_files_with_their_sha256(tmp_path):
    ctl = _controller(tmp_path)
    bundle = tmp_path / "bundle"
    bundle.mkdir()
    fmu = bundle / "ctl.fmu"
    assert main(["export", str(ctl), "--fmu", str(fmu)]) == 0
    assert main(["export", str(ctl), "--c", str(bundle / "c")]) == 0
    frame = artefact_frame(bundle)
    assert list(frame.file) == ["ctl.fmu", "c/vco_ctl.c", "c/vco_ctl.h", "c/vco_ctl_params.c",
                                "c/vco_ctl_test.c"]  # fmt: skip
    assert frame.kind[0] == "FMU (FMI 2.0)"
    assert frame.sha256[0] == hashlib.sha256(fmu.read_bytes()).hexdigest()
    out = tmp_path / "report.md"
    assert main(["report", str(ctl), "--out", str(out), "--results", str(bundle)]) == 0
    assert frame.sha256[2] in out.read_text()


def test_a_folder_without_artefacts_or_results_is_refused(tmp_path, capsys):
    ctl = _controller(tmp_path)
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "report.md"
    assert main(["report", str(ctl), "--out", str(out), "--results", str(empty)]) == 2
    assert "exported artefact" in capsys.readouterr().err
