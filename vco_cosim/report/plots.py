"""PNG plots of results: time series, frequency responses with peak reductions, index L.

Figures are built with matplotlib's object API on the Agg canvas (no pyplot state, no
display) and written atomically (temporary file + rename) so a failed run leaves no
half-written PNG. :func:`in_two_processes` renders independent figures on two cores.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from vco_cosim.atomic import atomic_path
from vco_cosim.metrics import index_times

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "in_two_processes",
    "merge_bins",
    "minmax_envelope",
    "plot_envelope",
    "plot_frf",
    "plot_index",
    "plot_timeseries",
]

#: time series longer than this many samples are drawn as a min/max envelope
ENVELOPE_COLUMNS = 2000
OPEN_STYLE = dict(color="tab:blue", lw=1.0)
CLOSED_STYLE = dict(color="tab:red", lw=1.0)


def save_png(fig: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Write ``fig`` as PNG to ``path`` atomically; returns the path."""
    FigureCanvasAgg(fig)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return Path(path)


def _style(ax: Axes, xlabel: str | None, ylabel: str) -> None:
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="major", alpha=0.5)
    ax.grid(True, which="minor", alpha=0.15)


def minmax_envelope(
    t: Any, y: Any, columns: int = ENVELOPE_COLUMNS
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre time, min, max) of ``y`` over ``columns`` equal runs of samples (NaN ignored).

    A series no longer than ``columns`` comes back as it is (min = max = y).
    """
    return merge_bins(t, y, y, columns)


def merge_bins(t: Any, lo: Any, hi: Any, columns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A min/max envelope (bin centres ``t``, ``lo``, ``hi``) merged into ``columns`` runs of
    neighbouring bins: each run's min of ``lo``, max of ``hi``, centre between its first and
    last bin (NaN ignored). One with no more than ``columns`` bins comes back as it is."""
    t, lo, hi = (np.asarray(a, float) for a in (t, lo, hi))
    if t.size <= columns:
        return t, lo, hi
    starts = -(-np.arange(columns) * t.size // columns)  # ceil(b n / columns)
    ends = np.append(starts[1:], t.size) - 1
    with np.errstate(invalid="ignore"):
        merged_lo, merged_hi = np.fmin.reduceat(lo, starts), np.fmax.reduceat(hi, starts)
    return 0.5 * (t[starts] + t[ends]), merged_lo, merged_hi


def plot_envelope(
    ax: Axes, t: Any, lo: Any, hi: Any, columns: int | None = None, **style: Any
) -> None:
    """Draw a min/max envelope as one line through (t_b, min_b), (t_b, max_b) per column:
    at a column per pixel this is what drawing every sample would show.

    ``columns``: merge the bins first down to this many (:func:`merge_bins`), e.g. the pixel
    columns of the axes: a finer envelope looks no different there, but Agg's time grows
    with the length of the zigzag line it strokes.
    """
    if columns is not None:
        t, lo, hi = merge_bins(t, lo, hi, columns)
    t, lo, hi = (np.asarray(a, float) for a in (t, lo, hi))
    if np.array_equal(lo, hi, equal_nan=True):
        ax.plot(t, lo, **style)
        return
    ax.plot(np.repeat(t, 2), np.column_stack([lo, hi]).ravel(), **style)


def _plot_series(ax: Axes, t: Any, y: Any, **style: Any) -> None:
    plot_envelope(ax, *minmax_envelope(t, y), **style)


def plot_timeseries(
    df: pd.DataFrame,
    path: str | Path,
    title: str = "",
    reference: pd.DataFrame | None = None,
    labels: tuple[str, str] = ("with control", "without control"),
) -> Path:
    """Measured acceleration [m/s^2] and control force [N] vs time [s].

    ``reference`` (e.g. the uncontrolled run) is drawn behind in the acceleration panel.
    Long records are drawn as their min/max envelope (:func:`minmax_envelope`).
    """
    for col in ("time", "acceleration", "control"):
        if col not in df.columns:
            raise KeyError(f"result table has no column {col!r}")
    fig = Figure(figsize=(9, 6), layout="constrained")
    ax_a, ax_u = fig.subplots(2, 1, sharex=True)
    if reference is not None:
        _plot_series(
            ax_a, reference["time"], reference["acceleration"], label=labels[1], **OPEN_STYLE
        )
    _plot_series(ax_a, df["time"], df["acceleration"], label=labels[0], **CLOSED_STYLE)
    _plot_series(
        ax_u, df["time"], df["control"], color="tab:green", lw=0.8, label="control force u"
    )
    _style(ax_a, None, "acceleration [m/s$^2$]")
    _style(ax_u, "time [s]", "control force [N]")
    ax_a.legend(loc="upper right")
    ax_u.legend(loc="upper right")
    if title:
        fig.suptitle(title)
    return save_png(fig, path)


def _peak_rows(peaks: Any) -> list[tuple[float, float, float | None]]:
    """(frequency, open level, closed level or None) from a peak_table or a list of Peak."""
    if peaks is None:
        return []
    pd = sys.modules.get("pandas")  # a peak_table DataFrame was made with it
    if pd is not None and isinstance(peaks, pd.DataFrame):
        return [(r.peak_hz, r.open_db, r.closed_db) for r in peaks.itertuples()]
    return [(p.freq_hz, p.mag_db, None) for p in peaks]


def _mark_peaks(ax: Axes, rows: Sequence[tuple[float, float, float | None]]) -> None:
    for f, open_db, closed_db in rows:
        ax.plot([f], [open_db], "v", color="tab:blue", ms=6)
        text = f"{f:.0f} Hz"
        if closed_db is not None and np.isfinite(closed_db):
            ax.plot([f], [closed_db], "^", color="tab:red", ms=6)
            ax.vlines(f, closed_db, open_db, colors="0.4", linestyles=":", lw=1.0)
            text += f"\n{closed_db - open_db:+.1f} dB"
        ax.annotate(text, (f, open_db), xytext=(6, 4), textcoords="offset points", fontsize=8)


def plot_frf(
    freq: Any,
    open_db: Any,
    closed_db: Any | None,
    path: str | Path,
    peaks: Any = None,
    title: str = "",
    open_phase_deg: Any | None = None,
    closed_phase_deg: Any | None = None,
    fmin: float = 10.0,
    fmax: float = 2000.0,
    labels: tuple[str, str] = ("without control", "with control"),
) -> Path:
    """Bode-style magnitude in dB re 1 (m/s^2)/N on a log axis, phase below if given.

    ``peaks``: a :func:`~vco_cosim.analysis.peaks.peak_table` DataFrame (marks each peak
    and its reduction) or a list of :class:`~vco_cosim.analysis.peaks.Peak`.
    """
    f = np.asarray(freq, float)
    with_phase = open_phase_deg is not None or closed_phase_deg is not None
    fig = Figure(figsize=(9, 7 if with_phase else 5), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True, height_ratios=[2, 1]) if with_phase else [fig.subplots()]
    ax = axes[0]
    ax.semilogx(f, open_db, label=labels[0], **OPEN_STYLE)
    if closed_db is not None:
        ax.semilogx(f, closed_db, label=labels[1], **CLOSED_STYLE)
    rows = _peak_rows(peaks)
    _mark_peaks(ax, rows)
    ax.set_xlim(fmin, fmax)
    if rows:  # headroom for the peak labels
        low, high = ax.get_ylim()
        ax.set_ylim(low, high + 0.12 * (high - low))
    _style(ax, None if with_phase else "frequency [Hz]", "magnitude [dB re 1 (m/s$^2$)/N]")
    ax.legend(loc="lower right")
    if with_phase:
        for phase, style in ((open_phase_deg, OPEN_STYLE), (closed_phase_deg, CLOSED_STYLE)):
            if phase is not None:
                axes[1].semilogx(f, phase, **style)
        axes[1].set_yticks(np.arange(-180, 181, 90))
        _style(axes[1], "frequency [Hz]", "phase [deg]")
    if title:
        ax.set_title(title)
    return save_png(fig, path)


def plot_index(
    L: Any,
    fs: float,
    n: int,
    path: str | Path,
    title: str = "",
    label: str = "L",
) -> Path:
    """Performance index L_i (3.57) vs time on a log axis; ``L`` may be a mapping
    label -> L array to compare runs (e.g. without control / with control)."""
    series = dict(L) if isinstance(L, Mapping) else {label: L}
    fig = Figure(figsize=(9, 4.5), layout="constrained")
    ax = fig.subplots()
    for name, values in series.items():
        values = np.asarray(values, float)
        ax.semilogy(index_times(values.size, fs, n), values, lw=1.0, label=name)
    _style(ax, "time [s]", f"index L [(m/s$^2$)$^2$ s] (n = {n})")
    ax.legend(loc="upper right")
    if title:
        ax.set_title(title)
    return save_png(fig, path)


def in_two_processes(jobs: Sequence[Callable[[], object]]) -> None:
    """Run ``jobs`` (each writes its own files, e.g. one figure), the first half in a forked
    child process while this one runs the rest: two cores render two figures at once.

    The outcome is that of running them in turn: a job the child could not finish (an
    exception, a signal) runs again here, so its error is raised here. The child is killed
    if this process stops waiting for it (an exception, Ctrl-C). Without ``os.fork``, or
    with other threads running (a fork would copy their locks), the jobs run in turn.
    """
    from vco_cosim.forked import beside_a_child, can_fork

    half = len(jobs) // 2
    if half == 0 or not can_fork():
        for job in jobs:
            job()
        return
    _, done = beside_a_child(lambda: _child_runs(jobs[:half]), lambda: [j() for j in jobs[half:]])
    if done is None:
        for job in jobs[:half]:
            job()


def _child_runs(jobs: Sequence[Callable[[], object]]) -> bytes:
    """The forked child's part of :func:`in_two_processes`: run ``jobs`` (no bytes back)."""
    for job in jobs:
        job()
    return b""
