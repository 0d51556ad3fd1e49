"""Stochastic approximation optimizers: SPSA (4.1)-(4.2), NLSPSA (5.5)-(5.6), FDSA (4.9)-(4.10).

The loss is called as ``loss(theta, seed)``: ``theta`` a copy of the evaluation point and
``seed`` an int the loss should use for its own noise (``np.random.default_rng(seed)``), so
evaluations are independent of call order and can run in parallel (see `executor_evaluator`).

Randomness. One ``seed`` fixes the run: a `numpy.random.SeedSequence` is split into a stream
for the perturbations Δ_k and a stream for the loss seeds. The same seed gives bit-identical
histories, sequentially or with any evaluator.

Common random numbers (``common_random_numbers=True``): all evaluations of one iteration get
the same loss seed. The noise realisation common to θ_k + c_k Δ_k and θ_k - c_k Δ_k then
cancels in the difference (4.2) (exactly for additive noise independent of θ, to first order
for noise that varies smoothly with θ, e.g. the same disturbance record driving two closed
loops), so the gradient estimate has far less variance. The Δ stream is unchanged by the mode.

Iterates θ_k are clipped into [lower, upper] after each update; perturbed points may lie up to
c_k outside the bounds. An iteration whose update is not finite (e.g. a loss of inf or NaN from
an unstable candidate) raises `SimulationError` (``on_nonfinite="raise"``) or is rejected,
θ_{k+1} = θ_k (``"reject"``). With NLSPSA a one-sided inf still gives a finite step ±d.

Ask/tell. `ask` gives iteration k's evaluation points and seeds, `tell` takes the measured
losses and completes the iteration; `step`/`run` do this through an evaluator. An external
driver (the online scheme of section 5.3.2, where a running co-simulation measures (5.7) over
m samples per point) uses ask/tell directly.

History. A record is appended only when an iteration has completed, so an exception or a
KeyboardInterrupt during an evaluation leaves the history and θ consistent up to the last
completed iteration; the caller can write `History.to_dataframe()`. The pending proposal is
kept, so a resumed run continues exactly as an uninterrupted one.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from vco_cosim.errors import ConfigError, SimulationError, plain
from vco_cosim.tuning.gains import GainLike, as_gain, checked_gain

LossFunction = Callable[[np.ndarray, int], float]
Evaluator = Callable[[LossFunction, Sequence[np.ndarray], Sequence[int]], Sequence[float]]
NonFinitePolicy = Literal["raise", "reject"]

_SEED_HIGH = 2**63 - 1


def sequential_evaluator(
    loss: LossFunction, points: Sequence[np.ndarray], seeds: Sequence[int]
) -> list[float]:
    """Evaluate the loss at each point in turn."""
    return [float(loss(p, s)) for p, s in zip(points, seeds, strict=True)]


def executor_evaluator(executor: Any) -> Evaluator:
    """An evaluator using ``executor.map`` (concurrent.futures; the loss must be picklable
    for a process pool). Results are identical to `sequential_evaluator`."""

    def evaluate(loss: LossFunction, points: Sequence[np.ndarray], seeds: Sequence[int]):
        return [float(v) for v in executor.map(loss, points, seeds)]

    return evaluate


_MASK64 = (1 << 64) - 1


class SplitMix64:
    """SplitMix64 (Steele, Lea, Flood 2014): a 64-bit state advanced by a constant, then
    mixed; one word per call. Small enough to write in C (control/c/vco_ctl.c does), so a
    Python block and its C kernel draw the same perturbations bit for bit."""

    def __init__(self, seed: int) -> None:
        self.state = int(seed) & _MASK64

    def next_word(self) -> int:
        self.state = (self.state + 0x9E3779B97F4A7C15) & _MASK64
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
        return z ^ (z >> 31)

    def signs(self, p: int) -> np.ndarray:
        """Δ of p <= 64 components from one word: +1 where bit i is set, else -1."""
        if not 0 < p <= 64:
            raise ConfigError(f"SplitMix64 signs: 1..64 components per word, got {p}")
        word = self.next_word()
        return np.array([1.0 if (word >> i) & 1 else -1.0 for i in range(p)])


def saturate(step: np.ndarray, d: float) -> np.ndarray:
    """δ of (5.6): sgn(x_i) min(|x_i|, d) per component."""
    return np.sign(step) * np.minimum(np.abs(step), d)


@dataclass(frozen=True)
class Proposal:
    """Iteration k before evaluation: where to measure the loss, with which seeds."""

    k: int
    theta: np.ndarray  # θ_k
    a_k: float
    c_k: float
    points: np.ndarray  # (n_eval, p)
    seeds: tuple[int, ...]
    delta: np.ndarray | None  # Δ_k (SPSA only)


@dataclass(frozen=True)
class IterationRecord:
    """One completed iteration k: θ_k -> θ_{k+1}."""

    k: int
    theta: np.ndarray  # θ_k
    a_k: float
    c_k: float
    points: np.ndarray  # (n_eval, p) evaluation points
    seeds: tuple[int, ...]  # loss seed of each evaluation
    losses: np.ndarray  # (n_eval,) measured losses L̂
    gradient: np.ndarray  # ĝ_k (4.2) or ǧ_k (4.10)
    step: np.ndarray  # applied update: a_k ĝ_k, or δ(a_k ĝ_k) (5.6); zeros when rejected
    theta_next: np.ndarray  # θ_{k+1} after clipping into the bounds
    delta: np.ndarray | None  # Δ_k (SPSA only)
    rejected: bool


class History:
    """The completed iterations of one run."""

    def __init__(self, p: int, loss_labels: Sequence[str]) -> None:
        self.p = p
        self.loss_labels = tuple(loss_labels)
        self.records: list[IterationRecord] = []

    def __len__(self) -> int:
        return len(self.records)

    def append(self, record: IterationRecord) -> None:
        self.records.append(record)

    @property
    def n_evaluations(self) -> int:
        return sum(len(r.losses) for r in self.records)

    def thetas(self) -> np.ndarray:
        """θ_0 ... θ_n as an (n + 1, p) array (empty (0, p) before the first iteration)."""
        if not self.records:
            return np.empty((0, self.p))
        return np.vstack([r.theta for r in self.records] + [self.records[-1].theta_next])

    def losses(self) -> np.ndarray:
        """Measured losses, (n, n_eval)."""
        width = len(self.loss_labels)
        return np.array([r.losses for r in self.records], dtype=float).reshape(len(self), width)

    def to_dataframe(self) -> Any:
        """One row per iteration: k, a_k, c_k, θ_k, Δ_k, losses, ĝ_k, θ_{k+1}, rejected."""
        import pandas as pd

        rows = [self._row(r) for r in self.records]
        return pd.DataFrame(rows, columns=self._columns())

    def _columns(self) -> list[str]:
        idx = range(self.p)
        cols = ["k", "a_k", "c_k"] + [f"theta_{i}" for i in idx] + [f"delta_{i}" for i in idx]
        cols += [f"loss_{lbl}" for lbl in self.loss_labels] + ["loss_mean"]
        cols += [f"grad_{i}" for i in idx] + [f"theta_next_{i}" for i in idx]
        return cols + ["rejected"]

    def _row(self, r: IterationRecord) -> list[Any]:
        delta = r.delta if r.delta is not None else np.full(self.p, np.nan)
        row: list[Any] = [r.k, r.a_k, r.c_k, *r.theta, *delta, *r.losses, float(np.mean(r.losses))]
        return row + [*r.gradient, *r.theta_next, r.rejected]


def _finite_array(name: str, value: Any, p: int | None = None) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float)).copy()
    if arr.ndim != 1 or (p is not None and arr.size not in (1, p)):
        raise ConfigError(f"{name} must be a scalar or a vector of length {p}, got {plain(value)}")
    if p is not None:
        arr = np.broadcast_to(arr, (p,)).copy()
    return arr


def _bounds(lower: Any, upper: Any, theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = theta0.size
    lo = _finite_array("lower", -np.inf if lower is None else lower, p)
    hi = _finite_array("upper", np.inf if upper is None else upper, p)
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
        raise ConfigError("lower and upper bounds must not be NaN")
    if np.any(lo >= hi):
        raise ConfigError(f"bounds must satisfy lower < upper per component: {lo} vs {hi}")
    if np.any(theta0 < lo) or np.any(theta0 > hi):
        raise ConfigError(f"theta0 {theta0} is outside the bounds [{lo}, {hi}]")
    return lo, hi


class StochasticApproximation(ABC):
    """Common loop of (4.1)/(4.9)/(5.5): θ_{k+1} = clip(θ_k - δ(a_k g_k))."""

    def __init__(
        self,
        loss: LossFunction,
        theta0: Sequence[float] | np.ndarray,
        a: GainLike,
        c: GainLike,
        *,
        lower: float | Sequence[float] | None = None,
        upper: float | Sequence[float] | None = None,
        d: float | None = None,
        seed: int | np.random.SeedSequence | None = None,
        common_random_numbers: bool = False,
        evaluator: Evaluator | None = None,
        on_nonfinite: NonFinitePolicy = "raise",
    ) -> None:
        theta = _finite_array("theta0", theta0)
        if theta.size == 0 or not np.all(np.isfinite(theta)):
            raise ConfigError(f"theta0 must be a non-empty finite vector, got {plain(theta0)}")
        if d is not None and (not math.isfinite(float(d)) or float(d) <= 0.0):
            raise ConfigError(f"d must be a finite positive number, got {plain(d)}")
        if on_nonfinite not in ("raise", "reject"):
            raise ConfigError(f"on_nonfinite must be 'raise' or 'reject', got {on_nonfinite!r}")
        self.lower, self.upper = _bounds(lower, upper, theta)
        self.loss = loss
        self.a_gain = as_gain(a, "a")
        self.c_gain = as_gain(c, "c")
        self.d = None if d is None else float(d)
        self.common_random_numbers = bool(common_random_numbers)
        self.evaluator = evaluator or sequential_evaluator
        self.on_nonfinite = on_nonfinite
        self._init_random(seed)
        self._theta = theta
        self._k = 0
        self._pending: Proposal | None = None
        self.history = History(theta.size, self._labels(theta.size))

    def _init_random(self, seed: int | np.random.SeedSequence | None) -> None:
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        self.seed_sequence = ss  # ss.entropy reproduces a run started with seed=None
        delta_ss, noise_ss = ss.spawn(2)
        self._delta_rng = np.random.Generator(np.random.PCG64(delta_ss))
        self._noise_rng = np.random.Generator(np.random.PCG64(noise_ss))

    @property
    def p(self) -> int:
        return self._theta.size

    @property
    def theta(self) -> np.ndarray:
        """The current iterate θ_k (a copy)."""
        return self._theta.copy()

    @property
    def k(self) -> int:
        """Number of completed iterations."""
        return self._k

    @property
    @abstractmethod
    def evaluations_per_iteration(self) -> int: ...

    @abstractmethod
    def _labels(self, p: int) -> tuple[str, ...]: ...

    @abstractmethod
    def _points(self, theta: np.ndarray, c_k: float) -> tuple[np.ndarray, np.ndarray | None]:
        """Evaluation points (n_eval, p) and the perturbation Δ_k (or None)."""

    @abstractmethod
    def _gradient(self, losses: np.ndarray, c_k: float, delta: np.ndarray | None) -> np.ndarray:
        """Gradient estimate from the measured losses."""

    def _seeds(self) -> tuple[int, ...]:
        n = self.evaluations_per_iteration
        drawn = self._noise_rng.integers(0, _SEED_HIGH, size=n, dtype=np.int64)
        if self.common_random_numbers:
            drawn[:] = drawn[0]
        return tuple(int(s) for s in drawn)

    def _update(self, gradient: np.ndarray, a_k: float) -> tuple[np.ndarray, bool]:
        with np.errstate(invalid="ignore", over="ignore"):
            step = a_k * gradient
            if self.d is not None:
                step = saturate(step, self.d)
        if np.all(np.isfinite(step)):
            return step, False
        if self.on_nonfinite == "raise":
            raise SimulationError(
                f"SPSA iteration k={self._k}: non-finite update at theta={self._theta} "
                f"(gradient {gradient}); use on_nonfinite='reject' or a bounded step d"
            )
        return np.zeros_like(step), True

    def ask(self) -> Proposal:
        """The evaluation points of iteration k (the same proposal until `tell` is called)."""
        if self._pending is None:
            k, theta = self._k, self._theta
            a_k = checked_gain(self.a_gain, "a_k", k)
            c_k = checked_gain(self.c_gain, "c_k", k)
            points, delta = self._points(theta, c_k)
            self._pending = Proposal(
                k=k, theta=_ro(theta), a_k=a_k, c_k=c_k, points=_ro(points),
                seeds=self._seeds(), delta=None if delta is None else _ro(delta),
            )  # fmt: skip
        return self._pending

    def tell(self, losses: Sequence[float] | np.ndarray) -> IterationRecord:
        """Complete iteration k with the measured losses at ``ask().points`` (in order)."""
        prop = self._pending
        if prop is None:
            raise SimulationError("tell() called without a pending ask()")
        values = np.asarray(losses, dtype=float).reshape(-1)
        if values.size != len(prop.points):
            raise SimulationError(f"got {values.size} losses for {len(prop.points)} points")
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            gradient = self._gradient(values, prop.c_k, prop.delta)
        step, rejected = self._update(gradient, prop.a_k)
        theta_next = np.clip(prop.theta - step, self.lower, self.upper)
        record = IterationRecord(
            k=prop.k, theta=prop.theta, a_k=prop.a_k, c_k=prop.c_k, points=prop.points,
            seeds=prop.seeds, losses=_ro(values), gradient=_ro(gradient), step=_ro(step),
            theta_next=_ro(theta_next), delta=prop.delta, rejected=rejected,
        )  # fmt: skip
        self.history.append(record)
        self._theta, self._k, self._pending = theta_next, prop.k + 1, None
        return record

    def step(self) -> IterationRecord:
        """Run one iteration through the evaluator (`ask`, evaluate, `tell`)."""
        prop = self.ask()
        points = [pt.copy() for pt in prop.points]
        return self.tell(self.evaluator(self.loss, points, prop.seeds))

    def run(
        self,
        n_iterations: int,
        callback: Callable[[IterationRecord], bool | None] | None = None,
        progress: bool = False,
    ) -> History:
        """Run C_stop = n_iterations further iterations, or until ``callback(record)`` is True."""
        if isinstance(n_iterations, bool) or not isinstance(n_iterations, int | np.integer):
            raise ConfigError(f"C_stop (n_iterations) must be an integer, got {n_iterations!r}")
        if n_iterations < 0:
            raise ConfigError(f"C_stop (n_iterations) must be >= 0, got {n_iterations}")
        for _ in _progress(int(n_iterations), progress, type(self).__name__):
            record = self.step()
            if callback is not None and callback(record):
                break
        return self.history


def _progress(n: int, enabled: bool, name: str) -> Any:
    if not enabled:
        return range(n)
    from tqdm import tqdm

    return tqdm(range(n), desc=name, unit="it")


def _ro(arr: np.ndarray) -> np.ndarray:
    """A read-only copy."""
    out = np.array(arr, dtype=float)
    out.flags.writeable = False
    return out


class SPSA(StochasticApproximation):
    """Two-sided SPSA (4.1)-(4.2) with Bernoulli ±1 perturbations Δ_k: two losses per iteration.

    ``a``/``c``: numbers (constant gains, Table 5.1) or callables k -> gain such as
    `StandardAGain`/`StandardCGain` ((4.7)-(4.8), Table 4.2). ``d`` turns it into NLSPSA.
    """

    @property
    def evaluations_per_iteration(self) -> int:
        return 2

    def _labels(self, p: int) -> tuple[str, ...]:
        return ("plus", "minus")

    def _points(self, theta: np.ndarray, c_k: float) -> tuple[np.ndarray, np.ndarray]:
        delta = 2.0 * self._delta_rng.integers(0, 2, size=theta.size).astype(float) - 1.0
        return np.vstack([theta + c_k * delta, theta - c_k * delta]), delta

    def _gradient(self, losses: np.ndarray, c_k: float, delta: np.ndarray | None) -> np.ndarray:
        assert delta is not None
        return (losses[0] - losses[1]) / (2.0 * c_k) / delta


class NLSPSA(SPSA):
    """Norm-limited SPSA (5.5)-(5.6): each component of the update a_k ĝ_k saturated at ±d."""

    def __init__(self, loss: LossFunction, theta0: Any, a: GainLike, c: GainLike, *,
                 d: float, **kwargs: Any) -> None:  # fmt: skip
        if d is None:
            raise ConfigError("d must be given for NLSPSA (the update limit of (5.6))")
        super().__init__(loss, theta0, a, c, d=d, **kwargs)


class FDSA(StochasticApproximation):
    """Finite-difference SA (4.9)-(4.10): 2p losses per iteration (θ_k ± c_k e_i)."""

    @property
    def evaluations_per_iteration(self) -> int:
        return 2 * self.p

    def _labels(self, p: int) -> tuple[str, ...]:
        return tuple(f"{s}_{i}" for i in range(p) for s in ("plus", "minus"))

    def _points(self, theta: np.ndarray, c_k: float) -> tuple[np.ndarray, None]:
        eye = np.eye(theta.size) * c_k
        rows = [theta + s * eye[i] for i in range(theta.size) for s in (1.0, -1.0)]
        return np.vstack(rows), None

    def _gradient(self, losses: np.ndarray, c_k: float, delta: np.ndarray | None) -> np.ndarray:
        return (losses[0::2] - losses[1::2]) / (2.0 * c_k)
