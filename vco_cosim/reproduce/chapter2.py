"""Chapter 2 reproductions: the VCO's transfer function (Fig. 2.4)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from vco_cosim.reproduce import Reproduction, reproduction
from vco_cosim.vco.model import resonance_frequencies_hz
from vco_cosim.vco.params import ActuatorParams, VCOParams

#: Fig. 2.4: |T_xvx1| ~ 1 between f1 ~ 20.6 Hz and f2 ~ 4.03e4 Hz (Tables 2.1, 2.2).
THESIS_F1_HZ, THESIS_F2_HZ = 20.6, 4.03e4


@reproduction("fig2.4", "resonances of |T_xvx1| (2.5) for Tables 2.1 and 2.2")
def fig2_4(out_dir: Path, options: dict[str, Any]) -> Reproduction:
    from vco_cosim.commands.vco_check import plot_txvx1

    actuator, vco = ActuatorParams(), VCOParams()
    f1, f2 = resonance_frequencies_hz(actuator, vco)
    rows = [
        {"quantity": "f1", "thesis": THESIS_F1_HZ, "ours": f1, "unit": "Hz"},
        {"quantity": "f2", "thesis": THESIS_F2_HZ, "ours": f2, "unit": "Hz"},
    ]
    for row in rows:
        row["deviation_pct"] = 100.0 * (row["ours"] - row["thesis"]) / row["thesis"]
    figure = plot_txvx1(actuator, vco, (50.0, 1000.0), out_dir / "fig2_4.png")
    return Reproduction("fig2.4", "resonances of |T_xvx1|", rows, [figure])
