"""µs per coupled step of the bench rig (RCO + proof-mass actuator, LQR + Kalman, 20 kHz)
with the library FMUs (exact stepping) vs the same FMUs built with RK4 substeps, in one run.

    python scripts/bench_stepping.py [duration_s] [repeat]

The RK4 variant comes from vco_cosim.fmu.build.library_variant_dir("rk4") (built into the
user cache on first use). Each variant: best of ``repeat`` runs of the compiled loop.
"""

from __future__ import annotations

import json
import sys

from vco_cosim.commands.bench import bench_config
from vco_cosim.cosim import fastpath
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.master import simulate
from vco_cosim.cosim.rig import build_rig
from vco_cosim.cosim.runner import design_from_config
from vco_cosim.fmu.build import library_variant_dir
from vco_cosim.paths import fmus_dir

#: the rco preset's parameters (Table 4.1)
RCO = {"m": 1.2, "k": 1.0e6, "c": 10.95}


def variant_config(duration: float, folder: str) -> RigConfig:
    """The bench rig with its structure and actuator FMUs taken from ``folder``."""
    base = bench_config(duration)
    data = {
        "simulation": {"step": base.step, "duration": duration, "seed": 1},
        "structure": {
            "fmu": f"{folder}/sdof.fmu",
            "parameters": {"m": 1.2, "k": 1.0e6, "c": 10.95},
        },
        "actuator": {"fmu": f"{folder}/actuator.fmu"},
        "disturbance": {"kind": "white-noise", "variance": 1.0},
        "controller": {"kind": "lqr", "Q": [1.0, 1.0, 1.5, 1.0], "R": 1e-4},
    }
    return RigConfig.from_dict(data, source="bench_stepping")


def us_per_step(cfg: RigConfig, repeat: int) -> float:
    """Best wall time of the compiled loop per coupled step [µs]."""
    with build_rig(cfg) as rig:
        ctrl = design_from_config(cfg, rig)
        best = min(simulate(rig, ctrl).wall_time_s for _ in range(repeat))
    return 1e6 * best / cfg.n_steps


def main() -> None:
    duration = float(sys.argv[1]) if len(sys.argv) > 1 else 2.0
    repeat = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    fastpath.load_library()
    folders = {"exact": str(fmus_dir()), "rk4": str(library_variant_dir("rk4"))}
    out = {name: us_per_step(variant_config(duration, f), repeat) for name, f in folders.items()}
    out["rk4_over_exact"] = out["rk4"] / out["exact"]
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
