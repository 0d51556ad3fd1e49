"""Heat map of a robustness map: ErK (rows) x ErC (columns), one panel per open-loop peak.

Each cell is annotated with its reduction in dB; unstable cells are grey, hatched and
labelled "unstable". Written atomically (temporary file + rename), Agg canvas only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from vco_cosim.analysis.robustness import RobustnessMap
from vco_cosim.report.plots import save_png


def _pivot(table: pd.DataFrame, column: str) -> tuple[np.ndarray, list, list]:
    grid = table.pivot(index="erk_pct", columns="erc_pct", values=column)
    return grid.to_numpy(dtype=float), list(grid.index), list(grid.columns)


def _panel(ax, table: pd.DataFrame, column: str, title: str) -> None:
    values, erk, erc = _pivot(table, column)
    stable, _, _ = _pivot(table.assign(_s=table["stable"].astype(float)), "_s")
    masked = np.ma.masked_where(stable < 0.5, values)
    finite = values[np.isfinite(values) & (stable > 0.5)]
    vmin, vmax = (finite.min(), finite.max()) if finite.size else (-1.0, 0.0)
    digits = 1 if vmax - vmin >= 0.5 else 2
    if vmax - vmin < 1e-9:
        vmin, vmax = vmin - 0.5, vmax + 0.5
    image = ax.imshow(masked, origin="lower", aspect="auto", cmap="viridis_r", vmin=vmin, vmax=vmax)
    bad = np.ma.masked_where(stable >= 0.5, np.ones_like(values))
    ax.imshow(bad, origin="lower", aspect="auto", cmap=ListedColormap(["0.75"]))
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            if stable[i, j] < 0.5:
                ax.add_patch(_hatch(j, i))
                label, color = "unstable", "black"
            else:
                label = "n/a" if not np.isfinite(values[i, j]) else f"{values[i, j]:.{digits}f}"
                color = "white" if values[i, j] > 0.5 * (vmin + vmax) else "black"
            ax.text(j, i, label, ha="center", va="center", fontsize=8, color=color)
    ax.set_xticks(range(len(erc)), [f"{v:g}" for v in erc])
    ax.set_yticks(range(len(erk)), [f"{v:g}" for v in erk])
    ax.set_xlabel("ErC [%]")
    ax.set_ylabel("ErK [%]")
    ax.set_title(title, fontsize=9)
    ax.figure.colorbar(image, ax=ax, label="reduction [dB]")


def _hatch(x: float, y: float):
    from matplotlib.patches import Rectangle

    return Rectangle((x - 0.5, y - 0.5), 1, 1, fill=False, hatch="///", lw=0, color="0.4")


def plot_robustness_map(rmap: RobustnessMap, path: str | Path, title: str = "") -> Path:
    """Write the heat map PNG of ``rmap`` to ``path`` (atomically)."""
    columns = rmap.reduction_columns()
    table = rmap.table
    if not columns:  # no open-loop peak in the band: show the spectral radius
        table = table.assign(**{"reduction_db@none": table["spectral_radius"]})
        columns = ["reduction_db@none"]
    fig = Figure(figsize=(4.8 * len(columns) + 0.6, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    for k, column in enumerate(columns):
        ax = fig.add_subplot(1, len(columns), k + 1)
        peak = column.split("@", 1)[1]
        _panel(ax, table, column, f"{peak} peak ({rmap.method})")
    fig.suptitle(title or f"Robustness map: {rmap.controller_kind}", fontsize=10)
    return save_png(fig, Path(path))
