"""The record, chunk by chunk: file sinks, streamed figures, the growth rule, chunked signals."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.signal

from vco_cosim.cosim.record import (
    COLUMNS,
    CsvSink,
    MemorySink,
    ParquetSink,
    RecordStats,
    csv_text,
    csv_text_in_two,
    sustained_growth,
)
from vco_cosim.cosim.signals import (
    DisturbanceSpec,
    DisturbanceStream,
    NoiseStream,
    disturbance_samples,
    rng_streams,
    sensor_noise,
)
from vco_cosim.metrics import performance_index

H = 5e-5


def random_frame(n: int, seed: int = 0) -> pd.DataFrame:
    """A record-shaped table with awkward floats: tiny, huge, -0.0, inf, NaN."""
    rng = np.random.default_rng(seed)
    data = {"time": np.arange(n) * H}
    for i, c in enumerate(COLUMNS[1:]):
        data[c] = rng.standard_normal(n) * 10.0 ** rng.integers(-12, 12, n) * (i + 1)
    data["force"][::7] = np.nan
    data["control"][3] = -0.0
    data["velocity"][5] = np.inf
    data["displacement"][6] = -np.inf
    return pd.DataFrame(data, columns=COLUMNS)


def feed(sink, frame: pd.DataFrame, cuts: list[int]) -> None:
    bounds = [0, *cuts, len(frame)]
    for k0, k1 in zip(bounds[:-1], bounds[1:], strict=True):
        sink.append(k0, k1, {c: frame[c].to_numpy()[k0:k1] for c in COLUMNS})
    sink.close()


# --- sinks -------------------------------------------------------------------------------


@pytest.mark.parametrize("processes", [1, 2])
def test_csv_sink_writes_the_text_pandas_writes(tmp_path: Path, processes: int) -> None:
    frame = random_frame(3000 if processes == 1 else 40000)
    sink = CsvSink(tmp_path / "t.csv", processes)
    feed(sink, frame, [1, 999, 2000, 21000])
    assert (tmp_path / "t.csv").read_text() == frame.to_csv(index=False)
    assert csv_text(frame.iloc[:0]) == ""


def test_csv_text_of_twin_columns_is_pandas_text() -> None:
    """Bit-equal columns share their text; equal but not bit-equal ones (0.0, -0.0) do not."""
    frame = random_frame(500, seed=4)
    frame["acceleration_true"] = frame["acceleration"]
    frame["displacement"] = 0.0
    frame["velocity"] = -0.0
    frame.loc[7, "velocity"] = np.nan
    assert csv_text(frame) == frame.to_csv(index=False).split("\n", 1)[1]


def test_csv_text_in_two_is_csv_text_and_a_failed_child_changes_nothing(monkeypatch) -> None:
    from vco_cosim import forked
    from vco_cosim.cosim import record

    block = {c: random_frame(9000, seed=3)[c].to_numpy() for c in COLUMNS}
    text = csv_text(block)
    monkeypatch.setattr(forked.threading, "active_count", lambda: 1)  # threads of other tests
    forks = []
    real_fork = forked.os.fork
    monkeypatch.setattr(forked.os, "fork", lambda: forks.append(1) or real_fork())
    assert csv_text_in_two(block) == text and forks == [1]
    here, real_text = os.getpid(), record.csv_text

    def fails_in_the_child(rows):
        if os.getpid() != here:
            raise MemoryError("the child could not")
        return real_text(rows)

    monkeypatch.setattr(record, "csv_text", fails_in_the_child)
    assert csv_text_in_two(block) == text and forks == [1, 1]
    small = {c: v[: 2 * record.CSV_FORK_ROWS - 1] for c, v in block.items()}
    assert csv_text_in_two(small) == real_text(small) and forks == [1, 1]  # not forked


def test_parquet_sink_round_trips_exactly(tmp_path: Path) -> None:
    frame = random_frame(2500, seed=1)
    feed(ParquetSink(tmp_path / "t.parquet"), frame, [4, 1300])
    back = pd.read_parquet(tmp_path / "t.parquet")
    assert list(back.columns) == list(COLUMNS)
    pd.testing.assert_frame_equal(back, frame, check_exact=True)


def test_memory_sink_keeps_the_rows_received() -> None:
    frame = random_frame(100)
    sink = MemorySink(150)
    feed(sink, frame, [40])
    pd.testing.assert_frame_equal(sink.frame(), frame, check_exact=True)


@pytest.mark.parametrize("sink_type", [CsvSink, ParquetSink])
@pytest.mark.parametrize("error", [KeyboardInterrupt, SystemExit, RuntimeError])
def test_a_file_sink_removes_its_partial_file_on_any_exception(tmp_path, sink_type, error):
    path = tmp_path / "record"
    frame = random_frame(10)
    with pytest.raises(error), sink_type(path) as sink:
        sink.append(0, 5, {c: frame[c].to_numpy()[:5] for c in COLUMNS})
        raise error()
    assert not path.exists() and list(tmp_path.iterdir()) == []


def test_a_file_sink_refuses_rows_out_of_order(tmp_path: Path) -> None:
    frame = random_frame(10)
    sink = CsvSink(tmp_path / "t.csv")
    with pytest.raises(ValueError, match="do not follow"):
        sink.append(3, 5, {c: frame[c].to_numpy()[3:5] for c in COLUMNS})
    assert not (tmp_path / "t.csv").exists()


# --- figures accumulated on the way -------------------------------------------------------


@pytest.mark.parametrize("cuts", [[4000, 8000], [1, 2, 999, 5001], [9999]])
def test_streamed_index_l_is_that_of_the_whole_record(cuts: list[int]) -> None:
    frame = random_frame(10500, seed=2)
    frame.loc[9200, "acceleration"] = np.nan  # L stops at the first non-finite sample
    y = frame["acceleration"].to_numpy()
    stats = RecordStats(len(frame), H, 1000)
    feed_stats(stats, frame, cuts)
    np.testing.assert_array_equal(stats.index_L(), performance_index(y[:9200], 1 / H))
    finite = frame["control"].to_numpy()
    finite = finite[np.isfinite(finite)]
    assert stats.rms("control") == pytest.approx(np.sqrt(np.mean(finite**2)), rel=1e-12)
    assert math.isnan(RecordStats(10, H, 1000).rms("control"))


def feed_stats(stats: RecordStats, frame: pd.DataFrame, cuts: list[int]) -> None:
    bounds = [0, *cuts, len(frame)]
    for k0, k1 in zip(bounds[:-1], bounds[1:], strict=True):
        stats.add(k0, k1, {c: frame[c].to_numpy()[k0:k1] for c in COLUMNS})


def test_rms_in_groups_does_not_depend_on_the_chunking() -> None:
    """rms_group = 4 intervals: chunks of 4000 rows or of growing multiples of 4000 (the
    master's) give the same partial sums, so the same RMS bits."""
    frame = random_frame(41234, seed=5)
    fixed, grown = (RecordStats(len(frame), H, 1000, rms_group=4) for _ in range(2))
    feed_stats(fixed, frame, list(range(4000, 41234, 4000)))
    feed_stats(grown, frame, [4000, 12000, 28000])
    for c in ("acceleration", "control", "velocity"):
        assert grown.rms(c) == fixed.rms(c), c
        np.testing.assert_array_equal(grown.energies(c, partial=True), fixed.energies(c, True))


def test_envelope_of_the_kept_record_is_the_streamed_envelope() -> None:
    """A record kept whole (record=...) gives its envelope when asked: the same bins as
    one accumulated chunk by chunk."""
    frame = random_frame(10007, seed=6)
    frame.loc[5000, "force"] = np.nan
    columns = {c: frame[c].to_numpy() for c in COLUMNS}
    streamed = RecordStats(len(frame), H, 1000, bins=100)
    kept = RecordStats(len(frame), H, 1000, bins=100, record=columns)
    for stats in (streamed, kept):
        feed_stats(stats, frame.iloc[:9000], [123, 4000])
    a, b = streamed.envelope(), kept.envelope()
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    np.testing.assert_array_equal(kept.envelope()["force_max"], a["force_max"])  # asked again


def test_envelope_holds_min_and_max_of_every_bin() -> None:
    frame = random_frame(10007, seed=3)
    stats = RecordStats(len(frame), H, 1000, bins=100)
    feed_stats(stats, frame.iloc[:9000], [123, 4000])  # a run stopped early
    env = stats.envelope()
    y = frame["acceleration"].to_numpy()
    bins = np.arange(len(frame)) * 100 // len(frame)
    used = np.unique(bins[:9000])
    assert env["time"].size == used.size
    for b in used[[0, 7, -1]]:
        sel = y[:9000][bins[:9000] == b]
        assert env["acceleration_min"][b] == np.min(sel)
        assert env["acceleration_max"][b] == np.max(sel)
        t = frame["time"].to_numpy()[:9000][bins[:9000] == b]
        assert env["time"][b] == pytest.approx(0.5 * (t[0] + t[-1]))
    assert np.all(np.isnan(env["force_min"]) | (env["force_min"] <= env["force_max"]))


def test_short_record_envelope_is_the_record_itself() -> None:
    frame = random_frame(50, seed=4)
    stats = RecordStats(50, H, 1000)
    feed_stats(stats, frame, [])
    env = stats.envelope()
    np.testing.assert_array_equal(env["control_min"], frame["control"].to_numpy())
    np.testing.assert_array_equal(env["time"], frame["time"].to_numpy())


# --- the growth rule -----------------------------------------------------------------------


def interval_energy(y: np.ndarray, n: int = 1000) -> np.ndarray:
    return np.sum(y[: y.size // n * n].reshape(-1, n) ** 2, axis=1)


def resonator(fn: float, zeta: float, output: str) -> tuple[np.ndarray, np.ndarray]:
    """Force -> acceleration ("a": with its direct feedthrough) or displacement ("x") of an
    SDOF, exact ZOH at 20 kHz, as filter coefficients."""
    m, w = 1.2, 2 * np.pi * fn
    k, c = m * w * w, 2 * zeta * m * w
    a = np.array([[0.0, 1.0], [-k / m, -c / m]])
    b = np.array([[0.0], [1.0 / m]])
    cd = {"a": [[-k / m, -c / m]], "x": [[1.0, 0.0]]}[output]
    dd = [[1.0 / m if output == "a" else 0.0]]
    sys = scipy.signal.cont2discrete((a, b, np.array(cd), np.array(dd)), H, method="zoh")
    num, den = scipy.signal.ss2tf(*sys[:4])
    return num[0], den


@pytest.mark.parametrize(
    ("fn", "zeta", "output"),
    [(146.0, 0.004, "a"), (146.0, 0.004, "x"), (50.0, 0.001, "a"), (50.0, 0.001, "x")],
)
def test_a_stationary_random_response_is_never_growth(fn: float, zeta: float, output: str) -> None:
    """Lightly damped resonances under white noise from rest (the RCO's 146 Hz, 0.4 %; a
    50 Hz, 0.1 % one ringing up over 3 s), acceleration and narrowband displacement: the
    rule, asked at the end of every run length from 3 to 100 intervals, for 40 seeds
    (4000 runs each), never sees growth."""
    num, den = resonator(fn, zeta, output)
    for seed in range(40):
        d = np.random.default_rng(seed).standard_normal(100_000)
        levels, drive = interval_energy(scipy.signal.lfilter(num, den, d)), interval_energy(d)
        for end in range(3, levels.size + 1):
            assert sustained_growth(levels[:end], drive[:end]) is None, (seed, end)


def test_a_resonance_ringing_up_from_rest_is_no_growth() -> None:
    """Amplitude ~ t (a resonance driven at its frequency, undamped): a power law."""
    t = np.arange(400_000) * H
    for f in (50.0, 146.0, 997.0):
        y = t * np.sin(2 * np.pi * f * t)
        levels = interval_energy(y)
        for end in range(3, levels.size + 1):
            assert sustained_growth(levels[:end]) is None, (f, end)
    i = np.arange(1, 10_000, dtype=float)
    assert np.all((3 * i**2 + 3 * i + 1) / (3 * i**2 - 3 * i + 1) < 10 ** (1 / i))


@pytest.mark.parametrize("rate", [100.0, 2.0, 1.25])
def test_exponential_growth_out_of_the_background_is_found(rate: float) -> None:
    """Growth by ``rate`` per interval in energy, from 1e-6 of a noise background: found
    within 2 m + 2 intervals of passing the background, m = ceil(log 10 / log rate) (the
    window of m intervals, each rising by 10^(1/m), starts once the background is ~10x
    below)."""
    within = 2 * math.ceil(math.log(10.0) / math.log(rate)) + 2
    rng = np.random.default_rng(5)
    n = 160
    background = rng.standard_normal(n * 1000)
    i = np.arange(n * 1000) / 1000.0
    growing = 1e-3 * np.sqrt(rate) ** i * np.sin(2 * np.pi * 50.37 * i)  # 50 cycles each
    with np.errstate(over="ignore"):
        levels = interval_energy(background + growing)
        crossing = int(np.argmax(interval_energy(growing) > interval_energy(background)))
    drive = interval_energy(background)
    found = next(e for e in range(3, n + 1) if sustained_growth(levels[:e], drive[:e]))
    assert found <= crossing + within
    g = sustained_growth(levels[:found], drive[:found])
    assert g is not None and g.factor >= 10.0


def test_growth_of_the_drive_is_not_instability() -> None:
    """The response rises because the disturbance switches on or ramps up: not growth."""
    levels = np.array([1e-6, 1e-6, 1e-6, 1e-6, 1.0, 30.0, 900.0])
    assert sustained_growth(levels) is not None
    drive = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 30.0, 900.0])
    assert sustained_growth(levels, drive) is None
    assert sustained_growth(levels, np.ones(7)) is not None


def test_growth_needs_history_and_finite_levels() -> None:
    assert sustained_growth([1.0, 1e6]) is None  # two intervals: nothing before the window
    assert sustained_growth([1.0, 1.0, 1e6]) is not None
    assert sustained_growth([1.0, np.nan, 1e3, 1e6]) is None
    assert sustained_growth([1.0, 1.0, 1e300, np.inf]) is not None  # squares overflowed
    g = sustained_growth([1.0, 1.0, 1e300, np.inf, np.inf, np.inf])
    assert g is not None and g.factor == np.inf and g.intervals == 3 and g.first == 2
    assert sustained_growth([1.0, np.inf]) is None  # an FMU failing its first steps
    assert sustained_growth([np.inf]) is None


# --- signals generated chunk by chunk ------------------------------------------------------


def _csv_spec(tmp_path: Path, with_time: bool) -> DisturbanceSpec:
    rng = np.random.default_rng(6)
    path = tmp_path / "d.csv"
    if with_time:
        t = np.linspace(0.0, 1.0, 777)
        pd.DataFrame({"t": t, "f": rng.standard_normal(t.size)}).to_csv(path, index=False)
        return DisturbanceSpec(kind="csv", path=path, column="f", time_column="t", scale=2.5)
    pd.DataFrame({"f": rng.standard_normal(9000)}).to_csv(path, index=False)
    return DisturbanceSpec(kind="csv", path=path, column="f")


@pytest.mark.parametrize("kind", ["white-noise", "sine", "sweep", "none", "csv rows", "csv time"])
def test_chunked_disturbance_is_the_one_shot_disturbance(tmp_path: Path, kind: str) -> None:
    specs = {
        "white-noise": DisturbanceSpec(kind="white-noise", variance=2.0, mean=0.3),
        "sine": DisturbanceSpec(kind="sine", frequency=140.0, amplitude=1.7, phase=0.4),
        "sweep": DisturbanceSpec(kind="sweep", f_start=1.0, f_end=1000.0),
        "none": DisturbanceSpec(kind="none"),
    }
    spec = specs.get(kind) or _csv_spec(tmp_path, kind == "csv time")
    n = 9000
    whole = disturbance_samples(spec, n, 1e-4, rng_streams(11)[0], (50.0, 1000.0))
    for cuts in ([4000, 8000], [1, 2, 3, 4096, 8999]):
        stream = DisturbanceStream(spec, n, 1e-4, rng_streams(11)[0], (50.0, 1000.0))
        bounds = [0, *cuts, n]
        parts = [stream.window(k0, k1) for k0, k1 in zip(bounds[:-1], bounds[1:], strict=True)]
        sizes = [k1 - k0 + 1 for k0, k1 in zip(bounds[:-1], bounds[1:], strict=True)]
        assert [p.size for p in parts] == sizes
        joined = np.concatenate([parts[0], *(p[1:] for p in parts[1:])])
        np.testing.assert_array_equal(joined, whole)


def test_chunked_sensor_noise_is_the_one_shot_noise() -> None:
    whole = sensor_noise(0.3, 9000, rng_streams(4)[1])
    stream = NoiseStream(0.3, rng_streams(4)[1])
    joined = np.concatenate(
        [stream.chunk(0, 4000), stream.chunk(4000, 4001), stream.chunk(4001, 9000)]
    )
    np.testing.assert_array_equal(joined, whole)
    with pytest.raises(ValueError, match="follow"):
        stream.chunk(0, 10)


def test_white_noise_windows_must_follow_each_other() -> None:
    stream = DisturbanceStream(DisturbanceSpec(), 100, 1e-4, rng_streams(1)[0])
    stream.window(0, 10)
    with pytest.raises(ValueError, match="follow"):
        stream.window(20, 30)
