"""Quick variant of Table 5.3: every structure and controller, finite sums."""

from __future__ import annotations

import math

import pytest

from vco_cosim.reproduce import run_reproduction
from vco_cosim.reproduce.chapter5 import CONTROLLERS, PRESETS


def test_table_5_3_quick(tmp_path):
    rep = run_reproduction("table5.3", tmp_path, {"quick": True})
    rows = [r for r in rep.rows if r["controller"] in CONTROLLERS]
    for noise in ("none", "20 dB SNR"):
        got = {(r["structure"], r["controller"]) for r in rows if r["sensor_noise"] == noise}
        assert got == {(s, c) for s in PRESETS for c in CONTROLLERS}
    for r in rep.rows:
        assert {"structure", "controller", "thesis", "ours", "unit", "sem"} <= set(r)
        assert math.isfinite(r["ours"]) and math.isfinite(r["sem"])
    assert all(p.is_file() for p in rep.figures)


def test_calibration_gives_the_thesis_uncontrolled_sum():
    from vco_cosim.reproduce.chapter5 import (
        THESIS_53,
        calibrate,
        config,
        controllers,
        filtered_variance,
    )  # fmt: skip
    from vco_cosim.tuning.linear_rig import LinearRig

    scale, rms_c = calibrate("S1", 60.0, THESIS_53["S1"][0])
    lin = LinearRig.from_config(config("S1", 60.0))
    assert 60.0 * scale**2 * filtered_variance(lin, None) == pytest.approx(4762.1, rel=1e-9)
    assert rms_c**2 < filtered_variance(lin, None)  # the LQR damps the band-limited response
    del controllers


def only_controllers(monkeypatch, *names: str) -> None:
    """Table 5.3 narrowed to VCO-LQR-C and the adaptive ``names``: each trial runs just them
    (every controller's run is independent of the others': its own fresh controller on the
    trial's disturbance), so their rows are those of the full table; no uncontrolled run,
    so none to share between the tables with and without sensor noise."""
    from vco_cosim.reproduce import chapter5

    monkeypatch.setattr(chapter5, "CONTROLLERS", ("VCO-LQR-C", *names))
    monkeypatch.setattr(chapter5, "ADAPTIVE", names)
    monkeypatch.setattr(chapter5, "_fill_none", lambda results, clean: None)


def test_narrowed_table_gives_the_rows_of_the_full_one(monkeypatch):
    """The premise of only_controllers, on short runs of an LTI and an FMU structure."""
    from vco_cosim.reproduce.chapter5 import TUNED_LABEL, ratio_label, run_tables

    opts = {"structures": ["S1", "S2"], "trials": 2, "duration": 0.2, "workers": 1}
    full = [rows for rows, _ in run_tables(opts, (None, 20.0))]
    only_controllers(monkeypatch, TUNED_LABEL)
    narrow = [rows for rows, _ in run_tables(opts, (None, 20.0))]
    kept = {"VCO-LQR-C", TUNED_LABEL, ratio_label(TUNED_LABEL)}
    for mine, theirs in zip(narrow, full, strict=True):
        assert len(mine) == 6 and mine == [r for r in theirs if r["controller"] in kept]


@pytest.mark.slow
def test_adaptive_beats_conventional_on_s1_and_s5(monkeypatch):
    """6 trials x 60 s: VCO-LQR-A (Table 5.1) below VCO-LQR-C by more than the paired
    standard error (measured with 10 trials: S1 -2.4 ± 0.7 %, S5 -3.4 ± 0.2 %; the thesis:
    -21 %, -16 %).  No uncontrolled runs (not compared)."""
    from vco_cosim.reproduce.chapter5 import ADAPTIVE, run_table

    only_controllers(monkeypatch, *ADAPTIVE)
    rows, _ = run_table({"structures": ["S1", "S5"], "trials": 6, "workers": 2}, None)
    paired = [r for r in rows if r["controller"].startswith("A/C - 1 (paired")]
    assert len(paired) == 4
    for r in paired:
        assert r["ours"] < -r["sem"], r


@pytest.mark.slow
def test_tuned_adaptive_is_ten_percent_below_conventional_on_s1_to_s3(monkeypatch):
    """4 trials x 60 s: VCO-LQR-A with c = 0.3 and the loss-normalised a = 0.04 at least
    10 % below VCO-LQR-C on S1-S3 (measured: -21.5, -22.7, -17.6 %; thesis -21.5, -19.7,
    -17.1 %), by more than the paired standard error.  Only the two controllers compared
    are run."""
    from vco_cosim.reproduce.chapter5 import TUNED_LABEL, ratio_label, run_table

    only_controllers(monkeypatch, TUNED_LABEL)
    rows, _ = run_table({"structures": ["S1", "S2", "S3"], "trials": 4, "workers": 2}, None)
    tuned = [r for r in rows if r["controller"] == ratio_label(TUNED_LABEL)]
    assert [r["structure"] for r in tuned] == ["S1", "S2", "S3"]
    for r in tuned:
        assert r["ours"] <= -0.10 and r["ours"] < -r["sem"], r


@pytest.mark.slow
def test_adaptive_still_beats_conventional_with_20_db_sensor_noise(monkeypatch):
    """S1, 4 trials x 60 s, 20 dB SNR on the measured acceleration: both VCO-LQR-A
    variants below VCO-LQR-C on the true acceleration (no uncontrolled runs)."""
    from vco_cosim.reproduce.chapter5 import ADAPTIVE, run_table

    only_controllers(monkeypatch, *ADAPTIVE)
    rows, _ = run_table({"structures": ["S1"], "trials": 4, "noise_trials": 4, "workers": 2}, 20.0)
    paired = [r for r in rows if r["controller"].startswith("A/C - 1 (paired")]
    assert len(paired) == 2 and all(r["sensor_noise"] == "20 dB SNR" for r in paired)
    for r in paired:
        assert r["ours"] < -r["sem"], r


@pytest.mark.parametrize("label", ["S1", "S2"])  # the linear rig loop, the FMU master
def test_none_true_acceleration_does_not_depend_on_the_sensor_noise(label):
    """Why the table with sensor noise reuses the uncontrolled runs of the table without:
    the same disturbance record, and no controller to see the noise."""
    import numpy as np

    from vco_cosim.reproduce.chapter5 import H, _Case, band_limited

    case = _Case.get(label, 0.1)
    dist = 3.0 * band_limited(int(round(0.1 / H)), 2)
    clean = np.asarray(case.run(None, dist, 2, 0.0)["acceleration_true"])
    noisy = case.run(None, dist, 2, 0.5)
    np.testing.assert_array_equal(np.asarray(noisy["acceleration_true"]), clean)
    if label == "S2":  # the noise does reach the measured signal
        assert np.max(np.abs(np.asarray(noisy["acceleration"]) - clean)) > 0.1


def test_noisy_table_takes_the_uncontrolled_trials_of_the_clean_one():
    from vco_cosim.reproduce.chapter5 import run_table, run_tables

    opts = {"structures": ["S1"], "trials": 2, "noise_trials": 3, "duration": 0.2, "workers": 1}
    (clean, _), (noisy, _) = run_tables(opts, (None, 20.0))
    alone, _ = run_table(opts, 20.0)  # no clean table: "none" runs with the noise
    none = [[r for r in rows if r["controller"] == "none"][0] for rows in (clean, noisy, alone)]
    assert none[1]["trials"] == 3 and none[1]["ours"] == pytest.approx(none[2]["ours"], rel=1e-14)
    rest = [(r["controller"], r["ours"]) for r in noisy if r["controller"] != "none"]
    assert rest == [(r["controller"], r["ours"]) for r in alone if r["controller"] != "none"]


@pytest.mark.slow
def test_pool_gives_the_rows_of_one_process():
    """Longest jobs first in two processes, gathered in the jobs' order: the same table."""
    from vco_cosim.reproduce.chapter5 import run_tables

    opts = {"structures": ["S1", "S3"], "trials": 2, "duration": 0.2}
    one = run_tables({**opts, "workers": 1}, (None, 20.0))
    two = run_tables({**opts, "workers": 2}, (None, 20.0))
    assert [t[0] for t in one] == [t[0] for t in two]


def test_reseeded_controllers_are_the_designs_of_that_seed():
    import numpy as np

    from vco_cosim.control.design import design_controller
    from vco_cosim.reproduce.chapter5 import ADAPTIVE_TUNED, TUNED_LABEL, H, controllers

    got = controllers(7)
    ref = design_controller("adaptive-lqr", {**ADAPTIVE_TUNED, "seed": 7}, H)
    mine = got[TUNED_LABEL]
    assert mine.tuning == ref.tuning and mine.meta == ref.meta
    np.testing.assert_array_equal(mine.linear_matrices()[0], ref.linear_matrices()[0])
    assert got["VCO-LQR-A"].tuning.seed == 7 and got["VCO-LQR-A"].tuning.c == 0.06
    assert controllers(7)["VCO-LQR-C"] is not got["VCO-LQR-C"]  # fresh objects per trial
