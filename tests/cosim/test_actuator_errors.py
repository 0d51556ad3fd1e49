"""Actuator errors: fractions in a config, percent on `robustness`, one range for both.

``stiffness_error = 50`` (meant as 50 %) was accepted as +5000 %. A config's ErK/ErC are
fractions with |error| < 1 (at -1 the physical k0 or c0 vanishes; +1 is refused as a
likely unit mistake), ``robustness --erk/--erc`` take percent in (-100, 100); every
message says the unit.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from vco_cosim.cli import main
from vco_cosim.commands.robustness import fractions
from vco_cosim.cosim.config import RigConfig, actuator_error_problem
from vco_cosim.errors import ConfigError


def parse(**actuator: float) -> RigConfig:
    doc = {"structure": {"preset": "rco"}, "actuator": {"preset": "proof-mass", **actuator}}
    return RigConfig.from_dict(doc, source="rig.toml")


@pytest.mark.parametrize(
    ("key", "value", "needles"),
    [
        ("stiffness_error", 50, ("50 is +5000 %", "is a fraction: did you mean 0.5 (50 %)?")),
        ("damping_error", 50.0, ("50 is +5000 %", "did you mean 0.5 (50 %)?")),
        ("stiffness_error", 1.0, ("1 is +100 %", "did you mean 0.01 (1 %)?", "must be < 1")),
        ("stiffness_error", -1, ("-1 (-100 %) makes the physical k0 <= 0",)),
        ("damping_error", -1.5, ("-1.5 (-150 %) makes the physical c0 <= 0",)),
        ("stiffness_error", 12.5, ("did you mean 0.125 (12.5 %)?",)),
    ],
)
def test_config_refuses_an_error_of_magnitude_one_or_more(key, value, needles) -> None:
    with pytest.raises(ConfigError) as info:
        parse(**{key: value})
    message = str(info.value)
    assert message.startswith(f"rig.toml: [actuator] {key}: ")
    for needle in needles:
        assert needle in message
    assert "np.float64" not in message


@pytest.mark.parametrize("value", [-0.99, -0.5, 0.0, 0.25, 0.99])
def test_config_accepts_fractions_inside_the_range(value: float) -> None:
    cfg = parse(stiffness_error=value, damping_error=-value)
    assert (cfg.actuator.stiffness_error, cfg.actuator.damping_error) == (value, -value)
    assert actuator_error_problem(value, "stiffness_error", "k0") == ""


def test_robustness_percent_is_the_same_range_in_percent() -> None:
    assert fractions("--erk", [-50.0, 0.0, 99.0], "k0") == [-0.5, 0.0, 0.99]
    with pytest.raises(ConfigError, match=r"--erk 100: \+100 % is 2 times the nominal k0"):
        fractions("--erk", [0.0, 100.0], "k0")
    with pytest.raises(ConfigError, match=r"--erc -100: -100 % makes the physical c0 <= 0"):
        fractions("--erc", [-100.0], "c0")
    with pytest.raises(ConfigError, match="--erc nan: must be a finite percentage"):
        fractions("--erc", [float("nan")], "c0")


def test_robustness_refuses_before_reading_the_config(tmp_path: Path, capsys) -> None:
    argv = ["robustness", str(tmp_path / "none.toml"), "--erk", "150", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--erk 150" in err[0] and "in percent" in err[0]


def test_help_says_the_units(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["robustness", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "ErK in percent (-50 = -50 %)" in text and "ErC in percent" in text
