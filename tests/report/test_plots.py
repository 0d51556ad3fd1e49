"""The plot functions write valid, non-trivial PNG files."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from matplotlib.image import imread

from vco_cosim.analysis.peaks import peak_table
from vco_cosim.report.plots import (
    in_two_processes,
    merge_bins,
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


def test_merged_bins_keep_each_run_s_extremes() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(2000) * 1e-3
    lo = rng.standard_normal(2000)
    hi = lo + rng.random(2000)
    lo[17] = np.nan  # a bin without data is ignored
    tm, lom, him = merge_bins(t, lo, hi, 880)
    assert tm.size == lom.size == him.size == 880
    starts = -(-np.arange(880) * 2000 // 880)
    for b, (s, e) in enumerate(zip(starts, [*starts[1:], 2000], strict=True)):
        assert lom[b] == np.nanmin(lo[s:e]) and him[b] == hi[s:e].max()
        assert t[s] <= tm[b] <= t[e - 1]
    assert np.nanmin(lo) == lom.min() and hi.max() == him.max()
    short = merge_bins(t[:500], lo[:500], hi[:500], 880)  # fewer bins than columns: as it is
    for merged, given in zip(short, (t[:500], lo[:500], hi[:500]), strict=True):
        np.testing.assert_array_equal(merged, given)
    ax = Figure().subplots()
    plot_envelope(ax, t, lo, hi, columns=880)
    assert ax.lines[0].get_xdata().size == 2 * 880


def _pid_job(folder: Path, name: str) -> Callable[[], None]:
    def job() -> None:
        (folder / name).write_text(str(os.getpid()))

    return job


def test_two_processes_run_every_job_once_the_first_half_in_a_child(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(threading, "active_count", lambda: 1)  # threads of other tests
    jobs = [_pid_job(tmp_path, n) for n in ("a", "b", "c")]
    in_two_processes(jobs)
    pids = {p.name: int(p.read_text()) for p in tmp_path.iterdir()}
    assert pids["b"] == pids["c"] == os.getpid() != pids["a"]


def test_a_job_the_child_fails_runs_again_here(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(threading, "active_count", lambda: 1)
    here = os.getpid()
    in_two_processes([_fails_but_in(here, tmp_path / "a"), _pid_job(tmp_path, "b")])
    assert int((tmp_path / "a").read_text()) == here  # the child's attempt failed
    with pytest.raises(RuntimeError, match="always"):
        in_two_processes([_always_fails, _pid_job(tmp_path, "c")])


def _fails_but_in(pid: int, path: Path) -> Callable[[], None]:
    def job() -> None:
        if os.getpid() != pid:
            raise RuntimeError("only the parent can")
        path.write_text(str(os.getpid()))

    return job


def _always_fails() -> None:
    raise RuntimeError("always")


def test_with_other_threads_running_the_jobs_run_here(tmp_path: Path) -> None:
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        in_two_processes([_pid_job(tmp_path, "a"), _pid_job(tmp_path, "b")])
    finally:
        stop.set()
        other.join()
    assert {int(p.read_text()) for p in tmp_path.iterdir()} == {os.getpid()}
