"""The continuous linear model of a rig: structure + physical actuator, inputs [u, w].

For linear time-invariant rigs (every library structure except the stiffness ramp and the
time-varying masses) this gives the exact sampled-data closed loop
(:func:`vco_cosim.analysis.frf.close_loop_sampled`) without simulating. A coupled rig is
linearised FMU by FMU and interconnected by the port convention of docs/architecture.md
(:func:`couple`); a monolithic rig FMU is linearised directly. :func:`is_lti` checks, by
evaluating the FMU, that the linear model is the model.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg

from vco_cosim.analysis.linearize import _me_session, linearize_fmu
from vco_cosim.cosim.rig import Rig

StateSpace = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

#: Output order of the rig models: damping-point acceleration, displacement, velocity.
OUTPUTS = ("a", "x", "v")


def couple(structure: StateSpace, actuator: StateSpace) -> StateSpace:
    """The rig model (inputs [u, w], outputs [a, x, v]) of a structure and an actuator.

    structure: inputs [F_actuator, F_disturbance], outputs [x, v, a];
    actuator:  inputs [u, x_host, v_host], outputs [F].
    The algebraic signals z = [F, x, v] are solved from z = M X + N_in r + N z (X the
    stacked states, r = [u, w]); with the library's models (x, v without feedthrough)
    I - N is the identity, but a feedthrough on either side is handled exactly.
    """
    a_s, b_s, c_s, d_s = (np.atleast_2d(np.asarray(m, float)) for m in structure)
    a_a, b_a, c_a, d_a = (np.atleast_2d(np.asarray(m, float)) for m in actuator)
    ns, na = a_s.shape[0], a_a.shape[0]
    if b_s.shape[1] != 2 or c_s.shape[0] != 3 or b_a.shape[1] != 3 or c_a.shape[0] != 1:
        raise ValueError("structure must be 2-in/3-out [x, v, a], actuator 3-in/1-out")
    m = np.zeros((3, ns + na))
    m[0, ns:], m[1:, :ns] = c_a[0], c_s[:2]
    n_in = np.zeros((3, 2))
    n_in[0, 0], n_in[1:, 1] = d_a[0, 0], d_s[:2, 1]
    n = np.zeros((3, 3))
    n[0, 1:], n[1:, 0] = d_a[0, 1:], d_s[:2, 0]
    lhs = np.eye(3) - n
    if np.linalg.cond(lhs) > 1e12:
        raise ValueError("structure-actuator coupling has a singular algebraic loop")
    z_x, z_r = np.linalg.solve(lhs, m), np.linalg.solve(lhs, n_in)
    a = scipy.linalg.block_diag(a_s, a_a)
    a[:ns] += b_s[:, :1] @ z_x[:1]
    a[ns:] += b_a[:, 1:] @ z_x[1:]
    b = np.zeros((ns + na, 2))
    b[:ns] = b_s[:, :1] @ z_r[:1]
    b[:ns, 1] += b_s[:, 1]
    b[ns:] = b_a[:, 1:] @ z_r[1:]
    b[ns:, 0] += b_a[:, 0]
    order = [2, 0, 1]  # -> [a, x, v]
    c = np.hstack([c_s[order], np.zeros((3, na))]) + d_s[order, :1] @ z_x[:1]
    d = d_s[order, :1] @ z_r[:1]
    d[:, 1] += d_s[order, 1]
    return a, b, c, d


@dataclass(frozen=True)
class FmuModel:
    """One FMU of the rig as the linear analysis sees it: which inputs, which outputs."""

    path: Path
    inputs: list[str]
    outputs: list[str]
    parameters: dict[str, float]
    has_me: bool

    def linearize(self, at_time: float = 0.0) -> StateSpace:
        return linearize_fmu(self.path, self.inputs, self.outputs, self.parameters, at_time=at_time)


@dataclass(frozen=True)
class RigModels:
    """The FMUs of a rig, the actuator's parameter names and its nominal model."""

    main: FmuModel
    actuator: FmuModel | None
    nominal: dict[str, float]
    names: dict[str, str]  # k0/c0 -> parameter name in the actuator's (or rig's) model
    disturbance_hold: str = "zoh"

    @property
    def parts(self) -> list[FmuModel]:
        return [self.main] + ([self.actuator] if self.actuator is not None else [])

    @property
    def linearizable(self) -> bool:
        return all(part.has_me for part in self.parts)

    def with_errors(self, erk: float, erc: float) -> RigModels:
        """The same rig with the physical actuator's k0, c0 = nominal (1 + ErK), (1 + ErC)."""
        target = self.main if self.actuator is None else self.actuator
        params = dict(target.parameters)
        params[self.names["k0"]] = self.nominal["k0"] * (1.0 + erk)
        params[self.names["c0"]] = self.nominal["c0"] * (1.0 + erc)
        changed = replace(target, parameters=params)
        if self.actuator is None:
            return replace(self, main=changed)
        return replace(self, actuator=changed)

    def plant(self, structure: StateSpace | None = None, at_time: float = 0.0) -> StateSpace:
        """Continuous rig model, inputs [u, w], outputs [a, x, v] (``structure`` reused)."""
        if self.actuator is None:
            return self.main.linearize(at_time)
        s = self.main.linearize(at_time) if structure is None else structure
        return couple(s, self.actuator.linearize(at_time))


def _names(ports: Any, roles: Sequence[str]) -> list[str]:
    return [ports.variables[r].name for r in roles]


def _has_me(slave: Any) -> bool:
    md = getattr(slave, "md", None)
    return md is not None and md.modelExchange is not None and hasattr(slave, "path")


def rig_models(rig: Rig) -> RigModels:
    """The linear-analysis view of a built rig (coupled or monolithic)."""
    spec = rig.config.actuator if rig.config is not None else None
    k_name = spec.stiffness_parameter if spec else "k0"
    c_name = spec.damping_parameter if spec else "c0"
    hold = "foh" if rig.interpolates_disturbance() else "zoh"
    s, sp = rig.structure, rig.structure_ports
    if rig.monolithic:
        main = FmuModel(
            Path(getattr(s, "path", s.source)),
            _names(sp, ("command_input", "disturbance_input")),
            _names(sp, ("acceleration", "displacement", "velocity")),
            dict(rig.structure_parameters),
            _has_me(s),
        )
        prefix = spec.rig_prefix if spec else "act."
        names = {"k0": prefix + k_name, "c0": prefix + c_name}
        return RigModels(main, None, dict(rig.actuator_nominal), names, hold)
    main = FmuModel(
        Path(getattr(s, "path", s.source)),
        _names(sp, ("force_input", "disturbance_input")),
        _names(sp, ("displacement", "velocity", "acceleration")),
        dict(rig.structure_parameters),
        _has_me(s),
    )
    a, ap = rig.actuator, rig.actuator_ports
    act = FmuModel(
        Path(getattr(a, "path", a.source)),
        _names(ap, ("command_input", "host_displacement", "host_velocity")),
        _names(ap, ("force_output",)),
        dict(rig.actuator_parameters),
        _has_me(a),
    )
    return RigModels(main, act, dict(rig.actuator_nominal), {"k0": k_name, "c0": c_name}, hold)


def _evaluator(fmu: Any, md: Any, model: FmuModel) -> Any:
    refs = {v.name: v.valueReference for v in md.modelVariables}
    u_vr, y_vr = [refs[n] for n in model.inputs], [refs[n] for n in model.outputs]
    n = len(md.derivatives)
    x_buf, dx_buf = np.zeros(n), np.zeros(n)
    ptr = ctypes.POINTER(ctypes.c_double)

    def evaluate(t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        fmu.setTime(t)
        x_buf[:] = x
        if n:
            fmu.setContinuousStates(x_buf.ctypes.data_as(ptr), n)
        fmu.setReal(u_vr, [float(v) for v in u])
        if n:
            fmu.getDerivatives(dx_buf.ctypes.data_as(ptr), n)
        return np.concatenate([dx_buf, fmu.getReal(y_vr)])

    return evaluate, n


def is_lti(model: FmuModel, horizon: float, rtol: float = 1e-6, seed: int = 0) -> bool:
    """True when the ME FMU is linear and time-invariant: at random states (scaled by the
    state nominals) and inputs, at t = 0, horizon/3 and horizon, f and g equal the
    linearisation at t = 0 (relative residual below ``rtol``)."""
    a, b, c, d = model.linearize()
    jac = np.block([[a, b], [c, d]])
    rng = np.random.default_rng(seed)
    with _me_session(model.path, model.parameters) as (fmu, md):
        evaluate, n = _evaluator(fmu, md, model)
        nominal = np.array(
            [abs(float(v.nominal or 1.0)) for v in (d.variable.derivative for d in md.derivatives)]
        )
        offset = evaluate(0.0, np.zeros(n), np.zeros(len(model.inputs)))
        for t in (0.0, horizon / 3.0, horizon):
            for amplitude in (1.0, 1e3):
                z = rng.standard_normal(n + len(model.inputs)) * amplitude
                z[:n] *= nominal
                got = evaluate(t, z[:n], z[n:]) - offset
                want = jac @ z
                if np.linalg.norm(got - want) > rtol * max(np.linalg.norm(want), 1e-300):
                    return False
    return True


def linear_rig_model(rig: Rig, at_time: float = 0.0) -> StateSpace:
    """The continuous linear model of ``rig`` about rest: (A, B, C, D), [u, w] -> [a, x, v]."""
    return rig_models(rig).plant(at_time=at_time)


def lti_model(rig: Rig, horizon: float) -> StateSpace | None:
    """The linear model when every FMU of ``rig`` is linear time-invariant, else None."""
    models = rig_models(rig)
    if not models.linearizable or not all(is_lti(p, horizon) for p in models.parts):
        return None
    return models.plant()
