"""Linearisation of Model-Exchange FMUs (and of plain Python models) around an operating point.

x' = f(x, u), y = g(x, u)  ->  A = df/dx, B = df/du, C = dg/dx, D = dg/du, by central
differences with steps scaled by the state nominals (h_j = rel_step * max(|x_j|, nom_j);
rel_step = 1e-5, near the cube root of machine epsilon, balances truncation and round-off),
or by fmi2GetDirectionalDerivative when the FMU provides it. States are ordered as the
FMU's ModelStructure/Derivatives list; inputs and outputs as the names passed in. FMI 3.0
FMUs go through :mod:`vco_cosim.analysis.linearize_fmi3` (array elements as scalars).

FMUs are extracted under the run's temporary folder
(:func:`vco_cosim.cosim.isolation.temp_root`) and every FMI call of a session is marked on
the breadcrumb (:mod:`vco_cosim.cosim.breadcrumb`), as the co-simulation slaves do.
"""

from __future__ import annotations

import contextlib
import ctypes
import shutil
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vco_cosim.cosim import breadcrumb
from vco_cosim.cosim.isolation import temp_root
from vco_cosim.errors import FmuError

StateSpace = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
Model = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def central_difference(
    model: Model,
    x0: Sequence[float],
    u0: Sequence[float],
    x_scale: Sequence[float] | None = None,
    u_scale: Sequence[float] | None = None,
    rel_step: float = 1e-5,
) -> StateSpace:
    """(A, B, C, D) of ``model(x, u) -> (xdot, y)`` by central differences at (x0, u0).

    Step for variable j: rel_step * max(|z0_j|, scale_j) (scale defaults to 1).
    """
    x0, u0 = np.asarray(x0, float), np.asarray(u0, float)
    xs = np.ones_like(x0) if x_scale is None else np.abs(np.asarray(x_scale, float))
    us = np.ones_like(u0) if u_scale is None else np.abs(np.asarray(u_scale, float))
    z0 = np.concatenate([x0, u0])
    steps = rel_step * np.maximum(np.abs(z0), np.concatenate([xs, us]))
    nx = x0.size
    cols = []
    for j, h in enumerate(steps):
        dz = np.zeros_like(z0)
        dz[j] = h
        fp, gp = model((z0 + dz)[:nx], (z0 + dz)[nx:])
        fm, gm = model((z0 - dz)[:nx], (z0 - dz)[nx:])
        cols.append(np.concatenate([np.ravel(fp) - np.ravel(fm), np.ravel(gp) - np.ravel(gm)]))
    jac = np.column_stack(cols) / (2.0 * steps) if cols else np.zeros((0, 0))
    return jac[:nx, :nx], jac[:nx, nx:], jac[nx:, :nx], jac[nx:, nx:]


class _MeInstance:
    """A Model-Exchange FMU instance in continuous-time mode, evaluated at (x, u)."""

    def __init__(self, fmu: Any, md: Any, inputs: Sequence[str], outputs: Sequence[str]):
        self.fmu, self.md = fmu, md
        by_name = {v.name: v for v in md.modelVariables}
        missing = [n for n in (*inputs, *outputs) if n not in by_name]
        if missing:
            raise FmuError(f"{md.modelName}: no variable named {', '.join(missing)}")
        self.u_vars = [by_name[n] for n in inputs]
        self.y_vrs = [by_name[n].valueReference for n in outputs]
        self.u_vrs = [v.valueReference for v in self.u_vars]
        self.der_vrs = [d.variable.valueReference for d in md.derivatives]
        self.x_vrs = [d.variable.derivative.valueReference for d in md.derivatives]
        self.nx = len(self.der_vrs)
        self._x = np.zeros(self.nx)
        self._dx = np.zeros(self.nx)

    def _ptr(self, a: np.ndarray) -> Any:
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def nominals(self) -> np.ndarray:
        nom = np.ones(self.nx)
        if self.nx:
            self.fmu.getNominalsOfContinuousStates(self._ptr(nom), self.nx)
        return nom

    def set_point(self, x: np.ndarray, u: np.ndarray) -> None:
        self._x[:] = x
        if self.nx:
            self.fmu.setContinuousStates(self._ptr(self._x), self.nx)
        if self.u_vrs:
            self.fmu.setReal(self.u_vrs, list(map(float, u)))

    def __call__(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.set_point(x, u)
        if self.nx:
            self.fmu.getDerivatives(self._ptr(self._dx), self.nx)
        y = np.array(self.fmu.getReal(self.y_vrs)) if self.y_vrs else np.zeros(0)
        return self._dx.copy(), y

    def directional(self, x: np.ndarray, u: np.ndarray) -> StateSpace:
        """Jacobians from fmi2GetDirectionalDerivative, one known variable at a time."""
        self.set_point(x, u)
        unknown = self.der_vrs + self.y_vrs
        cols = [
            np.array(self.fmu.getDirectionalDerivative(unknown, [vr], [1.0]))
            for vr in self.x_vrs + self.u_vrs
        ]
        jac = np.column_stack(cols) if cols else np.zeros((len(unknown), 0))
        n = self.nx
        return jac[:n, :n], jac[:n, n:], jac[n:, :n], jac[n:, n:]


class _MarkedFmu:
    """An fmpy FMU2Model whose FMI methods mark the breadcrumb (``getReal`` ->
    fmi2GetReal, ...); everything else passes through."""

    def __init__(self, fmu: Any, label: str) -> None:
        self._fmu = fmu
        self._crumb = breadcrumb.active()
        self._base = self._crumb.register(label)

    def __getattr__(self, name: str) -> Any:
        value = getattr(self._fmu, name)
        call = name if name.startswith("fmi2") else f"fmi2{name[:1].upper()}{name[1:]}"
        if not callable(value) or call not in breadcrumb.CALL_ID:
            return value
        marked = breadcrumb.marked(self._crumb, self._base | breadcrumb.CALL_ID[call], value)
        if name != "setTime":
            return marked
        reals = self._crumb.reals

        def set_time(t: float) -> Any:
            reals[breadcrumb.TIME] = t
            return marked(t)

        return set_time


def _marked_model(md: Any, tmp: str, label: str) -> Any:
    """Load the ME binary of ``md`` from ``tmp`` (the load itself marked as dlopen)."""
    from fmpy.fmi2 import FMU2Model

    crumb = breadcrumb.active()
    load = breadcrumb.marked(crumb, crumb.register(label) | breadcrumb.CALL_ID["dlopen"], FMU2Model)
    fmu = load(
        guid=md.guid,
        unzipDirectory=tmp,
        modelIdentifier=md.modelExchange.modelIdentifier,
        instanceName="linearize",
    )
    return _MarkedFmu(fmu, label)


@contextlib.contextmanager
def _me_session(
    path: Path, parameters: Mapping[str, float] | None, at_time: float = 0.0
) -> Iterator[tuple[Any, Any]]:
    """Instantiate, parametrise and initialise the ME interface; clean up afterwards."""
    from fmpy import extract

    from vco_cosim.fmu.inspect import open_fmu_description

    md = open_fmu_description(path)
    if md.modelExchange is None:
        raise FmuError(f"{path}: no Model-Exchange interface; linearize_fmu needs one")
    if md.fmiVersion.startswith("3."):
        from vco_cosim.analysis.linearize_fmi3 import fmi3_me_session

        with fmi3_me_session(path, md, parameters or {}, at_time) as session:
            yield session
        return
    tmp = tempfile.mkdtemp(prefix="vco_lin_", dir=temp_root())
    fmu = None
    try:
        extract(str(path), tmp)
        breadcrumb.active().reals[breadcrumb.TIME] = float(at_time)
        fmu = _marked_model(md, tmp, f"{path.name} (linearisation)")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        _set_parameters(fmu, md, path, parameters or {})
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        while fmu.newDiscreteStates()[0]:
            pass
        fmu.enterContinuousTimeMode()
        fmu.setTime(float(at_time))
        yield fmu, md
    finally:
        if fmu is not None:
            with contextlib.suppress(Exception):
                fmu.terminate()
            with contextlib.suppress(Exception):
                fmu.freeInstance()
        shutil.rmtree(tmp, ignore_errors=True)


def _set_parameters(fmu: Any, md: Any, path: Path, parameters: Mapping[str, float]) -> None:
    by_name = {v.name: v for v in md.modelVariables}
    for name, value in parameters.items():
        var = by_name.get(name)
        if var is None:
            raise FmuError(f"{path}: no variable named {name!r} (parameter override)")
        fmu.setReal([var.valueReference], [float(value)])


def linearize_fmu(
    path: str | Path,
    inputs: Sequence[str],
    outputs: Sequence[str],
    parameters: Mapping[str, float] | None = None,
    x0: Sequence[float] | None = None,
    rel_step: float = 1e-5,
    directional: bool | None = None,
    at_time: float = 0.0,
) -> StateSpace:
    """Linearise a Model-Exchange FMU at states ``x0`` (default 0), inputs 0, time ``at_time``.

    ``directional``: None uses fmi2GetDirectionalDerivative when the FMU reports
    providesDirectionalDerivative, else central differences with steps scaled by the
    state nominals; True/False forces the choice.
    """
    path = Path(path)
    with _me_session(path, parameters, at_time) as (fmu, md):
        inst = _MeInstance(fmu, md, inputs, outputs)
        x = np.zeros(inst.nx) if x0 is None else np.asarray(x0, float)
        if x.size != inst.nx:
            raise ValueError(f"{path}: x0 has {x.size} entries, the FMU has {inst.nx} states")
        u = np.zeros(len(inputs))
        if directional is None:
            directional = bool(md.modelExchange.providesDirectionalDerivative)
        if directional:
            return inst.directional(x, u)
        u_scale = [_nominal(v) for v in inst.u_vars]
        return central_difference(inst, x, u, inst.nominals(), u_scale, rel_step)


def _nominal(var: Any) -> float:
    try:
        return abs(float(var.nominal)) or 1.0
    except (TypeError, ValueError):
        return 1.0


def state_names(path: str | Path) -> list[str]:
    """Names of the FMU's continuous states, in the row/column order of linearize_fmu's A."""
    from vco_cosim.fmu.inspect import open_fmu_description

    md = open_fmu_description(path)
    if md.fmiVersion.startswith("3."):
        from vco_cosim.analysis.linearize_fmi3 import state_names3

        return state_names3(md)
    return [d.variable.derivative.name for d in md.derivatives]
