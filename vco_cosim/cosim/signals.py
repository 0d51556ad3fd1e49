"""Disturbance and sensor-noise signals, sampled on the communication grid.

A disturbance is the samples d_0 .. d_N at t_k = k h (N + 1 values for N steps, so that
the slope over the last step is known), generated chunk by chunk as the run goes
(:class:`DisturbanceStream`; memory independent of the duration) or at once
(:func:`disturbance_samples`), with the same samples either way. Random
signals draw from generators derived from ``simulation.seed`` with ``numpy``'s
``SeedSequence``: the disturbance and the sensor noise have independent streams, and a
run is reproducible from the seed alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vco_cosim.errors import ConfigError, plain
from vco_cosim.tomlfile import file_problem

DISTURBANCE_KINDS = ("white-noise", "sweep", "sine", "csv", "none")


#: The signals the master records at each sample, after ``time`` (SI units).
RECORD_SIGNALS = (
    "disturbance",
    "control",
    "acceleration",
    "acceleration_true",
    "displacement",
    "velocity",
    "force",
)


@dataclass(frozen=True)
class DisturbanceSpec:
    """The disturbance force on the structure, as configured in ``[disturbance]``."""

    kind: str = "white-noise"
    variance: float = 1.0
    mean: float = 0.0
    amplitude: float = 1.0
    frequency: float = 140.0
    phase: float = 0.0
    f_start: float | None = None
    f_end: float | None = None
    path: Path | None = None
    column: str | None = None
    time_column: str | None = None
    scale: float = 1.0
    #: "auto" (interpolate where the FMU can), "hold" or "linear"
    interpolation: str = "auto"
    extra: dict = field(default_factory=dict)


def rng_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """Independent generators for the disturbance and the sensor noise."""
    d_seq, s_seq = np.random.SeedSequence(int(seed)).spawn(2)
    return np.random.default_rng(d_seq), np.random.default_rng(s_seq)


def disturbance_samples(
    spec: DisturbanceSpec,
    n_steps: int,
    h: float,
    rng: np.random.Generator,
    band: tuple[float, float] = (50.0, 1000.0),
) -> np.ndarray:
    """The disturbance at t_k = k h, k = 0 .. n_steps (``n_steps + 1`` samples)."""
    return DisturbanceStream(spec, n_steps, h, rng, band).window(0, n_steps)


class DisturbanceStream:
    """The disturbance d_k, k = 0 .. n_steps, generated window by window.

    ``window(k0, k1)`` gives d_k0 .. d_k1 (``k1 - k0 + 1`` samples: a chunk of steps k0 ..
    k1 - 1 needs d_k1 for the slope over its last step). Windows are asked for in order,
    each starting where the previous one ended. The samples are those of one-shot
    generation, bit for bit: every kind is an elementwise function of k, except white
    noise, whose generator is drawn in order (one draw of n values equals n draws of one).
    A CSV file is read and checked once, here, before the run.
    """

    def __init__(
        self,
        spec: DisturbanceSpec,
        n_steps: int,
        h: float,
        rng: np.random.Generator,
        band: tuple[float, float] = (50.0, 1000.0),
    ) -> None:
        if spec.kind not in DISTURBANCE_KINDS:
            raise ConfigError(f"[disturbance] kind: unknown kind {spec.kind!r}")
        self.spec, self.n_steps, self.h, self.rng, self.band = spec, n_steps, h, rng, band
        self._drawn = 0  # white noise: samples drawn so far
        self._last = np.empty(0)  # white noise: the last sample drawn
        self._csv: tuple[np.ndarray | None, np.ndarray] | None = None
        if spec.kind == "csv":
            self._csv = _checked_csv(spec, n_steps, h)

    def window(self, k0: int, k1: int) -> np.ndarray:
        """d_k0 .. d_k1 (inclusive)."""
        if not 0 <= k0 <= k1 <= self.n_steps:
            raise ValueError(f"window {k0}..{k1} outside 0..{self.n_steps}")
        spec = self.spec
        if spec.kind == "white-noise":
            return self._white(k0, k1)
        if spec.kind == "none":
            return np.zeros(k1 - k0 + 1)
        t = np.arange(k0, k1 + 1) * self.h
        if spec.kind == "sine":
            return spec.amplitude * np.sin(2.0 * np.pi * spec.frequency * t + spec.phase)
        if spec.kind == "sweep":
            return _sweep(spec, t, self.n_steps * self.h, self.band)
        assert self._csv is not None
        return spec.scale * _csv_on_grid(*self._csv, np.arange(k0, k1 + 1), t)

    def _white(self, k0: int, k1: int) -> np.ndarray:
        if k0 != max(self._drawn - 1, 0):
            raise ValueError(f"white-noise windows must follow each other (asked {k0})")
        spec = self.spec
        draws = self.rng.standard_normal(k1 + 1 - self._drawn)
        fresh = spec.mean + math.sqrt(spec.variance) * draws
        out = np.concatenate([self._last, fresh]) if self._drawn else fresh
        self._drawn = k1 + 1
        self._last = out[-1:].copy()
        return out


class ArrayDisturbance:
    """Disturbance samples given as an array, served window by window like a stream."""

    def __init__(self, samples: np.ndarray) -> None:
        self.samples = samples

    def window(self, k0: int, k1: int) -> np.ndarray:
        return self.samples[k0 : k1 + 1]


class NoiseStream:
    """Sensor noise n_k, k = 0 .. n_steps - 1, drawn chunk by chunk in order (as one draw)."""

    def __init__(self, noise_std: float, rng: np.random.Generator) -> None:
        self.noise_std, self.rng, self._drawn = noise_std, rng, 0

    def chunk(self, k0: int, k1: int) -> np.ndarray:
        """n_k0 .. n_{k1-1}."""
        if k0 != self._drawn:
            raise ValueError(f"noise chunks must follow each other (asked {k0})")
        self._drawn = k1
        if self.noise_std == 0.0:
            return np.zeros(k1 - k0)
        return self.noise_std * self.rng.standard_normal(k1 - k0)


def _sweep(
    spec: DisturbanceSpec, t: np.ndarray, duration: float, band: tuple[float, float]
) -> np.ndarray:
    """Linear sweep from f_start to f_end over the run (phase = integral of frequency)."""
    f0 = band[0] if spec.f_start is None else spec.f_start
    f1 = band[1] if spec.f_end is None else spec.f_end
    rate = (f1 - f0) / duration if duration > 0 else 0.0
    phase = 2.0 * np.pi * (f0 * t + 0.5 * rate * t * t) + spec.phase
    return spec.amplitude * np.sin(phase)


def read_csv_signal(path: Path, column: str | None, time_column: str | None) -> tuple:
    """(time or None, values) of a CSV disturbance; NaN or bad rows name file and row."""
    import pandas as pd

    path = Path(path)
    if file_problem(path):
        raise ConfigError(f"[disturbance] path: {file_problem(path)}: {path}")
    try:
        table = pd.read_csv(path)
    except Exception as exc:
        raise ConfigError(f"{path}: not a readable CSV ({exc})") from None
    if column is None:
        candidates = [c for c in table.columns if c != time_column]
        if len(candidates) != 1:
            raise ConfigError(
                f"[disturbance] column: {path} has columns {list(table.columns)}; say which"
            )
        column = candidates[0]
    names = [column] + ([time_column] if time_column else [])
    for name in names:
        if name not in table.columns:
            raise ConfigError(f"{path}: no column '{name}' (columns: {list(table.columns)})")
    values = _numeric(table[column], path, column)
    time = _numeric(table[time_column], path, time_column) if time_column else None
    if values.size == 0:
        raise ConfigError(f"{path}: no data rows")
    return time, values


def _numeric(series: object, path: Path, name: str) -> np.ndarray:
    import pandas as pd

    numbers = pd.to_numeric(series, errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(~np.isfinite(numbers))
    if bad.size:
        row = int(bad[0])
        raise ConfigError(
            f"{path}: row {row + 1} (line {row + 2}): column '{name}' is not a finite number "
            f"({plain(series.iloc[row])})"
        )
    return numbers


def _checked_csv(
    spec: DisturbanceSpec, n_steps: int, h: float
) -> tuple[np.ndarray | None, np.ndarray]:
    """(time or None, values) of a CSV disturbance, checked to cover a run of n_steps."""
    assert spec.path is not None
    time, values = read_csv_signal(spec.path, spec.column, spec.time_column)
    if time is None:
        if values.size < n_steps:
            raise ConfigError(
                f"{spec.path}: {values.size} rows, but the run needs {n_steps} "
                "(one per step; or give [disturbance] time_column)"
            )
        return None, values
    if np.any(np.diff(time) <= 0):
        raise ConfigError(f"{spec.path}: column '{spec.time_column}' must increase strictly")
    t_end = (n_steps - 1) * h  # the last step's start: d_N is held beyond the file
    if time[0] > 1e-12 or time[-1] < t_end - 1e-12:
        raise ConfigError(
            f"{spec.path}: time covers [{time[0]:g}, {time[-1]:g}] s, the run needs "
            f"[0, {t_end:g}] s"
        )
    return time, values


def _csv_on_grid(
    time: np.ndarray | None, values: np.ndarray, k: np.ndarray, t: np.ndarray
) -> np.ndarray:
    """The CSV signal at steps ``k`` (times ``t``): row k (the last row held), or interpolated."""
    if time is None:
        return values[np.minimum(k, values.size - 1)]
    return np.interp(t, time, values)


def sensor_noise(noise_std: float, n_steps: int, rng: np.random.Generator) -> np.ndarray:
    """Additive Gaussian noise on the measured acceleration, one sample per step."""
    return NoiseStream(noise_std, rng).chunk(0, n_steps)
