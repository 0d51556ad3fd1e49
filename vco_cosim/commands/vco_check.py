"""`vco-cosim vco-check`: the VCO design checks (2.13)-(2.20) and a Bode plot of T_xvx1 (2.5).

The plot is written to exactly the ``--out`` name (a ``.png`` file; a folder is refused with
a suggested name in it), marked by a PNG tEXt chunk so that a later run may replace it.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from vco_cosim.commands._common import add_overwrite_arguments, overwrite_allowed
from vco_cosim.outputs import output_file, png_metadata
from vco_cosim.vco.checks import VCOCheck, check_vco
from vco_cosim.vco.model import natural_frequencies, resonance_frequencies_hz, txvx1
from vco_cosim.vco.params import ActuatorParams, VCOParams

NAME = "vco-check"
HELP = "check a VCO against the controlled band ((2.17)-(2.20)) and plot T_xvx1 (2.5)"
EXIT_VIOLATED = 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    a, v = ActuatorParams(), VCOParams()
    parser.add_argument(
        "--band",
        nargs=2,
        type=float,
        default=(50.0, 1000.0),
        metavar=("LOW", "HIGH"),
        help="controlled band [Hz] (default 50 1000)",
    )
    parser.add_argument("--mv", type=float, default=v.mv, help=f"VCO mass [kg] ({v.mv:g})")
    parser.add_argument("--kv", type=float, default=v.kv, help=f"VCO stiffness [N/m] ({v.kv:g})")
    parser.add_argument("--cv", type=float, default=v.cv, help=f"VCO damping [Ns/m] ({v.cv:g})")
    parser.add_argument("--m0", type=float, default=a.m0, help=f"actuator mass [kg] ({a.m0:g})")
    parser.add_argument("--k0", type=float, default=a.k0, help=f"actuator stiffness ({a.k0:g})")
    parser.add_argument("--c0", type=float, default=a.c0, help=f"actuator damping ({a.c0:g})")
    parser.add_argument("--out", default="out/vco_check.png", help="Bode plot of T_xvx1 (.png)")
    add_overwrite_arguments(parser)


def format_check(check: VCOCheck, actuator: ActuatorParams, vco: VCOParams) -> str:
    om1, om2 = natural_frequencies(actuator, vco)
    f1, f2 = resonance_frequencies_hz(actuator, vco)
    lines = [
        f"actuator  m0 = {actuator.m0:g} kg, k0 = {actuator.k0:g} N/m, c0 = {actuator.c0:g} Ns/m",
        f"VCO       mv = {vco.mv:g} kg, kv = {vco.kv:g} N/m, cv = {vco.cv:g} Ns/m",
        f"band      {check.band_hz[0]:g} - {check.band_hz[1]:g} Hz",
        f"Omega_1 = {om1 / (2 * math.pi):.4g} Hz, Omega_2 = {om2 / (2 * math.pi):.4g} Hz"
        f" (2.15)-(2.16); |T_xvx1| peaks at {f1:.4g} Hz and {f2:.4g} Hz",
        "",
    ]
    for c in check.conditions:
        lines.append(f"  [{'ok' if c.passed else 'FAIL'}] {c.name:<5} {c.reason}")
    lines.append("")
    lines.append("VCO is suitable for the band" if check.passed else "VCO VIOLATES the band")
    return "\n".join(lines)


def plot_txvx1(
    actuator: ActuatorParams,
    vco: VCOParams,
    band: tuple[float, float],
    path: Path,
    metadata: dict[str, str] | None = None,
) -> Path:
    """Bode plot of T_xvx1 (2.5) with the band shaded (like Fig. 2.4), as PNG at ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    f = np.geomspace(1.0, 1e6, 4000)
    t = txvx1(f, actuator, vco)
    fig = Figure(figsize=(8, 6))
    FigureCanvasAgg(fig)
    ax_mag, ax_ph = fig.subplots(2, 1, sharex=True)
    ax_mag.semilogx(f, 20 * np.log10(np.abs(t)))
    ax_ph.semilogx(f, np.degrees(np.unwrap(np.angle(t))))
    for ax, label in ((ax_mag, "|T_xvx1| [dB]"), (ax_ph, "phase [deg]")):
        ax.axvspan(*band, color="tab:green", alpha=0.12, label="controlled band")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.4)
    ax_mag.legend(loc="lower left")
    ax_ph.set_xlabel("frequency [Hz]")
    ax_mag.set_title(f"T_xvx1 (2.5): mv = {vco.mv:g} kg, kv = {vco.kv:g} N/m")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", dpi=110, metadata=metadata)
    return path


def run(args: argparse.Namespace) -> int:
    actuator = ActuatorParams(m0=args.m0, k0=args.k0, c0=args.c0)
    vco = VCOParams(mv=args.mv, kv=args.kv, cv=args.cv)
    band = (float(args.band[0]), float(args.band[1]))
    safe = {"overwrite": overwrite_allowed(args), "example": "vco_check.png"}
    with output_file(args.out, suffixes=(".png",), **safe) as tmp:
        check = check_vco(actuator, vco, band)
        print(format_check(check, actuator, vco))
        plot_txvx1(actuator, vco, band, tmp, metadata=png_metadata(NAME))
    print(f"written: {args.out}")
    return 0 if check.passed else EXIT_VIOLATED
