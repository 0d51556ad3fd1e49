"""VCO-LQR-A: the VCO-based LQR with online SPSA self-tuning of its gain (thesis chapter 5).

Initial controller (5.1)-(5.4): K_initial from Q_initial = diag{1, 1, 1.2, 1},
R_initial = 1e-4, and the Kalman filter on (2.8) of the ``lqr`` kind. Online tuning
(section 5.3.2, Fig. 5.1): K_{k,i} = (1 + θ_{k,i}) K_initial,i (5.8); iteration k applies
θ_k + c Δ_k for m samples, then θ_k - c Δ_k for m samples, measuring
L̂ = (1/fs) Σ_{j=1}^{m} y(j)² (5.7) over each, and NLSPSA (5.5)-(5.6) with the constant
gains of Table 5.1 (a = 1e-3, c = 0.06, d = 0.05, θ ∈ [-0.7, 0.7], θ_0 = 0) updates θ.
The m samples of an evaluation are the steps whose command is computed with its gain.

Observer and gain are separate, so K can change at any sample. The observer is the
continuous Kalman predictor of the ``lqr`` design,
``x̂' = A_o x̂ + B_u u + L y`` (A_o = A - L Cy, B_u = B2 - L Du), integrated by the trapezoidal
rule (the Tustin discretisation of the ``lqr`` kind) with the applied command u = K x̂:

    (I - T/2 (A_o + B_u K_k)) x̂_k = s_{k-1} + T/2 L y_k,      u_k = K_k x̂_k,
    s_k = (I + T/2 A_o) x̂_k + T/2 (L y_k + B_u u_k).

For a fixed K this is exactly the Tustin realisation of the ``lqr`` compensator (state s),
so with θ ≡ 0 the block reproduces the ``lqr`` controller's commands; for each K the block
also exposes its current linear realisation (:meth:`AdaptiveLQRController.linear_matrices`)
for interval-wise fast loops that carry the state s.

Stability guard (beyond the thesis, Remark 5.3; ``guard=True``): an update θ_{k+1} whose
sampled closed loop with the design plant (2.8), the observer and the updated gain has a
pole on or outside the unit circle (:func:`design_loop_radius`) is rejected (θ stays) and
recorded in the history (``guard_rejected``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from vco_cosim.control.design import (
    register,
    reject_unknown,
    require_nyquist,
    take_band,
    take_bool,
    take_float,
    take_floats,
)
from vco_cosim.control.discrete import tustin
from vco_cosim.control.kalman import DEFAULT_NOISE_RATIO, kalman_gain
from vco_cosim.control.lqr import closed_loop_design_poles, lqg_compensator, lqr_gain
from vco_cosim.errors import DesignError, SimulationError, plain
from vco_cosim.tuning.gains import TABLE_5_1
from vco_cosim.tuning.spsa import NLSPSA, SplitMix64
from vco_cosim.vco.model import DesignPlant, design_plant
from vco_cosim.vco.params import ActuatorParams, VCOParams

if TYPE_CHECKING:  # pandas loads only when a history is read (a run's worker never does)
    import pandas as pd

#: Q_initial, R_initial of section 5.2
Q_INITIAL = (1.0, 1.0, 1.2, 1.0)
R_INITIAL = 1.0e-4


@dataclass(frozen=True)
class OnlineTuning:
    """Table 5.1: constant-gain NLSPSA settings, and the stability guard switch."""

    a: float = TABLE_5_1.a
    c: float = TABLE_5_1.c
    d: float = TABLE_5_1.d
    m: int = TABLE_5_1.m
    lower: float = TABLE_5_1.lower
    upper: float = TABLE_5_1.upper
    theta0: tuple[float, ...] = TABLE_5_1.theta0
    seed: int = 0
    guard: bool = False
    relative: bool = False  # True: SPSA sees L̂± / mean(L̂+, L̂-), so a is scale-free
    enabled: bool = True  # False: θ stays at θ0 (a fixed gain (1 + θ0) K_initial)


def samples_per_iteration(m: int) -> int:
    """Samples one online NLSPSA iteration takes: (5.7) is measured over m samples at
    θ_k + c Δ_k and over m more at θ_k - c Δ_k before (5.5)-(5.6) update θ and (5.8) the
    gain, so 2 m."""
    return 2 * m


def run_length_problem(m: int, n_samples: int, run: str = "") -> str:
    """Why a run of ``n_samples`` (described by ``run``) cannot adapt with evaluations of
    ``m`` samples, or "": shorter than one iteration (:func:`samples_per_iteration`), θ
    never leaves θ_0."""
    need = samples_per_iteration(m)
    if n_samples >= need:
        return ""
    return (
        f"m = {m}: one SPSA iteration (5.5)-(5.8) needs 2 m = {need} samples, the run has "
        f"{n_samples}{f' ({run})' if run else ''}: the gain would never adapt; lower m to "
        f"at most {n_samples // 2} or lengthen the run"
    )


def design_loop_radius(plant: DesignPlant, K: np.ndarray, L: np.ndarray, Ts: float) -> float:
    """Spectral radius of the sampled closed loop of the design plant (2.8), the observer
    and the gain K, with the plant sampled by the compensator's own (Tustin) map.

    The Tustin-sampled loop is the bilinear image of the continuous design loop, so its
    poles are z = (1 + s Ts/2) / (1 - s Ts/2) of ``closed_loop_design_poles``. (The ZOH
    plant with the physical one-sample feedthrough delay is no test here: the Tustin
    compensator cancels the VCO feedthrough Du within the sample, and that pairing has
    a radius of 1.0001 already at θ = 0.)
    """
    s_poles = closed_loop_design_poles(plant, np.asarray(K).reshape(1, -1), L)
    z = (1.0 + 0.5 * Ts * s_poles) / (1.0 - 0.5 * Ts * s_poles)
    return float(np.max(np.abs(z)))


def gauss_jordan_inverse(matrix: np.ndarray) -> np.ndarray:
    """The inverse by Gauss-Jordan elimination with partial pivoting, in the operation order
    of the C kernel's (control/c/vco_ctl.c ``invert``): the observer matrix of a gain is
    ill-conditioned (T/2 A_o has entries ~1e6), and any two inverses differ by ~cond x eps;
    the same algorithm makes the Python block and the kernel agree to the last bits."""
    a = [[float(v) for v in row] for row in matrix]
    n = len(a)
    inv = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    for k in range(n):
        piv = k
        for i in range(k + 1, n):
            if abs(a[i][k]) > abs(a[piv][k]):
                piv = i
        if a[piv][k] == 0.0:
            return np.full((n, n), np.nan)  # singular: the commands turn NaN, the run stops
        a[k], a[piv], inv[k], inv[piv] = a[piv], a[k], inv[piv], inv[k]
        d = a[k][k]
        a[k] = [v / d for v in a[k]]
        inv[k] = [v / d for v in inv[k]]
        for i in range(n):
            if i != k:
                f = a[i][k]
                a[i] = [v - f * w for v, w in zip(a[i], a[k], strict=True)]
                inv[i] = [v - f * w for v, w in zip(inv[i], inv[k], strict=True)]
    return np.array(inv)


class _GuardedNLSPSA(NLSPSA):
    """NLSPSA whose update is rejected when ``accept(θ_{k+1})`` is False, with Δ_k drawn
    from SplitMix64 (one word per iteration, seeded by the tuning's seed), as the C kernel
    (control/c/vco_ctl.c) draws them: both give the same sequence bit for bit."""

    def __init__(self, *args: Any, accept: Any = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.accept = accept
        self.guard_rejections: list[int] = []
        self.signs = SplitMix64(int(kwargs["seed"]))

    def _points(self, theta: np.ndarray, c_k: float) -> tuple[np.ndarray, np.ndarray]:
        delta = self.signs.signs(theta.size)
        return np.vstack([theta + c_k * delta, theta - c_k * delta]), delta

    def _update(self, gradient: np.ndarray, a_k: float) -> tuple[np.ndarray, bool]:
        step, rejected = super()._update(gradient, a_k)
        if rejected or self.accept is None:
            return step, rejected
        candidate = np.clip(self._theta - step, self.lower, self.upper)
        if self.accept(candidate):
            return step, False
        self.guard_rejections.append(self._k)
        return np.zeros_like(step), True


def _no_loss(theta: np.ndarray, seed: int) -> float:
    raise SimulationError("the online SPSA is driven by ask/tell from the running loop")


class AdaptiveLQRController:
    """VCO-LQR-A as a controller block: ``sample_time``, ``reset()``, ``step(y) -> u``.

    After a run, :attr:`history` (one row per SPSA iteration) and :attr:`evaluations`
    (one row per m-sample evaluation of (5.7)) are DataFrames.
    """

    kind = "adaptive-lqr"

    def __init__(
        self,
        plant: DesignPlant,
        K_initial: np.ndarray,
        L: np.ndarray,
        sample_time: float,
        tuning: OnlineTuning | None = None,
        meta: dict[str, Any] | None = None,
    ) -> None:
        self.plant = plant
        self.K_initial = np.asarray(K_initial, dtype=float).reshape(1, -1)
        self.L = np.asarray(L, dtype=float).reshape(-1, 1)
        self.sample_time = float(sample_time)
        self.tuning = tuning or OnlineTuning()
        if self.tuning.m < 1:
            raise DesignError(f"m must be >= 1, got {self.tuning.m}")
        self.meta = dict(meta or {})
        self._obs_a = plant.A - self.L @ plant.Cy
        self._obs_bu = plant.B2 - self.L * plant.Du
        self.reset()

    def to_dict(self) -> dict[str, Any]:
        """controller.json content: ``kernel`` (the C kernel's exact parameters: plant,
        observer, K_initial and the online tuning), from which ``export`` builds the law."""
        from vco_cosim.control.cexport import kernel_entry

        return {
            "kind": self.kind,
            "sample_time": self.sample_time,
            "kernel": kernel_entry(self),
            "design": self.meta,
        }

    # --- gains -------------------------------------------------------------------------

    def gain(self, theta: np.ndarray) -> np.ndarray:
        """K = (1 + θ) K_initial, componentwise (5.8)."""
        return (1.0 + np.asarray(theta, dtype=float).reshape(1, -1)) * self.K_initial

    def linear_matrices(self, theta: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """Tustin realisation (A, B, C, D) of the compensator for gain K(θ), state s."""
        k = self.gain(self.theta_applied if theta is None else theta)
        comp = lqg_compensator(self.plant, k, self.L)
        ad, bd, cd, dd = tustin(comp.A, comp.B, comp.C, comp.D, self.sample_time)
        return ad, bd, cd, dd

    def is_design_stable(self, theta: np.ndarray) -> bool:
        """The stability guard's test for θ (Remark 5.3, see the module docstring)."""
        return design_loop_radius(self.plant, self.gain(theta), self.L, self.sample_time) < 1.0

    def _set_gain(self, theta: np.ndarray) -> None:
        self._theta_applied = np.asarray(theta, dtype=float).copy()
        self._m_inv = None  # built by the next step (compiled loops never need it)
        self._version += 1

    def _observer_gain(self) -> np.ndarray:
        """(I - T/2 (A_o + B_u K))^-1 of the applied gain (and K itself in ``_k``)."""
        if self._m_inv is None:
            k = self.gain(self._theta_applied)
            h = 0.5 * self.sample_time
            n = self._obs_a.shape[0]
            self._k = k[0].copy()
            self._m_inv = gauss_jordan_inverse(np.eye(n) - h * (self._obs_a + self._obs_bu @ k))
        return self._m_inv

    # --- the block ---------------------------------------------------------------------

    def reset(self) -> None:
        """Zero the observer, restart the online SPSA at θ0, clear the records."""
        t = self.tuning
        accept = self.is_design_stable if t.guard else None
        self._optimizer = _GuardedNLSPSA(
            _no_loss, np.array(t.theta0, dtype=float), t.a, t.c, d=t.d, lower=t.lower,
            upper=t.upper, seed=t.seed, accept=accept, on_nonfinite="reject",
        )  # fmt: skip
        self._s = np.zeros(self._obs_a.shape[0])
        self._version = 0
        self._sample = 0
        self._acc = 0.0
        self._values: list[float] = []
        self._eval_rows: list[dict[str, Any]] = []
        self._proposal = self._optimizer.ask() if t.enabled else None
        self._side = 0
        self._unsettled: list[float] = []  # sums of replay, their evaluations not closed
        self._kernel_theta: np.ndarray | None = None
        self._set_gain(self._point())

    def _point(self) -> np.ndarray:
        if self._proposal is None:
            return np.array(self.tuning.theta0, dtype=float)
        return np.asarray(self._proposal.points[self._side], dtype=float)

    @property
    def state(self) -> np.ndarray:
        return self._s.copy()

    @property
    def theta_applied(self) -> np.ndarray:
        """θ of the gain the block applies now (the current evaluation's point)."""
        self._settle()
        return self._theta_applied.copy()

    @state.setter
    def state(self, value: np.ndarray) -> None:
        self._s = np.asarray(value, dtype=float).copy()

    def require_samples(self, n_samples: int) -> None:
        """DesignError when a run of ``n_samples`` is too short to adapt (with tuning on)."""
        problem = run_length_problem(self.tuning.m, n_samples) if self.tuning.enabled else ""
        if problem:
            raise DesignError(problem)

    @property
    def samples_to_switch(self) -> int:
        """Steps left until the gain changes (end of the current evaluation interval)."""
        self._settle()
        return self.tuning.m - (self._sample % self.tuning.m)

    def step(self, y: float) -> float:
        """Observer update with y_k, u_k = K x̂_k; closes an evaluation every m samples."""
        if not math.isfinite(y):
            raise SimulationError(f"controller input y is not finite ({plain(y)})")
        self._settle()
        h = 0.5 * self.sample_time
        x_hat = self._observer_gain() @ (self._s + h * self.L[:, 0] * y)
        u = float(self._k @ x_hat)
        self._s = x_hat + h * (self._obs_a @ x_hat + self.L[:, 0] * y + self._obs_bu[:, 0] * u)
        self._acc += y * y
        self._sample += 1
        if self._sample % self.tuning.m == 0:
            self._close_evaluation()
        return u

    def advance(self, y: np.ndarray, s_end: np.ndarray) -> None:
        """For interval-wise fast loops: the measured y of the next steps (at most
        ``samples_to_switch``, run with :meth:`linear_matrices`) and the state s after them.
        Closes the evaluation when the interval is complete, as ``step`` would."""
        y = np.asarray(y, dtype=float)
        self._settle()
        if not 0 < y.size <= self.samples_to_switch:
            raise SimulationError(
                f"advance takes 1..{self.samples_to_switch} samples, got {y.size}"
            )
        self._acc += float(np.dot(y, y))
        self._sample += y.size
        self._s = np.asarray(s_end, dtype=float).copy()
        if self._sample % self.tuning.m == 0:
            self._close_evaluation()

    def close_window(self, sum_y2: float, n_samples: int) -> np.ndarray:
        """For compiled loops that run the observer (control/c/vco_ctl.c, external tuning):
        the sum of y² over the next ``n_samples`` samples (at most ``samples_to_switch``);
        closes the evaluation when the interval is complete, as ``step`` would. The gain's
        θ to apply from the next sample on."""
        self._settle()
        if not 0 < n_samples <= self.samples_to_switch:
            raise SimulationError(
                f"close_window takes 1..{self.samples_to_switch} samples, got {n_samples}"
            )
        self._acc += sum_y2
        self._sample += n_samples
        if self._sample % self.tuning.m == 0:
            self._close_evaluation()
        return self._theta_applied.copy()

    def replay(self, y: np.ndarray, theta: np.ndarray | None = None) -> None:
        """For compiled loops whose kernel tuned itself over a whole run (control/c/vco_ctl.c
        without the guard, which tests stability by Routh-Hurwitz instead of eigenvalues):
        the measured y of the run from its reset on. Every complete evaluation is closed
        with Σ y² in the kernel's order (sequential), as ``step`` would, when the block is
        next used or its records read; ``theta``: the kernel's iterate θ_k at the end of a
        run that completed, :attr:`theta` until then (the NLSPSA (5.5)-(5.6) of the block
        and of the kernel agree to rounding: tests/tuning/test_rig_loop.py)."""
        self._unsettled += sequential_sums(y, self.tuning.m).tolist()
        self._kernel_theta = None if theta is None else np.array(theta, dtype=float)

    def _settle(self) -> None:
        """Close the evaluations :meth:`replay` left open."""
        if self._unsettled:
            values, self._unsettled, self._kernel_theta = self._unsettled, [], None
            for value in values:
                self.close_window(value, self.tuning.m)

    def _close_evaluation(self) -> None:
        value = self._acc * self.sample_time  # (5.7): (1/fs) Σ y²
        m = self.tuning.m
        self._eval_rows.append({
            "evaluation": len(self._eval_rows), "iteration": self._optimizer.k,
            "side": "plus" if self._side == 0 else "minus",
            "t_start": (self._sample - m) * self.sample_time,
            "t_end": self._sample * self.sample_time, "L": value,
            **{f"theta_{i + 1}": v for i, v in enumerate(self._theta_applied)},
        })  # fmt: skip
        self._acc = 0.0
        if self._proposal is None:
            return
        self._values.append(value)
        if self._side == 0:
            self._side = 1
        else:
            self._optimizer.tell(_scaled(self._values, self.tuning.relative))
            self._values, self._side = [], 0
            self._proposal = self._optimizer.ask()
        self._set_gain(self._point())

    # --- records -----------------------------------------------------------------------

    @property
    def optimizer(self) -> _GuardedNLSPSA:
        """The online NLSPSA (its state and history)."""
        self._settle()
        return self._optimizer

    @property
    def theta(self) -> np.ndarray:
        """The current iterate θ_k."""
        if self._unsettled and self._kernel_theta is not None:
            return self._kernel_theta.copy()
        return self.optimizer.theta

    @property
    def history(self) -> pd.DataFrame:
        """One row per completed SPSA iteration: θ_k, Δ_k, L̂±, θ_{k+1}, rejections (with
        ``relative`` the L̂± SPSA was told, divided by their mean; raw in ``evaluations``)."""
        frame = self.optimizer.history.to_dataframe()
        guard = set(self._optimizer.guard_rejections)
        frame["guard_rejected"] = frame["k"].isin(guard)
        frame.insert(1, "t_end", (frame["k"] + 1) * 2 * self.tuning.m * self.sample_time)
        return frame

    @property
    def evaluations(self) -> pd.DataFrame:
        """One row per m-sample evaluation: iteration, side, time span, L̂ (5.7), θ applied."""
        import pandas as pd

        self._settle()
        return pd.DataFrame(self._eval_rows)


def sequential_sums(y: np.ndarray, m: int) -> np.ndarray:
    """Σ y² over each complete m-sample window of y, summed in sample order from 0.0 (the
    C kernel's order, so the same bits; np.sum adds pairwise)."""
    y = np.asarray(y, dtype=float)
    squares = np.square(y[: (y.size // m) * m]).reshape(-1, m)
    sums = np.zeros(squares.shape[0])
    for j in range(m):  # all windows at once, one sample after the other
        sums += squares[:, j]
    return sums


def _scaled(values: list[float], relative: bool) -> list[float]:
    """The losses SPSA is told: L̂± as measured, or (``relative``, beyond the thesis)
    divided by their mean, so the gradient estimate is that of ln L and a step a ĝ no
    longer scales with the vibration level (a user's structure, a different disturbance)."""
    mean = 0.5 * (values[0] + values[1])
    if not relative or not (math.isfinite(mean) and mean > 0.0):
        return values
    return [v / mean for v in values]


def build_adaptive(
    q: list[float],
    r: float,
    noise_ratio: float,
    sample_time: float,
    actuator: ActuatorParams,
    vco: VCOParams,
    tuning: OnlineTuning,
    meta: dict[str, Any] | None = None,
) -> AdaptiveLQRController:
    """K_initial (5.3)-(5.4) + the Kalman filter on (2.8), wrapped as VCO-LQR-A."""
    plant = design_plant(actuator, vco)
    lqr = lqr_gain(plant, np.array(q), r)
    kf = kalman_gain(plant, noise_ratio)
    info = {"K_initial": lqr.K[0].tolist(), "L": kf.L[:, 0].tolist(), **(meta or {})}
    return AdaptiveLQRController(plant, lqr.K, kf.L, sample_time, tuning, info)


def _take_int(params: dict[str, Any], key: str, default: int) -> int:
    value = params.pop(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise DesignError(f"parameter {key!r} must be an integer, got {plain(value)}")
    return int(value)


@register("adaptive-lqr")
def design_adaptive_lqr(
    params: dict[str, Any], sample_time: float, actuator: ActuatorParams, vco: VCOParams
) -> AdaptiveLQRController:
    """VCO-LQR-A. params: Q (default Q_initial), R (1e-4), noise_ratio, band_hz, and the
    online tuning a, c, d, m, lower, upper, theta0 (Table 5.1), seed, guard (bool),
    relative (bool: loss-normalised step, beyond the thesis)."""
    p = dict(params)
    q = take_floats(p, "Q", 4, list(Q_INITIAL))
    r = take_float(p, "R", R_INITIAL)
    ratio = take_float(p, "noise_ratio", DEFAULT_NOISE_RATIO)
    band = take_band(p)
    t = OnlineTuning()
    tuning = OnlineTuning(
        a=take_float(p, "a", t.a), c=take_float(p, "c", t.c), d=take_float(p, "d", t.d),
        m=_take_int(p, "m", t.m), lower=float(p.pop("lower", t.lower)),
        upper=float(p.pop("upper", t.upper)),
        theta0=tuple(float(v) for v in p.pop("theta0", t.theta0)),
        seed=_take_int(p, "seed", t.seed), guard=take_bool(p, "guard", False),
        relative=take_bool(p, "relative", False),
    )  # fmt: skip
    reject_unknown(p, "adaptive-lqr")
    require_nyquist(sample_time, band)
    meta = {"method": "VCO-LQR-A (5.1)-(5.8), NLSPSA (5.5)-(5.6)", "Q": q, "R": r,
            "noise_ratio": ratio, "band_hz": list(band), "tuning": tuning.__dict__}  # fmt: skip
    return build_adaptive(q, r, ratio, sample_time, actuator, vco, tuning, meta)
