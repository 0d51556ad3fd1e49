"""Independent scipy implementations of the VCOCosim Modelica models (for the FMU tests).

Each model is a small object with named states, parameters (thesis defaults) and a
``deriv(t, y, inputs) -> (dy, outputs)`` method; :func:`simulate` integrates it with
``solve_ivp`` (rtol 1e-10) under time functions for its inputs. Nothing here reads the
Modelica sources: the equations are written again from the thesis (Table 2.1, Table 3.1,
Table 3.5, Section 4.7.1, Table 5.2), and the plate modal data come from the derivation
script ``scripts/derive_plate_models.py``.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import ClassVar

import numpy as np
from scipy.integrate import solve_ivp

REPO = Path(__file__).resolve().parents[2]
Inputs = Mapping[str, float]
InputFns = Mapping[str, Callable[[float], float]]


@dataclass
class Model:
    """Base class: ``params`` holds the flat parameter names of the Modelica model."""

    params: dict[str, float] = field(default_factory=dict)
    state_names: ClassVar[tuple[str, ...]] = ()
    input_names: ClassVar[tuple[str, ...]] = ()
    output_names: ClassVar[tuple[str, ...]] = ()

    def defaults(self) -> dict[str, float]:
        return {}

    def __post_init__(self) -> None:
        self.params = self.defaults() | dict(self.params)

    def deriv(self, t: float, y: np.ndarray, u: Inputs) -> tuple[np.ndarray, dict[str, float]]:
        raise NotImplementedError


class ProofMassActuator(Model):
    """Table 2.1: m0 dv0 = -k0 (x0 - xh) - c0 (v0 - vh) + u, F = k0 (x0 - xh) + c0 (v0 - vh) - u."""

    state_names = ("x0", "v0")
    input_names = ("u", "x_host", "v_host")
    output_names = ("F",)

    def defaults(self) -> dict[str, float]:
        return {"m0": 0.2031, "k0": 3518.0, "c0": 1.186}

    def deriv(self, t, y, u):
        p = self.params
        x0, v0 = y
        spring = p["k0"] * (x0 - u["x_host"]) + p["c0"] * (v0 - u["v_host"])
        dv0 = (-spring + u["u"]) / p["m0"]
        return np.array([v0, dv0]), {"F": spring - u["u"]}


class Structure(Model):
    input_names = ("F_actuator", "F_disturbance")
    output_names = ("x", "v", "a")


class SDOF(Structure):
    """Table 3.1 / 4.1: m dv = -k x - c v + F_actuator + F_disturbance."""

    state_names = ("x", "v")

    def defaults(self) -> dict[str, float]:
        return {"m": 1.2, "k": 1.0e6, "c": 10.95}

    def stiffness(self, t: float) -> float:
        return self.params["k"]

    def deriv(self, t, y, u):
        p = self.params
        x, v = y
        a = (-self.stiffness(t) * x - p["c"] * v + u["F_actuator"] + u["F_disturbance"]) / p["m"]
        return np.array([v, a]), {"x": x, "v": v, "a": a}


class SDOFStiffnessRamp(SDOF):
    """S2 of Table 5.2: k(t) linear from k_start to k_end over [t_ramp_start, t_ramp_end]."""

    def defaults(self) -> dict[str, float]:
        return {
            "m": 1.5,
            "k_start": 1.0e6,
            "k_end": 1.3e6,
            "c": 12.0,
            "t_ramp_start": 0.0,
            "t_ramp_end": 60.0,
        }

    def stiffness(self, t: float) -> float:
        p = self.params
        s = (t - p["t_ramp_start"]) / (p["t_ramp_end"] - p["t_ramp_start"])
        return p["k_start"] + (p["k_end"] - p["k_start"]) * min(max(s, 0.0), 1.0)


class TwoDOFChain(Structure):
    """Structure#5 (4.7.1): ground-(k2,c2)-m2-(k1,c1)-m1; actuator/sensor on m1, w on m2."""

    state_names = ("x", "v", "x2", "v2")

    def defaults(self) -> dict[str, float]:
        return {"m1": 2.0, "m2": 2.0, "k1": 5.0e6, "k2": 5.0e6, "c1": 31.0, "c2": 31.0}

    def masses(self, t: float) -> tuple[float, float]:
        return self.params["m1"], self.params["m2"]

    def deriv(self, t, y, u):
        p = self.params
        x1, v1, x2, v2 = y
        m1, m2 = self.masses(t)
        f12 = p["k1"] * (x1 - x2) + p["c1"] * (v1 - v2)
        a1 = (-f12 + u["F_actuator"]) / m1
        a2 = (-p["k2"] * x2 - p["c2"] * v2 + f12 + u["F_disturbance"]) / m2
        return np.array([v1, a1, v2, a2]), {"x": x1, "v": v1, "a": a1}


class TwoDOFTimeVaryingMass(TwoDOFChain):
    """Table 3.5: m_i(t) = m_nom_i (1 + A sin(2 pi t / T + phase_i)), m(t) dv = forces."""

    def defaults(self) -> dict[str, float]:
        return {
            "m1_nom": 3.6,
            "m2_nom": 3.6,
            "mass_amplitude": 0.2,
            "mass_period": 40.0,
            "phase1": 0.0,
            "phase2": math.pi,
            "k1": 1.0e6,
            "k2": 1.0e6,
            "c1": 19.0,
            "c2": 19.0,
        }

    def masses(self, t: float) -> tuple[float, float]:
        p = self.params
        w = 2.0 * math.pi * t / p["mass_period"]
        return (
            p["m1_nom"] * (1.0 + p["mass_amplitude"] * math.sin(w + p["phase1"])),
            p["m2_nom"] * (1.0 + p["mass_amplitude"] * math.sin(w + p["phase2"])),
        )


class ModalStructure(Structure):
    """Mass-normalised modes: dqd_i = -w_i^2 q_i - 2 z_i w_i qd_i + phiA_i Fd + phiB_i Fa."""

    n_modes = 0
    plate = ""

    def __post_init__(self) -> None:
        data = plate_data(self.plate)
        self.n_modes = len(data["f"])
        base = {}
        for key, vals in data.items():
            for i, val in enumerate(vals):
                base[f"{key}[{i + 1}]"] = val
        self.params = base | dict(self.params)
        self.state_names = tuple(f"q[{i + 1}]" for i in range(self.n_modes)) + tuple(
            f"qd[{i + 1}]" for i in range(self.n_modes)
        )

    def _arr(self, key: str) -> np.ndarray:
        return np.array([self.params[f"{key}[{i + 1}]"] for i in range(self.n_modes)])

    def deriv(self, t, y, u):
        n = self.n_modes
        w = 2.0 * math.pi * self._arr("f")
        zeta, pa, pb = self._arr("zeta"), self._arr("phi_A"), self._arr("phi_B")
        self.deriv = self._fast_deriv  # params are fixed from here on
        self._coef = (w**2, 2.0 * zeta * w, pa, pb, n)
        return self.deriv(t, y, u)

    def _fast_deriv(self, t, y, u):
        w2, dw, pa, pb, n = self._coef
        q, qd = y[:n], y[n:]
        qdd = -w2 * q - dw * qd + (pa * u["F_disturbance"] + pb * u["F_actuator"])
        return np.concatenate([qd, qdd]), {"x": pb @ q, "v": pb @ qd, "a": pb @ qdd}


@cache
def _derivation():
    spec = importlib.util.spec_from_file_location(
        "derive_plate_models", REPO / "scripts" / "derive_plate_models.py"
    )
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


@cache
def plate_data(name: str) -> dict[str, tuple[float, ...]]:
    """Modal data of a plate preset from the derivation, rounded as written into Modelica."""
    der = _derivation()
    spec = next(s for s in der.plate_specs() if s.name == name)
    mm = der.modal_model(spec)

    def r6(v: np.ndarray) -> tuple[float, ...]:
        return tuple(float(format(x, ".6g")) for x in v)

    return {
        "f": r6(mm.freq),
        "zeta": tuple(der.ZETA for _ in mm.freq),
        "phi_A": r6(mm.phi_a),
        "phi_B": r6(mm.phi_b),
    }


def make_plate(name: str) -> type[ModalStructure]:
    return type(name, (ModalStructure,), {"plate": name})


Plate1, Plate2, Plate3, Plate4 = (make_plate(f"Plate{i}") for i in range(1, 5))


class Rig(Model):
    """Structure ``s`` + actuator ``act`` (flat names ``s.*``, ``act.*``) coupled at B."""

    input_names = ("u", "F_disturbance")
    output_names = ("x", "v", "a")
    structure_cls: type[Structure] = SDOF

    def __post_init__(self) -> None:
        sp = {k[2:]: v for k, v in self.params.items() if k.startswith("s.")}
        ap = {k[4:]: v for k, v in self.params.items() if k.startswith("act.")}
        self.s = self.structure_cls(sp)
        self.act = ProofMassActuator(ap)
        self.params = {f"s.{k}": v for k, v in self.s.params.items()} | {
            f"act.{k}": v for k, v in self.act.params.items()
        }
        self.state_names = tuple(f"s.{n}" for n in self.s.state_names) + tuple(
            f"act.{n}" for n in self.act.state_names
        )

    def deriv(self, t, y, u):
        ns = len(self.s.state_names)
        ys, ya = y[:ns], y[ns:]
        # the structure's x and v have no feedthrough: evaluate them with zero forces first
        _, motion = self.s.deriv(t, ys, {"F_actuator": 0.0, "F_disturbance": 0.0})
        dya, out_a = self.act.deriv(
            t, ya, {"u": u["u"], "x_host": motion["x"], "v_host": motion["v"]}
        )
        dys, out_s = self.s.deriv(
            t, ys, {"F_actuator": out_a["F"], "F_disturbance": u["F_disturbance"]}
        )
        return np.concatenate([dys, dya]), out_s


def make_rig(structure: type[Structure]) -> type[Rig]:
    return type(f"Rig{structure.__name__}", (Rig,), {"structure_cls": structure})


RigSDOF = make_rig(SDOF)
RigTwoDOFChain = make_rig(TwoDOFChain)
RigTwoDOFTimeVaryingMass = make_rig(TwoDOFTimeVaryingMass)
RigPlate1 = make_rig(Plate1)

#: Modelica class -> reference model
BY_CLASS: dict[str, type[Model]] = {
    "VCOCosim.Actuators.ProofMassActuator": ProofMassActuator,
    "VCOCosim.Structures.SDOF": SDOF,
    "VCOCosim.Structures.SDOFStiffnessRamp": SDOFStiffnessRamp,
    "VCOCosim.Structures.TwoDOFChain": TwoDOFChain,
    "VCOCosim.Structures.TwoDOFTimeVaryingMass": TwoDOFTimeVaryingMass,
    "VCOCosim.Structures.Plate1": Plate1,
    "VCOCosim.Structures.Plate2": Plate2,
    "VCOCosim.Structures.Plate3": Plate3,
    "VCOCosim.Structures.Plate4": Plate4,
    "VCOCosim.Rigs.RigSDOF": RigSDOF,
    "VCOCosim.Rigs.RigTwoDOFChain": RigTwoDOFChain,
    "VCOCosim.Rigs.RigTwoDOFTimeVaryingMass": RigTwoDOFTimeVaryingMass,
    "VCOCosim.Rigs.RigPlate1": RigPlate1,
}


def simulate(
    model: Model,
    t: np.ndarray,
    inputs: InputFns,
    *,
    zoh: str | None = None,
    rtol: float = 1e-10,
) -> dict[str, np.ndarray]:
    """Integrate from zero state; return the outputs (and states) at the times ``t``.

    ``zoh=None``: the inputs are the continuous functions ``inputs``. Otherwise they are held
    constant over [t_k, t_(k+1)) at their value at t_k, as fmpy drives an FMU, and the
    integration restarts at every hold boundary; the direct-feedthrough outputs reported
    at t_(k+1) then use the input held over the step before (``zoh="previous"``, fmpy's
    Co-Simulation loop) or the input newly set at t_(k+1) (``zoh="current"``, its Model
    Exchange loop).
    """
    names = model.input_names

    def u_at(tau: float) -> dict[str, float]:
        return {n: float(inputs[n](tau)) if n in inputs else 0.0 for n in names}

    n_states = len(model.state_names)
    atol = 1e-18
    y0 = np.zeros(n_states)
    if zoh is None:
        sol = solve_ivp(
            lambda tau, y: model.deriv(tau, y, u_at(tau))[0],
            (t[0], t[-1]),
            y0,
            method="DOP853",
            t_eval=t,
            rtol=rtol,
            atol=atol,
        )
        assert sol.success, sol.message
        ys = sol.y.T
        us = [u_at(tau) for tau in t]
    else:
        assert zoh in ("previous", "current"), zoh
        ys = np.empty((len(t), n_states))
        ys[0] = y0
        held = [u_at(tau) for tau in t]
        for k in range(len(t) - 1):
            sol = solve_ivp(
                lambda tau, y, u=held[k]: model.deriv(tau, y, u)[0],
                (t[k], t[k + 1]),
                ys[k],
                method="DOP853",
                rtol=rtol,
                atol=atol,
            )
            assert sol.success, sol.message
            ys[k + 1] = sol.y[:, -1]
        us = held if zoh == "current" else [held[0], *held[:-1]]
    out: dict[str, list[float]] = {n: [] for n in model.output_names}
    for tau, y, u in zip(t, ys, us, strict=True):
        _, o = model.deriv(tau, y, u)
        for n in model.output_names:
            out[n].append(o[n])
    res = {n: np.asarray(v) for n, v in out.items()}
    for i, n in enumerate(model.state_names):
        res[n] = ys[:, i]
    return res


def sdof_step_analytic(t: np.ndarray, m: float, k: float, c: float, f0: float = 1.0) -> dict:
    """Exact response of m x'' + c x' + k x = f0 (step at t = 0, zero initial state)."""
    wn = math.sqrt(k / m)
    z = c / (2.0 * math.sqrt(k * m))
    wd = wn * math.sqrt(1.0 - z * z)
    e = np.exp(-z * wn * t)
    cos, sin = np.cos(wd * t), np.sin(wd * t)
    x = f0 / k * (1.0 - e * (cos + z / math.sqrt(1.0 - z * z) * sin))
    v = f0 / k * e * wn / math.sqrt(1.0 - z * z) * sin
    a = (f0 - k * x - c * v) / m
    return {"x": x, "v": v, "a": a}
