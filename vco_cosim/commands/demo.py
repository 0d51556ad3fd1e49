"""The main job on built-in defaults (what `vco-cosim` with no arguments runs).

The RCO rig (Table 4.1 + the proof-mass actuator of Table 2.1) with the VCO-based LQR of
the thesis (LQR-Manual, section 4.7.1: Q = diag{1, 1, 1.5, 1}, R = 1e-4) and its Kalman
filter, under unit-variance white noise at 20 kHz: the open- and closed-loop FRF (exact
sampled-data, and the H1 estimate from the two co-simulation runs), the peak table, and
the plots in ``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from vco_cosim.analysis.peaks import peak_table
from vco_cosim.analysis.study import frf_study
from vco_cosim.commands._common import add_overwrite_arguments, config_inputs, overwrite_allowed
from vco_cosim.commands.frf import format_peaks, write_study
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.isolation import call_isolated
from vco_cosim.outputs import output_folder

NAME = "demo"
HELP = "the main job on built-in defaults: LQR-Manual on the RCO rig under white noise"

#: Thesis Table 4.4: LQR-Manual on the RCO, reduction at the 146 Hz peak.
THESIS_RCO_REDUCTION_DB = -22.33

DEMO_CONFIG: dict[str, Any] = {
    "simulation": {"step": 5e-5, "duration": 20.0, "seed": 1},
    "structure": {"preset": "rco"},
    "actuator": {"preset": "proof-mass"},
    "disturbance": {"kind": "white-noise", "variance": 1.0},
    "controller": {"kind": "lqr", "Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4},
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    parser.add_argument("--duration", type=float, default=20.0, help="noise run length [s]")
    add_overwrite_arguments(parser)


def run(args: argparse.Namespace) -> int:
    doc = {**DEMO_CONFIG, "simulation": {**DEMO_CONFIG["simulation"], "duration": args.duration}}
    cfg = RigConfig.from_dict(doc, source="built-in demo")
    inputs = config_inputs(cfg, None)
    with output_folder(args.out, NAME, inputs=inputs, overwrite=overwrite_allowed(args)) as tmp:
        print("RCO (Table 4.1) + proof-mass actuator (Table 2.1), LQR-Manual (Q = diag{1,1,1.5,1},")
        print(f"R = 1e-4) with Kalman filter, white noise, {args.duration:g} s at 20 kHz")
        study = call_isolated(frf_study, cfg, "auto", simulate_too=True)
        write_study(study, tmp, "RCO, LQR-Manual")
    print("\nexact sampled-data FRF of the linearised FMUs:")
    print(format_peaks(study.peaks))
    est = study.estimate
    h1 = peak_table(est["freq_hz"], est["open_db"], est["closed_db"], *cfg.band)
    print(f"\nH1 estimate from the two co-simulation runs ({args.duration:g} s each):")
    print(format_peaks(h1))
    for name, res in study.runs.items():
        print(
            f"{name:>6} loop: {res.steps} steps in {res.wall_time_s:.2f} s"
            f" (real-time factor {res.steps * cfg.step / res.wall_time_s:.1f})"
        )
    print(f"\nthesis (Table 4.4): {THESIS_RCO_REDUCTION_DB} dB at the 146 Hz peak")
    print(f"written: {args.out}/frf.csv, peaks.csv, frf_estimate.csv, frf.png")
    return 0
