"""The continuous linear model of a rig: structure + physical actuator, inputs [u, w].

For linear rigs (every library structure except the time-varying ones) this gives the
exact sampled-data closed loop (:func:`vco_cosim.analysis.frf.close_loop_sampled`)
without simulating. A coupled rig is linearised slave by slave and interconnected by the
port convention of docs/architecture.md: the actuator force F (feedthrough from u, x_host,
v_host) drives the structure's force input; the structure's displacement and velocity
(states only, no feedthrough) drive the actuator's host inputs. A monolithic rig FMU is
linearised directly.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vco_cosim.analysis.linearize import linearize_fmu
from vco_cosim.cosim.ports import BoundPorts
from vco_cosim.cosim.rig import Rig
from vco_cosim.cosim.slaves import Slave, read_description
from vco_cosim.errors import FmuError

#: Output order of :class:`LinearRig`.
OUTPUTS = ("a", "x", "v")


@dataclass(frozen=True)
class LinearRig:
    """x' = A x + B [u; w], [a; x; v] = C x + D [u; w] (SI units)."""

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]

    def as_tuple(self) -> tuple[NDArray[np.float64], ...]:
        return self.A, self.B, self.C, self.D


def _ports(bound: BoundPorts, roles: tuple[str, ...]) -> list[str]:
    return [bound.variables[r].name for r in roles]


def _linearize(
    slave: Slave, inputs: list[str], outputs: list[str], params: dict, at_time: float
) -> tuple:
    path = getattr(slave, "path", None)
    if path is None or not Path(path).is_file():
        raise FmuError(f"{slave.source}: cannot linearise (not an FMU file)")
    md = read_description(Path(path))
    if md.modelExchange is None:
        raise FmuError(f"{path}: cannot linearise a Co-Simulation-only FMU")
    ss = linearize_fmu(path, inputs, outputs, parameters=params, at_time=at_time)
    return tuple(np.atleast_2d(np.asarray(m, dtype=float)) for m in ss)


def monolithic_model(rig: Rig, at_time: float = 0.0) -> LinearRig:
    """Linearise a rig FMU: inputs [command, disturbance], outputs [a, x, v]."""
    p = rig.structure_ports
    inputs = _ports(p, ("command_input", "disturbance_input"))
    outputs = _ports(p, ("acceleration", "displacement", "velocity"))
    A, B, C, D = _linearize(rig.structure, inputs, outputs, rig.structure_parameters, at_time)
    return LinearRig(A, B, C, D)


def coupled_model(rig: Rig, at_time: float = 0.0) -> LinearRig:
    """Interconnect the linearised structure and actuator FMUs of a coupled rig."""
    sp, ap = rig.structure_ports, rig.actuator_ports
    s_in = _ports(sp, ("force_input", "disturbance_input"))
    s_out = _ports(sp, ("acceleration", "displacement", "velocity"))
    a_in = _ports(ap, ("command_input", "host_displacement", "host_velocity"))
    a_out = _ports(ap, ("force_output",))
    As, Bs, Cs, Ds = _linearize(rig.structure, s_in, s_out, rig.structure_parameters, at_time)
    Aa, Ba, Ca, Da = _linearize(rig.actuator, a_in, a_out, rig.actuator_parameters, at_time)
    if np.any(Ds[1:, :] != 0.0):
        raise FmuError(
            f"{rig.structure.source}: displacement/velocity depend directly on the forces;"
            " the coupled linear model needs them to be states"
        )
    ns, na = As.shape[0], Aa.shape[0]
    # F = Ca xa + Da_u u + Da_x x + Da_v v, with [x; v] = Cs[1:3] xs
    f_state = np.hstack([Da[:, 1:3] @ Cs[1:3, :], Ca])  # F as a row over [xs; xa]
    f_u = Da[:, :1]
    A = np.zeros((ns + na, ns + na))
    A[:ns, :ns] = As
    A[:ns, :] += Bs[:, :1] @ f_state
    A[ns:, :ns] = Ba[:, 1:3] @ Cs[1:3, :]
    A[ns:, ns:] = Aa
    B = np.zeros((ns + na, 2))
    B[:ns, 0:1] = Bs[:, :1] @ f_u
    B[:ns, 1:2] = Bs[:, 1:2]
    B[ns:, 0:1] = Ba[:, :1]
    C = np.hstack([Cs, np.zeros((3, na))])
    C[0:1, :] += Ds[0:1, :1] @ f_state
    D = np.zeros((3, 2))
    D[0, 0] = float(Ds[0, 0] * f_u[0, 0])
    D[0, 1] = float(Ds[0, 1])
    return LinearRig(A, B, C, D)


def linear_rig_model(rig: Rig, at_time: float = 0.0) -> LinearRig:
    """The continuous linear model of ``rig`` (coupled or monolithic), about rest."""
    return monolithic_model(rig, at_time) if rig.monolithic else coupled_model(rig, at_time)


def time_invariant_model(rig: Rig, horizon: float, rtol: float = 1e-9) -> LinearRig | None:
    """The linear model if it is the same at t = 0, horizon/2 and horizon, else None.

    A stiffness ramp or a mass variation makes the Jacobians depend on time; such a rig
    has no single frequency response and must be analysed from simulations.
    """
    ref = linear_rig_model(rig, 0.0)
    for t in (0.5 * horizon, horizon):
        other = linear_rig_model(rig, t)
        for m0, m1 in zip(ref.as_tuple(), other.as_tuple(), strict=True):
            if not np.allclose(m0, m1, rtol=rtol, atol=rtol * (np.abs(m0).max() + 1e-300)):
                return None
    return ref
