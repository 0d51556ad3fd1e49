"""The record of a run, chunk by chunk: where it goes (sinks) and what is learnt on the way.

The master hands every chunk of steps k0 .. k1-1 to a sink (``append(k0, k1, arrays)``,
then ``close()``) and to a :class:`RecordStats`, so a run never needs its whole record in
memory:

- :class:`MemorySink` keeps it (the Python API: ``SimulationResult.data``);
- :class:`CsvSink` and :class:`ParquetSink` write it to a file as it comes (``vco-cosim
  run``), in buffers of constant size; on any exception, KeyboardInterrupt and SystemExit
  included, :meth:`abort` closes and removes the partial file;
- :class:`RecordStats` accumulates the summary figures (RMS values, index L (3.57) per
  interval), the per-interval energy of every signal (the stability evidence of
  :func:`sustained_growth`) and a min/max envelope for the plots;
- :class:`RecordedRun` is what a run into a file hands back for its summary and plots.

pandas is imported only where a DataFrame is made (:meth:`MemorySink.frame`, Parquet): a
`vco-cosim run` to CSV never loads it.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Protocol

import numpy as np

from vco_cosim.cosim.signals import RECORD_SIGNALS

if TYPE_CHECKING:
    import pandas as pd

COLUMNS = ("time", *RECORD_SIGNALS)
#: rows per Parquet row group (~8 MB of float64)
WRITE_ROWS = 131072
#: rows per CSV write: formatting holds ~600 bytes a row in Python objects meanwhile
CSV_WRITE_ROWS = 16384
#: fewest rows a second process formats half of (fewer: not worth its fork)
CSV_FORK_ROWS = 2048
#: columns of the run plots, kept as a min/max envelope
ENVELOPE_COLUMNS = ("acceleration", "acceleration_true", "control", "force")
#: envelope bins: more than the pixel columns of a run plot (880 at 8 in and 110 dpi)
ENVELOPE_BINS = 2000
FORMATS = ("csv", "parquet")

Arrays = Mapping[str, np.ndarray]


class RecordSink(Protocol):
    """Receives the record chunk by chunk (rows k0 .. k1-1), then ``close()``."""

    def append(self, k0: int, k1: int, arrays: Arrays) -> None: ...

    def close(self) -> None: ...


# --- sinks -------------------------------------------------------------------------------


class MemorySink:
    """Keeps the record in memory, preallocated for ``n_rows``; :meth:`frame` gives it."""

    def __init__(self, n_rows: int) -> None:
        self.columns = {name: np.full(n_rows, np.nan) for name in COLUMNS}
        self.rows = 0

    def append(self, k0: int, k1: int, arrays: Arrays) -> None:
        for name, column in self.columns.items():
            rows = arrays[name]
            if not np.may_share_memory(rows, column):  # else written in place (the master)
                column[k0:k1] = rows
        self.rows = k1

    def close(self) -> None:
        return None

    def frame(self) -> pd.DataFrame:
        """The rows received, as a DataFrame with the record's columns in order."""
        import pandas as pd

        return pd.DataFrame({k: v[: self.rows] for k, v in self.columns.items()}, columns=COLUMNS)


class _BufferedFileSink:
    """A file written in buffers of ``write_rows`` rows; removed again by :meth:`abort`."""

    write_rows = WRITE_ROWS

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._parts: list[dict[str, np.ndarray]] = []
        self._buffered = 0
        self.rows = 0
        self.closed = False

    def append(self, k0: int, k1: int, arrays: Arrays) -> None:
        try:
            if k0 != self.rows:
                raise ValueError(f"{self.path.name}: rows {k0}..{k1} do not follow {self.rows}")
            # a copy: the master reuses its chunk buffers
            self._parts.append({c: np.array(arrays[c], dtype=float) for c in COLUMNS})
            self._buffered += k1 - k0
            self.rows = k1
            if self._buffered >= self.write_rows:
                self._flush()
        except BaseException:
            self.abort()
            raise

    def close(self) -> None:
        """Write what is buffered and close the file (a record of 0 rows gets its header)."""
        if self.closed:
            return
        try:
            self._flush(final=True)
            self._finish()
        except BaseException:
            self.abort()
            raise
        self.closed = True

    def abort(self) -> None:
        """Close and remove the partial file (never raises)."""
        self.closed = True
        self._parts = []
        with contextlib.suppress(Exception):  # the file goes anyway
            self._finish()
        self.path.unlink(missing_ok=True)

    def _flush(self, final: bool = False) -> None:
        if not self._parts and not (final and self.rows == 0):
            return
        parts, self._parts, self._buffered = self._parts, [], 0
        self._write(
            {c: np.concatenate([p[c] for p in parts]) if parts else np.empty(0) for c in COLUMNS}
        )

    def _write(self, block: dict[str, np.ndarray]) -> None:
        """Write ``block`` (float64 arrays of equal length, one per column, in order)."""
        raise NotImplementedError

    def _finish(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> _BufferedFileSink:
        return self

    def __exit__(self, kind: Any, exc: Any, tb: Any) -> None:
        if kind is None:
            self.close()
        else:
            self.abort()


class CsvSink(_BufferedFileSink):
    """The record as CSV, the same text as ``SimulationResult.data.to_csv(index=False)``:
    the shortest repr of each float (exact round trip), NaN as an empty field.

    Written with ``repr`` row by row rather than pandas' writer: the same text, ~1.6x
    faster, and CSV formatting is what a long run spends most of its time on. With
    ``processes=2`` a forked child formats half of each write meanwhile
    (:func:`csv_text_in_two`): the same text, on two cores.
    """

    write_rows = CSV_WRITE_ROWS

    def __init__(self, path: str | Path, processes: int = 1) -> None:
        super().__init__(path)
        self._format = csv_text_in_two if processes > 1 else csv_text
        self._file: IO[str] | None = open(self.path, "w", newline="", encoding="utf-8")  # noqa: SIM115
        self._file.write(",".join(COLUMNS) + "\n")

    def _write(self, block: dict[str, np.ndarray]) -> None:
        assert self._file is not None
        self._file.write(self._format(block))

    def _finish(self) -> None:
        if self._file is not None:
            file, self._file = self._file, None
            file.close()


def csv_text(block: Mapping[str, Any]) -> str:
    """Rows of ``block`` (column name -> values: a dict of arrays or a DataFrame) as CSV
    lines (no header): repr of each float, NaN empty.

    A column bit for bit equal to an earlier one (the true and measured acceleration
    without sensor noise) reuses its text: repr is nearly all the time spent here.
    """
    columns = [np.asarray(block[c], dtype=float) for c in block]
    if not columns or not columns[0].size:
        return ""
    texts: list[list[str]] = []
    for i, column in enumerate(columns):
        bits = column.view(np.uint64)
        twin = next((j for j in range(i) if np.array_equal(columns[j].view(np.uint64), bits)), None)
        texts.append(texts[twin] if twin is not None else list(map(repr, column.tolist())))
    text = "\n".join(map(",".join, zip(*texts, strict=True))) + "\n"
    return text.replace("nan", "")  # no float repr holds "nan" but NaN itself


def csv_text_in_two(block: Mapping[str, np.ndarray]) -> str:
    """:func:`csv_text` of ``block``, its first half of rows formatted by a forked child at
    the same time (its text comes back through an unlinked temporary file).

    The text is the same in any case: a child that fails (or is killed) leaves its half to
    this process. Formatted here alone: fewer than 2 :data:`CSV_FORK_ROWS` rows, no
    ``os.fork``, or other threads running (a fork would copy their locks).
    """
    from vco_cosim.forked import beside_a_child, can_fork

    n = len(next(iter(block.values()), ()))
    if n < 2 * CSV_FORK_ROWS or not can_fork():
        return csv_text(block)
    half = n // 2
    head, tail = ({c: v[rows] for c, v in block.items()} for rows in (slice(half), slice(half, n)))
    tail_text, head_bytes = beside_a_child(lambda: csv_text(head).encode("utf-8"),
                                           lambda: csv_text(tail))  # fmt: skip
    return (csv_text(head) if head_bytes is None else head_bytes.decode("utf-8")) + tail_text


class ParquetSink(_BufferedFileSink):
    """The record as Parquet (pyarrow): float64 columns of the same names, a row group per
    :data:`WRITE_ROWS` rows or so."""

    def __init__(self, path: str | Path) -> None:
        super().__init__(path)
        import pyarrow as pa
        import pyarrow.parquet as pq

        self._pa = pa
        self._schema = pa.schema([(c, pa.float64()) for c in COLUMNS])
        # dictionary encoding does not pay on float signals (slower and larger); byte-stream
        # split + zstd: ~50 bytes a row instead of 64
        self._writer: Any = pq.ParquetWriter(
            self.path,
            self._schema,
            use_dictionary=False,
            compression="zstd",
            use_byte_stream_split=True,
        )

    def _write(self, block: dict[str, np.ndarray]) -> None:
        import pandas as pd  # from_pandas: the schema's pandas metadata, as pandas reads it

        frame = pd.DataFrame(block, columns=COLUMNS)
        table = self._pa.Table.from_pandas(frame, schema=self._schema, preserve_index=False)
        self._writer.write_table(table)

    def _finish(self) -> None:
        if self._writer is not None:
            writer, self._writer = self._writer, None
            writer.close()


def file_sink(folder: Path, fmt: str, processes: int = 1) -> _BufferedFileSink:
    """``timeseries.csv`` or ``timeseries.parquet`` in ``folder`` (a CSV formatted by
    ``processes`` processes, 1 or 2)."""
    if fmt not in FORMATS:
        raise ValueError(f"record format must be one of {FORMATS}, not {fmt!r}")
    return (
        CsvSink(folder / "timeseries.csv", processes)
        if fmt == "csv"
        else ParquetSink(folder / "timeseries.parquet")
    )


def estimated_bytes(n_rows: int, fmt: str) -> int:
    """Estimated size of a record of ``n_rows`` rows.

    CSV: about 158 bytes a row measured (shortest float repr of 8 columns, up to 24
    characters each); estimated at 165. Parquet: 8 float64 columns, 64 bytes a row
    uncompressed (about 50 written), plus a little per row group.
    """
    per_row = 165 if fmt == "csv" else 64
    return int(n_rows * per_row + 4096 * (1 + n_rows // WRITE_ROWS))


# --- figures accumulated on the way --------------------------------------------------------


class _Intervals:
    """Per-interval energy sum(y^2) of one signal over complete intervals of ``size``
    samples, and its RMS, up to its first non-finite sample (the master stops at the first
    NaN/inf, so that is every finite sample of its record)."""

    def __init__(self, size: int, rms_group: int | None = None) -> None:
        self.size = size
        #: intervals per partial sum of :meth:`rms` (None: one per :meth:`add`), so that
        #: the RMS does not depend on how the samples were cut into calls
        self.rms_group = rms_group
        self.sums: list[np.ndarray] = []
        self.tail = np.empty(0)  # squares of the samples of the interval not yet complete
        self.count = 0  # samples taken
        self.ended = False

    def add(self, y: np.ndarray) -> None:
        """Take the next samples ``y``."""
        if self.ended:
            return
        sq = y * y
        if self.tail.size:
            sq = np.concatenate([self.tail, sq])
        m = sq.size // self.size
        # np.add.reduce is np.sum without its wrapper (the same sums, bit for bit)
        sums = np.add.reduce(sq[: m * self.size].reshape(m, self.size), axis=1)
        rest = sq[m * self.size :]
        if not math.isfinite(sums.sum() + (rest.sum() if rest.size else 0.0)):
            bad = np.flatnonzero(~np.isfinite(y))  # else finite samples whose squares overflow
            if bad.size:
                self.ended = True
                keep = sq.size - y.size + int(bad[0])
                sq, m = sq[:keep], keep // self.size
                sums = sums[:m]
        self.count += sq.size - self.tail.size
        if m:
            self.sums.append(sums)
        self.tail = sq[m * self.size :].copy()

    def complete(self) -> np.ndarray:
        return np.concatenate(self.sums) if self.sums else np.empty(0)

    def with_partial(self) -> np.ndarray:
        """Complete intervals, then the partial one scaled to a full interval."""
        full = self.complete()
        if not self.tail.size:
            return full
        return np.append(full, np.sum(self.tail) * self.size / self.tail.size)

    def rms(self) -> float:
        """RMS of the samples taken (NaN if none)."""
        if not self.count:
            return math.nan
        parts: list[np.ndarray] = self.sums
        if self.rms_group is not None:
            full, g = self.complete(), self.rms_group
            parts = [full[i : i + g] for i in range(0, full.size, g)]
        total = sum(float(np.sum(s)) for s in parts) + float(np.sum(self.tail))
        return math.sqrt(total / self.count)


class _Envelope:
    """Min and max of each signal over ``bins`` equal runs of the planned ``n`` samples."""

    def __init__(self, n: int, bins: int, columns: Sequence[str]) -> None:
        self.n, self.bins = n, max(min(n, bins), 1)
        #: first sample of each bin: ceil(b n / bins), b = 0 .. bins
        self.edges = -(-np.arange(self.bins + 1) * n // self.bins)
        self.lo = {c: np.full(self.bins, np.nan) for c in columns}
        self.hi = {c: np.full(self.bins, np.nan) for c in columns}

    def add(self, k0: int, k1: int, arrays: Arrays) -> None:
        b0, b1 = k0 * self.bins // self.n, (k1 - 1) * self.bins // self.n
        ids = np.arange(b0, b1 + 1)
        starts = np.maximum(self.edges[b0 : b1 + 1] - k0, 0)
        for c, lo in self.lo.items():
            y = np.asarray(arrays[c], dtype=float)
            # minimum/maximum are ~2x faster than fmin/fmax and the same where y has no NaN
            least, most = (np.fmin, np.fmax) if np.isnan(y).any() else (np.minimum, np.maximum)
            lo[ids] = np.fmin(lo[ids], least.reduceat(y, starts))
            self.hi[c][ids] = np.fmax(self.hi[c][ids], most.reduceat(y, starts))

    def result(self, step: float, rows: int) -> dict[str, np.ndarray]:
        """``time`` (bin centres) and ``<column>_min`` / ``<column>_max`` for bins with data."""
        edges = self.edges
        used = edges[:-1] < rows
        last = np.minimum(edges[1:], rows) - 1
        out = {"time": 0.5 * (edges[:-1] + last)[used] * step}
        for c in self.lo:
            out[f"{c}_min"], out[f"{c}_max"] = self.lo[c][used], self.hi[c][used]
        return out


class RecordStats:
    """Summary figures of a record, accumulated chunk by chunk in constant memory (but for
    one number per interval): RMS of each signal up to its first NaN/inf, the energy per
    ``interval`` samples of each signal (index L (3.57) is that of the measured
    acceleration, divided by f_s), and the min/max envelope of the plotted signals.
    ``rms_group``: intervals per partial sum of the RMS (see :class:`_Intervals`).
    ``record``: the whole record, kept elsewhere as it comes (a :class:`MemorySink`'s
    columns): the envelope is then made from it when asked, not chunk by chunk."""

    def __init__(
        self,
        n_steps: int,
        step: float,
        interval: int,
        bins: int = ENVELOPE_BINS,
        rms_group: int | None = None,
        record: Arrays | None = None,
    ) -> None:
        self.n_steps, self.step, self.interval = n_steps, step, interval
        self.rows = 0
        self._intervals = {c: _Intervals(interval, rms_group) for c in RECORD_SIGNALS}
        self._envelope = _Envelope(n_steps, bins, ENVELOPE_COLUMNS)
        self._record = record

    def add(self, k0: int, k1: int, arrays: Arrays) -> None:
        """Take rows k0 .. k1-1 (in order)."""
        if k1 <= k0:
            return
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging signal's squares
            for c in RECORD_SIGNALS:  # may overflow (inf): no warning
                self._intervals[c].add(np.asarray(arrays[c], dtype=float))
        if self._record is None:
            self._envelope.add(k0, k1, arrays)
        self.rows = k1

    def rms(self, column: str) -> float:
        """RMS over the samples before the first non-finite one (NaN if none)."""
        return self._intervals[column].rms()

    def index_L(self) -> np.ndarray:
        """L_i (3.57) of the measured acceleration per complete interval."""
        return self._intervals["acceleration"].complete() / (1.0 / self.step)

    def energies(self, column: str, partial: bool = False) -> np.ndarray:
        """sum(y^2) per complete interval (and the partial one, scaled, if ``partial``)."""
        iv = self._intervals[column]
        return iv.with_partial() if partial else iv.complete()

    def envelope(self) -> dict[str, np.ndarray]:
        """Min/max envelope of the plotted signals (see :class:`_Envelope`)."""
        if self._record is not None and self.rows:
            rows = {c: self._record[c][: self.rows] for c in ENVELOPE_COLUMNS}
            self._envelope.add(0, self.rows, rows)
            self._record = None  # taken: the envelope is complete
        return self._envelope.result(self.step, self.rows)


@dataclass
class RecordedRun:
    """A run whose record went to a file: what is needed to write its summary and plots.

    Plain data (picklable), so a worker process can return it; defined here, with no
    pandas at import, so the parent of that worker need not load what the run loaded.
    """

    summary: dict[str, Any]
    stable: bool
    message: str
    #: min/max envelope of the plotted signals (``time``, ``<signal>_min``, ``_max``)
    envelope: dict[str, np.ndarray]
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)


# --- stability evidence --------------------------------------------------------------------

#: growth of L that counts as sustained: at least this factor over the last intervals
GROWTH_FACTOR = 10.0
#: the drive may rise this much over the same intervals and the growth still counts
DRIVE_RISE = 2.0


@dataclass(frozen=True)
class Growth:
    """Sustained growth over the last ``intervals`` intervals, by ``factor`` in all."""

    intervals: int
    factor: float
    first: int  # index of the interval the growth starts from


def sustained_growth(
    levels: Any, drive: Any = None, factor: float = GROWTH_FACTOR, drive_rise: float = DRIVE_RISE
) -> Growth | None:
    """Growth that only an unstable loop shows, at the end of per-interval energies.

    Over the last m intervals (any m >= 1), with e the last:

    (a) the energy rose in every one of them by at least ``factor``^(1/m) (so by
        ``factor`` in all): an exponential, not a power law. The ring-up of a resonance
        from rest (amplitude ~ t, energy per interval ~ i^3 - (i-1)^3) has the ratios
        (3i^2 + 3i + 1) / (3i^2 - 3i + 1) < 10^(1/i), so never qualifies;
    (b) the last energy is ``factor`` times every energy before the window, and at least
        m intervals precede it (so the first interval, from rest, never starts one): a new
        level, not a fluctuation. A stationary response does not beat its own history
        tenfold; a lightly damped one rising out of a fade or still ringing up comes
        closest, which is why the history must be as long as the window (the RCO's
        acceleration under white noise, thousands of runs: at most 4.8x; its
        displacement, narrowband without the acceleration's direct feedthrough: 6.2x;
        tests/cosim/test_record.py);
    (c) the ``drive`` (the disturbance's energy per interval) stayed within ``drive_rise``
        of its value at the window's start: a response that grows because its excitation
        switches on or ramps up is no instability.

    An infinite energy (the squares of finite samples overflowed) after two finite
    intervals is growth too. Returns
    the growth found with the longest window, or None. Exponential growth by g
    per interval is found within 2 m + 2 intervals of passing the background, m =
    ceil(log 10 / log g) (g = 100: 4 intervals; 2: 10; 1.25: 24).
    """
    y = np.asarray(levels, dtype=float)
    d = None if drive is None else np.asarray(drive, dtype=float)
    if np.any(np.isnan(y)):
        return None
    overflowed = np.flatnonzero(np.isposinf(y))
    if overflowed.size:  # squares past 1.8e308: |y| > 1e154, which no stable loop reaches;
        first = int(overflowed[0])  # with the history a window needs (not an FMU that
        if first < 2:  # fails its first steps)
            return None
        return Growth(y.size - first, math.inf, first - 1)
    e = y.size - 1
    if e < 1:
        return None
    before = np.maximum.accumulate(y)
    found, low = None, math.inf
    for m in range(1, e // 2 + 1):
        start = e - m  # >= m: the window has at least as much history
        with np.errstate(divide="ignore", invalid="ignore"):
            rise = y[start + 1] / y[start]  # inf/inf (overflowed squares) is no rise
        if not (y[start] > 0 and rise > 1.0):
            break
        low = min(low, float(rise))
        if low < factor ** (1.0 / m):
            continue
        if y[e] < factor * before[start - 1]:
            continue
        if d is not None and d.size > e and np.max(d[start : e + 1]) > drive_rise * d[start]:
            continue
        found = Growth(m, float(y[e] / y[start]), start)
    return found
