"""Disturbance and sensor-noise signals, sampled on the communication grid.

A disturbance is generated once, before the run, as the samples d_0 .. d_N at t_k = k h
(N + 1 values for N steps, so that the slope over the last step is known). Random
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
    t = np.arange(n_steps + 1) * h
    kind = spec.kind
    if kind == "none":
        return np.zeros_like(t)
    if kind == "white-noise":
        return spec.mean + math.sqrt(spec.variance) * rng.standard_normal(t.size)
    if kind == "sine":
        return spec.amplitude * np.sin(2.0 * np.pi * spec.frequency * t + spec.phase)
    if kind == "sweep":
        return _sweep(spec, t, n_steps * h, band)
    if kind == "csv":
        return spec.scale * csv_samples(spec, t)
    raise ConfigError(f"[disturbance] kind: unknown kind {kind!r}")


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


def csv_samples(spec: DisturbanceSpec, t: np.ndarray) -> np.ndarray:
    """CSV values on the grid: interpolated in time, or one row per step."""
    assert spec.path is not None
    time, values = read_csv_signal(spec.path, spec.column, spec.time_column)
    if time is None:
        if values.size < t.size - 1:
            raise ConfigError(
                f"{spec.path}: {values.size} rows, but the run needs {t.size - 1} "
                "(one per step; or give [disturbance] time_column)"
            )
        out = np.empty(t.size)
        n = min(values.size, t.size)
        out[:n] = values[:n]
        out[n:] = values[-1]
        return out
    if np.any(np.diff(time) <= 0):
        raise ConfigError(f"{spec.path}: column '{spec.time_column}' must increase strictly")
    if time[0] > t[0] + 1e-12 or time[-1] < t[-2] - 1e-12:
        raise ConfigError(
            f"{spec.path}: time covers [{time[0]:g}, {time[-1]:g}] s, the run needs "
            f"[0, {t[-2]:g}] s"
        )
    return np.interp(t, time, values)


def sensor_noise(noise_std: float, n_steps: int, rng: np.random.Generator) -> np.ndarray:
    """Additive Gaussian noise on the measured acceleration, one sample per step."""
    if noise_std == 0.0:
        return np.zeros(n_steps)
    return noise_std * rng.standard_normal(n_steps)
