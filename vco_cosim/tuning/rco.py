"""Offline tuning of the VCO-based LQR with the RCO and SPSA (thesis Fig. 4.2, section 4.6).

θ -> ψ = Ψ0 abs(θ) (4.12)/(4.15) with Ψ0 = diag{Q0, R0}, Q0 = diag{1, 1, 1, 1}, R0 = 1;
ψ -> Q = diag(ψ1..ψ4), R = ψ5 -> LQR (4.16)-(4.17) with the project's Kalman filter (only
Q and R change, the filter is designed once) -> the loss (4.18)

    J = (1/N) (W_y Σ y_n² + W_u Σ u_n²),   W_y = W_u = 1,

from a closed-loop run of actuator + RCO (Table 4.1), 2.56 s at 20 kHz, unit-variance white
disturbance; SPSA with the gains of Table 4.2. Loss modes:

- ``"simulated"``: the run on the linear-rig fast path (:mod:`.linear_rig`), equal to the
  FMU co-simulation for the same seed;
- ``"exact"``: the expectation of (4.18) over the disturbance for the same N samples,
  by Lyapunov equations (:mod:`.exact_loss`), noise-free (beyond the thesis);
- ``"fmu"``: the FMU co-simulation itself (any rig, also non-linear or foreign ones).

The tuned ψ (:func:`select_trial`): ``"best"`` (default) keeps the trial whose final θ has
the lowest expected J, as an engineer keeps the best of several SPSA restarts; ``"mean"``
designs from the mean of the trials' final ψ, as Table 4.3 reports. Both are recorded.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from vco_cosim.atomic import write_csv
from vco_cosim.control.base import DiscreteStateSpaceController
from vco_cosim.control.kalman import DEFAULT_NOISE_RATIO, kalman_gain
from vco_cosim.control.lqr import Compensator, discretize, lqg_compensator, lqr_gain
from vco_cosim.control.riccati import siso_gain_unrefined
from vco_cosim.errors import ConfigError, DesignError, plain
from vco_cosim.tomlfile import read_toml
from vco_cosim.tuning.exact_loss import finite_horizon_expected_loss
from vco_cosim.tuning.fast_loss import closed_loop_losses
from vco_cosim.tuning.gains import TABLE_4_2, OfflineSettings, Parametrization
from vco_cosim.tuning.lean_design import LeanPlant, lean_loop
from vco_cosim.tuning.linear_rig import LinearRig, limit_blas_threads
from vco_cosim.tuning.spsa import SPSA, LossFunction, sequential_evaluator
from vco_cosim.vco.model import design_plant
from vco_cosim.vco.params import ActuatorParams, VCOParams

LossMode = Literal["simulated", "exact", "fmu"]
#: disturbance records of the loss evaluations: a new one for every evaluation
#: ("independent"), one per iteration shared by θ ± cΔ (common random numbers, "common"),
#: or one per trial for every evaluation (a noise block with a fixed seed, "fixed")
NoiseMode = Literal["independent", "common", "fixed"]
NOISE_MODES = ("independent", "common", "fixed")
PSI0 = (1.0, 1.0, 1.0, 1.0, 1.0)  # Q0 = diag{1,1,1,1}, R0 = 1 (section 4.6.1)
RCO_DURATION = 2.56  # s (section 4.6.3)
PSI_NAMES = ("q1", "q2", "q3", "q4", "r")
THETA_NAMES = tuple(f"theta_{i + 1}" for i in range(5))
#: the tuned ψ: the best trial's final ψ, or the mean of all trials' (Table 4.3)
SelectMode = Literal["best", "mean"]
SELECT_MODES = ("best", "mean")
SELECT_SEEDS = 8  # fresh disturbance records per trial when E[J] has no exact form


# --------------------------------------------------------------------------- design


@dataclass(frozen=True)
class LqrDesigner:
    """The ``lqr`` design (control/design.py) with the Kalman filter computed once.

    ``controller(psi)`` gives the same matrices as ``design_controller("lqr", {"Q": ψ1..4,
    "R": ψ5, ...})`` (the same functions in the same order); only the VCO checks and the
    design record are skipped. ``loop(psi)``, what the loss closes, is that controller's
    (A, B, C, D); with ``lean`` it is made with less work per SPSA point: the Riccati
    solution accepted without Newton refinement when it passes the same backward-error
    test and certificate (:func:`~vco_cosim.control.riccati.solve_care_scaled`; refined
    otherwise), one LU for the Tustin map, no controller object; its arithmetic in C
    (:mod:`~vco_cosim.tuning.lean_design`) where that accepts the point. It then differs
    from ``controller(psi)`` by rounding (K normwise ~1e-11 relative, its small x0 entry
    ~1e-8; J ~1e-13), which SPSA's iterates amplify (not their statistics).
    """

    sample_time: float
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    vco: VCOParams = field(default_factory=VCOParams)
    noise_ratio: float = DEFAULT_NOISE_RATIO
    discretization: str = "tustin"
    lean: bool = False

    def __post_init__(self) -> None:
        plant = design_plant(self.actuator, self.vco)
        object.__setattr__(self, "_plant", plant)
        object.__setattr__(self, "_L", kalman_gain(plant, self.noise_ratio).L)
        object.__setattr__(self, "_lean", LeanPlant.of(plant, self._L, self.sample_time))  # type: ignore[attr-defined]

    @staticmethod
    def _checked(psi: np.ndarray) -> np.ndarray:
        psi = np.asarray(psi, dtype=float)
        if psi.shape != (5,) or not np.all(np.isfinite(psi)) or np.any(psi <= 0):
            raise DesignError(f"tuning parameters must be 5 finite positive numbers, got {psi}")
        return psi

    def gain(self, psi: np.ndarray, refine: bool = True) -> np.ndarray:
        """K of (4.16) for Q = diag(ψ1..ψ4), R = ψ5 (``refine=False``: see ``lean``)."""
        psi = self._checked(psi)
        plant, q, r = self._plant, psi[:4], float(psi[4])  # type: ignore[attr-defined]
        if not refine:
            with contextlib.suppress(DesignError):  # not accepted unrefined: refine
                return siso_gain_unrefined(plant.A, plant.B2, q, r, "LQR (4.17)")
        return lqr_gain(plant, q, r).K

    def loop(self, psi: np.ndarray) -> Any:
        """The discrete compensator's (A, B, C, D) for ψ, as the loss closes it."""
        if not self.lean or self.discretization != "tustin":
            return self.controller(psi)
        packed = lean_loop(self._lean, self._checked(psi))  # type: ignore[attr-defined]
        if packed is not None:
            return packed
        comp = lqg_compensator(self._plant, self.gain(psi, refine=False), self._L)  # type: ignore[attr-defined]
        return _tustin_one_lu(comp, self.sample_time)

    def controller(self, psi: np.ndarray) -> Any:
        """The discrete LQG compensator for ψ (design record: its parameters only)."""
        comp = lqg_compensator(self._plant, self.gain(psi), self._L)  # type: ignore[attr-defined]
        disc = discretize(comp, self.sample_time, self.discretization)
        return DiscreteStateSpaceController(
            disc.A, disc.B, disc.C, disc.D, self.sample_time, self.params(psi), "lqr"
        )

    def params(self, psi: np.ndarray) -> dict[str, Any]:
        """Design parameters of the ``lqr`` kind for ψ."""
        psi = np.asarray(psi, dtype=float)
        return {
            "Q": [float(v) for v in psi[:4]],
            "R": float(psi[4]),
            "noise_ratio": self.noise_ratio,
            "discretization": self.discretization,
        }


def _tustin_one_lu(comp: Compensator, ts: float) -> Compensator:
    """:func:`~vco_cosim.control.discrete.tustin`'s map, the solves with M = I - (ts/2) A
    in two calls: Ad = M^-1 (I + (ts/2) A), Bd = M^-1 ts B, Cd = C M^-1, Dd = D + C Bd / 2."""
    half = 0.5 * ts
    eye = np.eye(comp.A.shape[0])
    m = eye - half * comp.A
    n = comp.A.shape[0]
    ab = np.linalg.solve(m, np.hstack([eye + half * comp.A, ts * comp.B]))
    cd = np.linalg.solve(m.T, comp.C.T).T
    bd = ab[:, n:]
    return Compensator(ab[:, :n], bd, cd, comp.D + 0.5 * (comp.C @ bd))


def designer_from_config(
    cfg: Any, actuator_nominal: dict[str, float], lean: bool = False
) -> LqrDesigner:
    """LqrDesigner from a rig config's [controller] (noise_ratio, discretization) and [vco]."""
    ctrl = dict(cfg.controller)
    ratio = ctrl.get("kalman_noise_ratio", ctrl.get("noise_ratio", DEFAULT_NOISE_RATIO))
    return LqrDesigner(
        cfg.step,
        ActuatorParams(**actuator_nominal),
        VCOParams(**cfg.vco),
        float(ratio),
        str(ctrl.get("discretization", "tustin")),
        lean,
    )


# --------------------------------------------------------------------------- the loss (4.18)


def loss_418(y: np.ndarray, u: np.ndarray, w_y: float = 1.0, w_u: float = 1.0) -> float:
    """(4.18): (1/N)(W_y Σ y² + W_u Σ u²); inf if the run diverged (non-finite samples)."""
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(u))):
        return math.inf
    return float((w_y * np.dot(y, y) + w_u * np.dot(u, u)) / y.size)


def exact_loss(lin: LinearRig, controller: Any, n: int, w: tuple[float, float]) -> float:
    """E[(4.18)] over the white disturbance for one run of n samples from rest (exact)."""
    a, b, c, d = lin.model.close(controller)
    var = float(lin.disturbance.variance)
    # inputs [d_k, d_{k+1}, n_k]; carry d_k as a state so the inputs [d_{k+1}, n_k] are white
    nz = a.shape[0]
    a_aug = np.block([[a, b[:, :1]], [np.zeros((1, nz + 1))]])
    b_aug = np.block([[b[:, 1:3]], [np.array([[1.0, 0.0]])]])
    c_aug = np.hstack([c[:2], d[:2, :1]])
    d_aug = d[:2, 1:3]
    x0 = np.zeros(nz + 1)
    x0[-1] = math.sqrt(var)  # E[ζ0 ζ0ᵀ] = diag(0, σ²) = x0 x0ᵀ
    noise_var = np.diag([var, lin.sensor_noise_std**2])
    return finite_horizon_expected_loss(
        a_aug, b_aug, c_aug, d_aug, n, x0, W=np.array(w), noise_var=noise_var
    )


@dataclass(frozen=True)
class RcoLoss:
    """J(θ) of (4.18) for the RCO rig: ``loss(theta, seed)`` (picklable; see module doc)."""

    designer: LqrDesigner
    parametrization: Parametrization
    lin: LinearRig | None
    mode: LossMode = "simulated"
    duration: float = RCO_DURATION
    weights: tuple[float, float] = (1.0, 1.0)
    config_path: str | None = None  # for mode "fmu"

    def psi(self, theta: np.ndarray) -> np.ndarray:
        return self.parametrization.to_psi(theta)

    def design(self, theta: np.ndarray) -> Any:
        """The controller at θ as this loss closes it: the loop matrices for the linear rig
        (lean where the designer is), a controller block for the FMU co-simulation."""
        psi = self.psi(theta)
        return self.designer.controller(psi) if self.mode == "fmu" else self.designer.loop(psi)

    def __call__(self, theta: np.ndarray, seed: int) -> float:
        try:
            ctrl = self.design(theta)
        except DesignError:
            return math.inf
        return self.of_controller(ctrl, seed)

    def of_controller(self, controller: Any, seed: int) -> float:
        """J of a given controller (the measured value, or its expectation in "exact")."""
        if self.mode == "fmu":
            return _fmu_loss(self.config_path, controller, self.duration, seed, self.weights)
        assert self.lin is not None
        n = self.lin.n_steps(self.duration)
        if self.mode == "exact":
            return exact_loss(self.lin, controller, n, self.weights)
        return closed_loop_losses(self.lin, [controller], self.duration, seed, self.weights)[0]

    def many(self, thetas: Sequence[np.ndarray], seed: int) -> list[float]:
        """J at each θ on the SAME record of ``seed``: the values of ``self(θ, seed)`` one
        at a time; in mode "simulated" the closed loops of a pair run in one kernel call."""
        ctrls: dict[int, Any] = {}
        for i, theta in enumerate(thetas):
            with contextlib.suppress(DesignError):
                ctrls[i] = self.design(theta)
        values = dict.fromkeys(range(len(thetas)), math.inf)
        if self.mode == "simulated" and 1 <= len(ctrls) <= 2:
            assert self.lin is not None
            found = closed_loop_losses(self.lin, list(ctrls.values()), self.duration, seed,
                                       self.weights)  # fmt: skip
            values.update(zip(ctrls, found, strict=True))
        else:
            values.update({i: self.of_controller(c, seed) for i, c in ctrls.items()})
        return [values[i] for i in range(len(thetas))]

    def expected(self, theta: np.ndarray) -> float:
        """The exact expected J at θ (needs the linear rig)."""
        if self.lin is None:
            raise ConfigError("the exact expected loss needs a linear rig")
        ctrl = self.designer.controller(self.psi(theta))
        return exact_loss(self.lin, ctrl, self.lin.n_steps(self.duration), self.weights)


_FMU_RIGS: dict[str, Any] = {}
_FMU_FAST_PATH = True  # the master's compiled loop (False: its Python loop, for benchmarks)


def _fmu_loss(path: str | None, controller: Any, duration: float, seed: int, w) -> float:
    """(4.18) from the FMU co-simulation (the rig is opened once per process)."""
    from vco_cosim.cosim.master import simulate
    from vco_cosim.cosim.rig import build_rig

    if path is None:
        raise ConfigError("loss mode 'fmu' needs the rig configuration file")
    if path not in _FMU_RIGS:
        _FMU_RIGS[path] = build_rig(load_tuning_config(Path(path))[0])
    rig = _FMU_RIGS[path]
    res = simulate(rig, controller, duration, rig.step, seed=seed, fast_path=_FMU_FAST_PATH)
    if not res.stable:
        return math.inf
    return loss_418(res.data["acceleration"].to_numpy(), res.data["control"].to_numpy(), *w)


# --------------------------------------------------------------------------- configuration


TUNING_KEYS = ("a", "c", "A", "alpha", "gamma", "theta0", "iterations", "trials", "param",
               "loss", "lower", "upper", "d", "duration", "noise")  # fmt: skip


def load_tuning_config(path: Path) -> tuple[Any, dict[str, Any]]:
    """(RigConfig, [tuning] table) of a TOML file; [tuning] is optional."""
    from vco_cosim.cosim.config import RigConfig

    path = Path(path)
    data = read_toml(path)
    tuning = data.pop("tuning", {})
    if not isinstance(tuning, dict):
        raise ConfigError(f"{path.name}: [tuning] must be a table")
    unknown = sorted(set(tuning) - set(TUNING_KEYS))
    if unknown:
        raise ConfigError(f"{path.name}: [tuning] unknown key(s): {', '.join(unknown)}")
    cfg = RigConfig.from_dict(data, source=path.name, base_dir=path.resolve().parent)
    return cfg, tuning


@dataclass(frozen=True)
class TuningSettings:
    """SPSA settings of one tuning (defaults: Table 4.2) plus the run options."""

    spsa: OfflineSettings = TABLE_4_2
    iterations: int = TABLE_4_2.c_stop
    param: str = "abs"
    loss: LossMode = "simulated"
    lower: float | None = None
    upper: float | None = None
    d: float | None = None
    duration: float = RCO_DURATION
    eval_every: int = 1  # J(θ_k) is measured every eval_every iterations (and at the end)
    noise: NoiseMode = "common"

    def parametrization(self) -> Parametrization:
        if self.param not in ("abs", "log"):
            raise ConfigError(f"--param must be 'abs' or 'log', got {self.param!r}")
        return Parametrization(np.array(PSI0), kind=self.param)  # type: ignore[arg-type]

    def theta0(self) -> np.ndarray:
        """θ_0 of Table 4.2 for "abs" (ψ0); the θ that gives ψ0 for "log" (θ = 0)."""
        if self.param == "log":
            return self.parametrization().theta_at_psi0
        return np.asarray(self.spsa.theta0, dtype=float)

    def check(self) -> None:
        """ConfigError on impossible settings (before any process starts)."""
        self.spsa.gains()  # validates a, c, A, alpha, gamma
        if self.iterations < 0:
            raise ConfigError(f"iterations (C_stop) must be >= 0, got {self.iterations}")
        if self.d is not None and not (math.isfinite(self.d) and self.d > 0):
            raise ConfigError(f"d must be a finite positive number, got {plain(self.d)}")
        if self.lower is not None and self.upper is not None and not self.lower < self.upper:
            raise ConfigError(f"theta bounds reversed: lower {self.lower} >= upper {self.upper}")
        if self.noise not in NOISE_MODES:
            raise ConfigError(f"noise must be one of {NOISE_MODES}, got {self.noise!r}")
        if self.eval_every < 1:
            raise ConfigError(f"eval_every must be >= 1, got {self.eval_every}")
        self.parametrization()


# --------------------------------------------------------------------------- one trial


def history_columns() -> list[str]:
    th = [f"theta_{i + 1}" for i in range(5)]
    return ["trial", "iteration", *th, *PSI_NAMES, "J", "J_plus", "J_minus", "rejected"]


def _row(trial: int, k: int, theta: np.ndarray, psi: np.ndarray, j: float, rec: Any) -> list:
    jp, jm, rej = (rec.losses[0], rec.losses[1], rec.rejected) if rec is not None else (
        math.nan, math.nan, False)  # fmt: skip
    return [trial, k, *theta, *psi, j, jp, jm, bool(rej)]


def _eval_seed(seed: int, trial: int, k: int) -> int:
    return int(np.random.SeedSequence([int(seed), int(trial), int(k), 4_18]).generate_state(1)[0])


def run_trial(
    loss: RcoLoss,
    settings: TuningSettings,
    trial: int,
    seed: int,
    out_csv: Path | None = None,
    progress: Callable[[int], None] | None = None,
    flush_every: int = 100,
    stop: Any = None,
) -> pd.DataFrame:
    """One SPSA tuning trial (Fig. 4.2): its history, one row per iteration k = 0..C_stop.

    The history is written atomically to ``out_csv`` every ``flush_every`` iterations and
    when the trial ends, also on an exception or KeyboardInterrupt. ``stop`` (an Event):
    when set, the trial ends after the current iteration.
    """
    a_gain, c_gain = settings.spsa.gains()
    fixed = settings.noise == "fixed"
    measure = FixedSeed(loss, _eval_seed(seed, trial, 2**32)) if fixed else loss
    opt = SPSA(
        measure, settings.theta0(), a_gain, c_gain, lower=settings.lower,
        upper=settings.upper, d=settings.d, seed=np.random.SeedSequence([int(seed), int(trial)]),
        common_random_numbers=settings.noise == "common", on_nonfinite="reject",
        evaluator=shared_seed_evaluator,
    )  # fmt: skip
    rows: list[list[Any]] = []
    try:
        for k in range(settings.iterations + 1):
            theta = opt.theta
            last = k == settings.iterations
            j = (
                loss(theta, _eval_seed(seed, trial, k))
                if (last or k % settings.eval_every == 0)
                else math.nan
            )
            rec = None if last else opt.step()
            rows.append(_row(trial, k, theta, loss.psi(theta), j, rec))
            if out_csv is not None and k % flush_every == 0:
                write_csv(out_csv, pd.DataFrame(rows, columns=history_columns()))
            if progress is not None and not last:
                progress(1)
            if stop is not None and stop.is_set():
                break
    finally:
        frame = pd.DataFrame(rows, columns=history_columns())
        if out_csv is not None:
            write_csv(out_csv, frame)
    return frame


def shared_seed_evaluator(
    loss: LossFunction, points: Sequence[np.ndarray], seeds: Sequence[int]
) -> list[float]:
    """SPSA's evaluator: points that share one seed (common random numbers) in one call of
    ``loss.many`` where the loss has it (the same values), otherwise one at a time."""
    many = getattr(loss, "many", None)
    if many is not None and len(set(seeds)) == 1:
        return [float(v) for v in many(points, seeds[0])]
    return sequential_evaluator(loss, points, seeds)


@dataclass(frozen=True)
class FixedSeed:
    """A loss that ignores the seed it is given: every evaluation sees the same record."""

    loss: Callable[[np.ndarray, int], float]
    seed: int

    def __call__(self, theta: np.ndarray, seed: int) -> float:
        return self.loss(theta, self.seed)

    def many(self, thetas: Sequence[np.ndarray], seed: int) -> list[float]:
        """The losses at ``thetas``, all on this loss's own record."""
        many = getattr(self.loss, "many", None)
        if many is None:
            return [float(self.loss(t, self.seed)) for t in thetas]
        return list(many(thetas, self.seed))


def _worker_init() -> None:
    limit_blas_threads(1)


def _trial_job(args: tuple) -> pd.DataFrame:
    loss, settings, trial, seed, out_csv, queue, stop = args
    report = (lambda n: queue.put(n)) if queue is not None else None
    return run_trial(loss, settings, trial, seed, out_csv, report, stop=stop)


# --------------------------------------------------------------------------- many trials


@dataclass(frozen=True)
class Selection:
    """How the tuned ψ was chosen from the trials (see :func:`select_trial`).

    ``scores[i]``: the score of trial i's final θ, the exact E[J] (4.18) (``method``
    "exact") or the mean J over the common ``seeds`` ("resampled"); ``mean_score``: the
    same for the mean-ψ controller; ``best_trial``: the trial of the lowest score.
    """

    select: SelectMode
    method: Literal["exact", "resampled"]
    best_trial: int
    scores: dict[int, float]
    mean_score: float
    seeds: tuple[int, ...] = ()

    @property
    def trial(self) -> int | None:
        """The selected trial (None for "mean": no single trial)."""
        return self.best_trial if self.select == "best" else None

    @property
    def score(self) -> float:
        """The score of the selected ψ."""
        return self.scores[self.best_trial] if self.select == "best" else self.mean_score


@dataclass
class TuningResult:
    """All trials' histories, the mean final ψ (Table 4.3) and the selected tuned ψ."""

    history: pd.DataFrame
    psi_mean: np.ndarray  # mean over trials of ψ at C_stop (Table 4.3)
    settings: TuningSettings
    trials: int
    wall_time_s: float
    complete: bool = True
    selection: Selection | None = None  # None: not selected, psi_tuned is psi_mean

    @property
    def psi_final(self) -> np.ndarray:
        """The mean final ψ over the trials (kept name; see ``psi_tuned``)."""
        return self.psi_mean

    @property
    def psi_trials(self) -> dict[int, np.ndarray]:
        """Each trial's ψ at its last recorded iteration."""
        return final_values(self.history, PSI_NAMES)

    @property
    def psi_tuned(self) -> np.ndarray:
        """The tuned ψ: the selected trial's final ψ, or ``psi_mean`` for "mean"."""
        sel = self.selection
        if sel is None or sel.trial is None:
            return self.psi_mean
        return self.psi_trials[sel.trial]

    def mean_curve(self, column: str) -> pd.DataFrame:
        """Per iteration: mean, min and max over trials of one column."""
        g = self.history.groupby("iteration")[column]
        return pd.DataFrame({"mean": g.mean(), "min": g.min(), "max": g.max()})


def merge_histories(parts: list[pd.DataFrame]) -> pd.DataFrame:
    parts = [p for p in parts if p is not None and len(p)]
    if not parts:
        return pd.DataFrame(columns=history_columns())
    return pd.concat(parts, ignore_index=True).sort_values(["trial", "iteration"])


def _last_rows(history: pd.DataFrame) -> pd.DataFrame:
    return history.sort_values(["trial", "iteration"]).groupby("trial").tail(1)


def psi_final(history: pd.DataFrame) -> np.ndarray:
    """Mean over trials of ψ at each trial's last recorded iteration."""
    return _last_rows(history)[list(PSI_NAMES)].mean().to_numpy(dtype=float)


def final_values(history: pd.DataFrame, columns: tuple[str, ...]) -> dict[int, np.ndarray]:
    """Per trial, the given columns at its last recorded iteration."""
    last = _last_rows(history)
    values = last[list(columns)].to_numpy(dtype=float)
    return {int(t): v for t, v in zip(last["trial"], values, strict=True)}


# --------------------------------------------------------------------------- selection


def selection_seeds(seed: int, n: int = SELECT_SEEDS) -> tuple[int, ...]:
    """N disturbance seeds, the same for every trial (common random numbers), distinct
    from the seeds of the tuning's own evaluations."""
    return tuple(_eval_seed(seed, 2**32, j) for j in range(n))


def _has_exact(loss: Any) -> bool:
    """Whether ``loss.expected`` gives the exact E[J] (a linear rig, not mode "fmu")."""
    return callable(getattr(loss, "expected", None)) and getattr(loss, "lin", True) is not None


def _scorer(loss: Any, seeds: tuple[int, ...]) -> Callable[[np.ndarray], float]:
    """θ -> exact E[J] if the loss has it, else the mean J over ``seeds``; inf if no design."""

    def score(theta: np.ndarray) -> float:
        try:
            if not seeds:
                return float(loss.expected(theta))
            return float(np.mean([loss(theta, s) for s in seeds]))
        except DesignError:
            return math.inf

    return score


def select_trial(
    loss: Any,
    history: pd.DataFrame,
    select: SelectMode = "best",
    n_seeds: int = SELECT_SEEDS,
    seed: int = 1,
) -> Selection:
    """Score every trial's final θ and the mean-ψ θ by their expected loss (4.18).

    The exact E[J] where the loss has it (``RcoLoss.expected``, linear rigs); otherwise the
    mean J over ``n_seeds`` fresh disturbance records shared by all candidates (common random
    numbers), so the ranking is not decided by which trial drew the easier record.
    """
    check_select(select, n_seeds)
    exact = _has_exact(loss)
    seeds = () if exact else selection_seeds(seed, n_seeds)
    score = _scorer(loss, seeds)
    scores = {t: score(th) for t, th in final_values(history, THETA_NAMES).items()}
    if not scores:
        raise ConfigError("no trial recorded a final iterate to select from")
    mean_score = score(loss.parametrization.to_theta(psi_final(history)))
    best = min(scores, key=lambda t: (scores[t], t))
    method = "exact" if exact else "resampled"
    return Selection(select, method, best, scores, mean_score, seeds)


def check_select(select: str, n_seeds: int) -> None:
    """ConfigError on an unknown selection or a non-positive number of seeds."""
    if select not in SELECT_MODES:
        raise ConfigError(f"select must be one of {SELECT_MODES}, got {select!r}")
    if n_seeds < 1:
        raise ConfigError(f"the selection needs >= 1 seeds, got {n_seeds}")


def tune(
    loss: RcoLoss,
    settings: TuningSettings,
    trials: int = 16,
    workers: int = 1,
    seed: int = 1,
    trial_dir: Path | None = None,
    progress: bool = False,
    select: SelectMode = "best",
    select_seeds: int = SELECT_SEEDS,
) -> TuningResult:
    """Run ``trials`` independent tuning trials in ``workers`` processes, then select the
    tuned ψ (:func:`select_trial`)."""
    import time

    settings.check()
    check_select(select, select_seeds)
    if trials < 1 or workers < 1:
        raise ConfigError(f"trials and workers must be >= 1, got {trials}, {workers}")
    t0 = time.perf_counter()
    paths = [None if trial_dir is None else trial_dir / f"trial_{i:03d}.csv" for i in range(trials)]
    bar = _bar(trials * settings.iterations, progress)
    parts: list[pd.DataFrame] = []
    try:
        if workers == 1:
            limit_blas_threads(1)
            for i in range(trials):
                parts.append(run_trial(loss, settings, i, seed, paths[i], bar))
        else:
            parts = _parallel(loss, settings, trials, workers, seed, paths, bar)
    finally:
        if bar is not None:
            bar.close()
    hist = merge_histories(parts)
    chosen = select_trial(loss, hist, select, select_seeds, seed)
    wall = time.perf_counter() - t0
    return TuningResult(hist, psi_final(hist), settings, trials, wall, selection=chosen)


def _bar(total: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    class _NoMonitor(tqdm):  # type: ignore[misc]
        monitor_interval = 0  # no monitor thread, so the trials' workers can be forked

    return _Bar(_NoMonitor(total=total, unit="it", desc="SPSA tuning", mininterval=0.5))


class _Bar:
    """A tqdm bar usable as a progress callback."""

    def __init__(self, bar: Any) -> None:
        self.bar = bar

    def __call__(self, n: int) -> None:
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()


def _parallel(loss, settings, trials, workers, seed, paths, bar) -> list[pd.DataFrame]:
    """Trials in worker processes (single-threaded BLAS), progress through a queue. Forked
    where no other thread runs and the loss opens no FMU (a worker starts with this
    process's modules: ~1 s less per worker than spawning one that imports them again; an
    FMU, maybe a foreign one with threads of its own, is only ever opened in a fresh
    process), else spawned."""
    import multiprocessing as mp
    import queue as queue_mod
    from concurrent.futures import ProcessPoolExecutor

    from vco_cosim.forked import can_fork
    from vco_cosim.outputs import children_ignore_ctrl_c

    forkable = can_fork() and getattr(loss, "mode", "simulated") != "fmu"
    ctx = mp.get_context("fork" if forkable else "spawn")
    with children_ignore_ctrl_c():  # Ctrl-C: this process sets `stop`, the trials end
        manager = ctx.Manager()
    q = manager.Queue() if bar is not None else None
    stop = manager.Event()
    old = os.environ.get("OPENBLAS_NUM_THREADS")
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    try:
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init) as ex:
            jobs = [(loss, settings, i, seed, paths[i], q, stop) for i in range(trials)]
            with children_ignore_ctrl_c():
                futs = [ex.submit(_trial_job, job) for job in jobs]
            try:
                while not all(f.done() for f in futs):
                    _drain(q, bar, queue_mod, timeout=0.2)
            except KeyboardInterrupt:  # running trials stop after their iteration
                with contextlib.suppress(Exception):  # the manager may be gone (SIGTERM)
                    stop.set()
                ex.shutdown(wait=True, cancel_futures=True)
                raise
            _drain(q, bar, queue_mod, timeout=0.0)
            return [f.result() for f in futs]
    finally:
        if old is None:
            os.environ.pop("OPENBLAS_NUM_THREADS", None)
        else:
            os.environ["OPENBLAS_NUM_THREADS"] = old
        manager.shutdown()


def _drain(q: Any, bar: Any, queue_mod: Any, timeout: float) -> None:
    import time

    if q is None:
        time.sleep(timeout)
        return
    try:
        n = q.get(timeout=timeout) if timeout > 0 else q.get_nowait()
        bar(n)
        while True:
            bar(q.get_nowait())
    except queue_mod.Empty:
        return


# --------------------------------------------------------------------------- outputs


def plot_history(history: pd.DataFrame, path: Path, title: str = "") -> Path:
    """Fig. 4.3: q1..q4, r and J against the iteration, mean over trials with min-max band."""
    from matplotlib.figure import Figure

    from vco_cosim.report.plots import save_png

    fig = Figure(figsize=(11, 6.5))
    axes = fig.subplots(2, 3).ravel()
    labels = ["$q_{k,1}$", "$q_{k,2}$", "$q_{k,3}$", "$q_{k,4}$", "$r_{k,5}$", "$\\hat J_k$"]
    for ax, col, label in zip(axes, (*PSI_NAMES, "J"), labels, strict=True):
        data = history[["iteration", col]].dropna()
        g = data.groupby("iteration")[col]
        it = np.asarray(g.mean().index, dtype=float)
        ax.fill_between(it, g.min(), g.max(), color="tab:green", alpha=0.25, lw=0)
        ax.plot(it, g.mean(), color="tab:green", lw=1.2)
        ax.set_xlabel("iteration k")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    if "r" in history:
        axes[4].set_yscale("log")
    n = history["trial"].nunique() if len(history) else 0
    fig.suptitle(title or f"SPSA tuning with the RCO: mean of {n} trials (band: min-max)")
    fig.tight_layout()
    return save_png(fig, path)
