"""The plot functions write valid, non-trivial PNG files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.image import imread

from vco_cosim.analysis.peaks import peak_table
from vco_cosim.report.plots import (
    minmax_envelope,
    plot_envelope,
    plot_frf,
    plot_index,
    plot_timeseries,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _check_png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_MAGIC
    img = imread(path)
    assert img.shape[0] > 300 and img.shape[1] > 600
    assert img[..., :3].std() > 0.05  # something was drawn
    assert not list(path.parent.glob(f".{path.stem}.*"))  # no temporary left behind


def _result(n: int = 4000, fs: float = 20_000.0) -> pd.DataFrame:
    t = np.arange(n) / fs
    a = np.sin(2 * np.pi * 146 * t) * np.exp(-t * 20)
    return pd.DataFrame(
        {"time": t, "disturbance": np.sin(t), "control": 0.1 * a, "acceleration": a}
    )


def test_plot_timeseries(tmp_path: Path) -> None:
    out = plot_timeseries(_result(), tmp_path / "sub" / "ts.png", "run", reference=_result())
    _check_png(out)
    with pytest.raises(KeyError, match="control"):
        plot_timeseries(_result().drop(columns="control"), tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()


def test_plot_frf_with_peaks_and_phase(tmp_path: Path) -> None:
    f = np.geomspace(10, 2000, 2000)
    w = 2 * np.pi * f
    h_open = -(w**2) / (1e6 - 1.2 * w**2 + 1j * 8.8 * w)
    h_closed = -(w**2) / (1e6 - 1.2 * w**2 + 1j * 300 * w)
    open_db, closed_db = 20 * np.log10(abs(h_open)), 20 * np.log10(abs(h_closed))
    table = peak_table(f, open_db, closed_db)
    assert len(table) == 1
    _check_png(
        plot_frf(
            f,
            open_db,
            closed_db,
            tmp_path / "frf.png",
            peaks=table,
            title="t",
            open_phase_deg=np.angle(h_open, deg=True),
            closed_phase_deg=np.angle(h_closed, deg=True),
        )
    )
    _check_png(plot_frf(f, open_db, None, tmp_path / "open.png"))


def test_plot_index(tmp_path: Path) -> None:
    L = {"without control": np.linspace(1, 2, 50), "with control": np.linspace(0.1, 0.05, 50)}
    _check_png(plot_index(L, 20_000.0, 1000, tmp_path / "L.png", title="L"))
    _check_png(plot_index(np.ones(10), 20_000.0, 1000, tmp_path / "L1.png"))


def test_long_series_are_drawn_as_their_min_max_envelope(tmp_path: Path, monkeypatch) -> None:
    """A 10^6-sample series: 2 points per column (min, max), the extremes all kept."""
    from matplotlib.figure import Figure

    from vco_cosim.report import plots

    rng = np.random.default_rng(0)
    t = np.arange(10**6) * 5e-5
    y = rng.standard_normal(t.size)
    y[123_457] = 9.0
    tc, lo, hi = minmax_envelope(t, y, 2000)
    assert tc.size == lo.size == hi.size == 2000
    assert hi.max() == 9.0 and lo.min() == y.min() and np.all(lo <= hi)
    assert np.all(np.diff(tc) > 0) and tc[0] >= t[0] and tc[-1] <= t[-1]
    ax = Figure().subplots()
    plot_envelope(ax, tc, lo, hi)
    assert ax.lines[0].get_xdata().size == 4000
    short_t, short_lo, short_hi = minmax_envelope(t[:500], y[:500])
    assert short_lo is short_hi and np.array_equal(short_lo, y[:500])  # drawn as it is
    drawn = []
    monkeypatch.setattr(plots, "save_png", lambda fig, path: drawn.append(fig) or Path(path))
    frame = pd.DataFrame({"time": t, "acceleration": y, "control": 0.1 * y})
    plot_timeseries(frame, tmp_path / "ts.png")
    for ax in drawn[0].axes:
        assert max(line.get_xdata().size for line in ax.lines) <= 2 * plots.ENVELOPE_COLUMNS
