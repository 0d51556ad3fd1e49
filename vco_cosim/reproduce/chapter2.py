"""Chapter 2 reproductions: the VCO's transfer function (Fig. 2.4)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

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


#: Table 2.4 (experiment): structure -> [(peak Hz, reduction dB)] at the major peaks.
#: Structure#3's first peak is printed as 190 Hz in Table 2.4; Table 4.7 gives 97 Hz.
THESIS_TABLE_2_4 = {
    "#1": [(114.0, -16.1), (257.0, -12.6)],
    "#2": [(105.0, -10.9), (225.0, -9.6)],
    "#3": [(97.0, -11.2), (215.0, -17.2)],
    "#4": [(224.0, -21.2), (None, None)],
}
PLATE_PRESETS = {"#1": "plate1", "#2": "plate2", "#3": "plate3", "#4": "plate4"}


def _plate_config(preset: str) -> Any:
    from vco_cosim.cosim.config import RigConfig

    doc = {
        "simulation": {"step": 5e-5, "duration": 2.0, "seed": 1},
        "structure": {"preset": preset},
        "actuator": {"preset": "proof-mass"},
        "disturbance": {"kind": "white-noise", "variance": 1.0},
        "controller": {"kind": "h2hinf"},
    }
    return RigConfig.from_dict(doc, source=f"plates/{preset}")


def _amplification_rows(label: str, preset: str, study: Any) -> list[dict[str, Any]]:
    """The largest closed - open level [dB] at a closed-loop peak, and anywhere, in 50-1000 Hz.

    A closed-loop resonance that moves a little in frequency leaves its open-loop flank
    above the open-loop curve; the peak-based figure is what "amplifies a peak" means.
    """
    from vco_cosim.analysis.peaks import find_peaks_db

    f, open_db, closed_db = study.freq_hz, study.open_db, study.closed_db
    at_peaks = [
        (p.freq_hz, p.mag_db - float(np.interp(p.freq_hz, f, open_db)))
        for p in find_peaks_db(f, closed_db, 50.0, 1000.0, prominence_db=1.0)
    ]
    band = (f >= 50.0) & (f <= 1000.0)
    gain = closed_db[band] - open_db[band]
    anywhere = (float(f[band][int(np.argmax(gain))]), float(np.max(gain)))
    rows = []
    for quantity, (at_hz, value) in (
        ("max amplification at a closed-loop peak", max(at_peaks, key=lambda x: x[1])),
        ("max amplification anywhere 50-1000 Hz", anywhere),
    ):
        rows.append(
            {
                "structure": label,
                "preset": preset,
                "peak_hz": None,
                "quantity": quantity,
                "at_hz": round(at_hz, 1),
                "thesis": None,
                "ours": value,
                "unit": "dB",
            }
        )
    return rows


@reproduction("plates", "one mixed H2/Hinf controller on the plate models #1-#4 (Table 2.4)")
def plates(out_dir: Path, options: dict[str, Any]) -> Reproduction:
    from vco_cosim.analysis.study import frf_study
    from vco_cosim.report.plots import plot_frf

    rows, figures, notes = [], [], []
    for label, preset in PLATE_PRESETS.items():
        study = frf_study(_plate_config(preset), "exact", simulate_too=False)
        peaks = study.peaks
        first_two = list(peaks.itertuples())[:2]
        for (thesis_hz, thesis_db), peak in zip(THESIS_TABLE_2_4[label], first_two, strict=True):
            rows.append(
                {
                    "structure": label,
                    "preset": preset,
                    "peak_hz": round(float(peak.peak_hz), 1),
                    "thesis_peak_hz": thesis_hz,
                    "thesis": thesis_db,
                    "ours": float(peak.reduction_db),
                    "unit": "dB",
                }
            )
        worst = float(peaks.reduction_db.max()) if len(peaks) else float("nan")
        notes.append(f"{label}: largest change at any open-loop peak in the band {worst:+.2f} dB")
        rows.extend(_amplification_rows(label, preset, study))
        figures.append(
            plot_frf(
                study.freq_hz,
                study.open_db,
                study.closed_db,
                out_dir / f"plates_{preset}.png",
                peaks=peaks,
                title=f"Structure{label} ({preset}), mixed H2/Hinf",
            )
        )
    return Reproduction("plates", "mixed H2/Hinf on the plates", rows, figures, notes)
