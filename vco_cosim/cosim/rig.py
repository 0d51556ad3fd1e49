"""A rig: the slaves of one co-simulation, bound to their port roles.

Two shapes exist. *Coupled*: a structure slave (force in, motion out) and an actuator
slave (motion in, force out), coupled by the master. *Monolithic*: one rig FMU holding
structure, actuator and shaker (``u`` and ``F_disturbance`` in, motion out), the
reference for the coupled co-simulation. :func:`build_rig` makes either from a
:class:`RigConfig`; :meth:`Rig.from_slaves` wraps ready slaves (tests, fakes).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vco_cosim.cosim.config import ActuatorSpec, RigConfig, SlaveSpec, looks_like_mass
from vco_cosim.cosim.me_compiled import (
    CompiledMESlave,
    compiled_available,
    compiled_fmi3_cs,
    compiled_fmi3_me,
    has_array_ports,
)
from vco_cosim.cosim.ports import LIBRARY_PORTS, REAL_TYPES, BoundPorts, bind_ports
from vco_cosim.cosim.presets import find_preset
from vco_cosim.cosim.signals import DisturbanceSpec
from vco_cosim.cosim.slaves import CoSimSlave, ModelExchangeSlave, Slave, read_description
from vco_cosim.errors import ConfigError, FmuError, plain


@dataclass
class Rig:
    """Slaves + port maps + the run settings taken from the configuration."""

    structure: Slave
    structure_ports: BoundPorts
    actuator: Slave | None = None
    actuator_ports: BoundPorts | None = None
    structure_parameters: dict[str, float] = field(default_factory=dict)
    actuator_parameters: dict[str, float] = field(default_factory=dict)
    #: nominal actuator model (m0, k0, c0) for the controller design
    actuator_nominal: dict[str, float] = field(default_factory=dict)
    disturbance: DisturbanceSpec = field(default_factory=DisturbanceSpec)
    sensor_noise_std: float = 0.0
    seed: int = 1
    step: float = 5e-5
    duration: float = 2.0
    divergence_bound: float = 1e6
    band: tuple[float, float] = (50.0, 1000.0)
    fast_path: bool = True
    #: "predictor": the structure gets the actuator force's slope over the step, the
    #: actuator the host motion's slopes (where the FMUs interpolate inputs); "zoh": held
    coupling: str = "predictor"
    config: RigConfig | None = None
    _used: bool = False

    @property
    def monolithic(self) -> bool:
        """True for a single rig FMU (no separate actuator slave)."""
        return self.actuator is None

    @property
    def slaves(self) -> list[Slave]:
        return [s for s in (self.structure, self.actuator) if s is not None]

    @classmethod
    def from_slaves(
        cls,
        structure: Slave,
        actuator: Slave | None = None,
        structure_ports: dict[str, str] | None = None,
        actuator_ports: dict[str, str] | None = None,
        **settings: Any,
    ) -> Rig:
        """A rig of ready slaves; ports default to the library's variable names."""
        role = "structure" if actuator is not None else "rig"
        s_ports = bind_ports(
            role,
            structure_ports or LIBRARY_PORTS[role],
            structure.variables,
            where=f"[{role}.ports]",
            fmu_name=structure.source,
        )
        a_ports = None
        if actuator is not None:
            a_ports = bind_ports(
                "actuator",
                actuator_ports or LIBRARY_PORTS["actuator"],
                actuator.variables,
                where="[actuator.ports]",
                fmu_name=actuator.source,
            )
        return cls(
            structure=structure,
            structure_ports=s_ports,
            actuator=actuator,
            actuator_ports=a_ports,
            **settings,
        )

    def interpolates_disturbance(self) -> bool:
        """Whether the disturbance slope is given to the structure inside each step."""
        mode = self.disturbance.interpolation
        if mode == "hold":
            return False
        can = self.structure.can_interpolate_inputs
        if mode == "linear" and not can:
            raise ConfigError(
                f"[disturbance] interpolation: {self.structure.source} cannot interpolate inputs"
            )
        return can

    def coupling_flags(self) -> int:
        """Bit flags of the master: 1 disturbance slope, 2 force slope, 4 host slopes."""
        flags = 1 if self.interpolates_disturbance() else 0
        if self.actuator is not None and self.coupling == "predictor":
            if self.structure.can_interpolate_inputs:
                flags |= 2
            if self.actuator.can_interpolate_inputs:
                flags |= 4
        return flags

    def start(self, start_time: float = 0.0) -> None:
        """(Re)initialise every slave with its parameters: a fresh run from ``start_time``."""
        for slave, params in (
            (self.structure, self.structure_parameters),
            (self.actuator, self.actuator_parameters),
        ):
            if slave is None:
                continue
            if self._used:
                slave.reset()
            slave.set_parameters(params)
            slave.initialize(start_time)
        self._used = True

    def close(self) -> None:
        for slave in self.slaves:
            slave.close()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --- building from a configuration -------------------------------------------------------


@dataclass
class _Resolved:
    path: Path
    role: str
    ports: dict[str, str]
    parameters: dict[str, float]
    defaults: dict[str, float]


def _resolve(cfg: RigConfig, spec: SlaveSpec) -> _Resolved:
    """The FMU file, role, ports and merged parameter overrides of a slave spec."""
    where = f"{cfg.source}: [{spec.section}] preset"
    if spec.preset is not None:
        preset = find_preset(spec.preset, where)
        ports = {**preset.ports, **spec.ports}
        params = {**preset.parameters, **spec.parameters}
        return _Resolved(preset.path, preset.role, ports, params, preset.defaults)
    assert spec.fmu is not None
    role = spec.role
    ports = spec.ports or dict(LIBRARY_PORTS[role])
    return _Resolved(spec.fmu, role, ports, dict(spec.parameters), {})


#: a CS FMU whose internal step exceeds this many communication steps is flagged
COARSE_STEP_RATIO = 10.0


def coarse_internal_step(md: Any, step: float) -> float:
    """The CS FMU's internal step (FMI 3 fixedInternalStepSize, else the
    DefaultExperiment stepSize) if it is > COARSE_STEP_RATIO * ``step``, else 0."""
    cs = md.coSimulation
    if cs is None:
        return 0.0
    internal = getattr(cs, "fixedInternalStepSize", None)
    if internal is None and md.defaultExperiment is not None:
        internal = md.defaultExperiment.stepSize
    try:
        value = float(internal)
    except (TypeError, ValueError):
        return 0.0
    return value if value > COARSE_STEP_RATIO * step else 0.0


def _open_slave(cfg: RigConfig, spec: SlaveSpec, path: Path, name: str) -> Slave:
    md = read_description(path)
    interface = spec.interface
    where = f"{cfg.source}: [{spec.section}] interface"
    if md.coSimulation is None and md.modelExchange is None:
        raise ConfigError(
            f"{where}: {path.name} has neither Co-Simulation nor Model Exchange "
            "(Scheduled Execution only); it cannot be a structure"
        )
    coarse = coarse_internal_step(md, cfg.step)
    if interface == "auto":
        interface = "cs" if md.coSimulation is not None else "me"
        if coarse and md.modelExchange is not None:
            interface = "me"
    if interface == "cs" and coarse:
        warnings.warn(
            f"{where}: {path.name} steps internally by {plain(coarse)} s, coarser than "
            f"the communication step {plain(cfg.step)} s; results may be inaccurate",
            RuntimeWarning,
            stacklevel=2,
        )
    if interface == "cs" and md.coSimulation is None:
        raise ConfigError(f'{where}: {path.name} has no Co-Simulation interface (use "me")')
    if interface == "me" and md.modelExchange is None:
        raise ConfigError(f"{where}: {path.name} has no Model Exchange interface")
    return open_slave(path, name, md, interface, spec.rtol, spec.me_solver, spec.section)


def open_slave(
    path: Path,
    name: str,
    md: Any,
    interface: str,
    rtol: float,
    me_solver: str = "compiled",
    section: str | None = None,
) -> Slave:
    """The slave class for ``md``'s FMI version, ``interface`` ("cs" or "me") and
    ``me_solver`` ("compiled" or "cvode"); ``section`` names the config table in messages."""
    if md.fmiVersion.startswith("3."):
        from vco_cosim.cosim.slaves_fmi3 import Fmi3CoSimSlave, Fmi3ModelExchangeSlave

        compiled = compiled_available()
        if interface == "cs":
            return compiled_fmi3_cs(path, name, md) if compiled else Fmi3CoSimSlave(path, name, md)
        if me_solver == "compiled" and compiled and not has_array_ports(md):
            return compiled_fmi3_me(path, name, md, rtol, section or name)
        return Fmi3ModelExchangeSlave(path, name, md, rtol=rtol)
    if interface == "cs":
        return CoSimSlave(path, name, md)
    if me_solver == "compiled" and compiled_available():
        return CompiledMESlave(path, name, md, rtol=rtol, section=section or name)
    return ModelExchangeSlave(path, name, md, rtol=rtol)


def _check_parameters(cfg: RigConfig, section: str, slave: Slave, params: dict) -> None:
    where = f"{cfg.source}: [{section}.parameters]"
    for name, value in params.items():
        var = slave.variables.get(name)
        if var is None:
            raise ConfigError(f"{where} {name}: parameter '{name}' not found in {slave.source}")
        if var.causality == "structuralParameter":
            _check_structural(where, name, var, value)
            continue
        if var.type not in REAL_TYPES:
            raise ConfigError(f"{where} {name}: '{name}' is {var.type}, not Real/Float64")
        settable = var.causality == "parameter" and var.variability in ("fixed", "tunable")
        version = getattr(getattr(slave, "md", None), "fmiVersion", "")
        initial_input = var.causality == "input" and version.startswith("3.")
        if not (settable or initial_input):
            raise ConfigError(
                f"{where} {name}: '{name}' is {var.causality}/{var.variability} in "
                f"{slave.source}, not a settable parameter"
            )
        problem = shape_problem(value, var.shape)
        if problem:
            raise ConfigError(f"{where} {name}: {problem}")
        if var.shape:
            continue
        if looks_like_mass(name, var.unit) and value <= 0:
            raise ConfigError(f"{where} {name}: a mass must be > 0, got {plain(value)}")


def _check_structural(where: str, name: str, var: Any, value: Any) -> None:
    """An FMI 3.0 structural parameter (an array size): a whole number >= 0."""
    from vco_cosim.cosim.slaves_fmi3 import INTEGER_TYPES

    if var.type not in INTEGER_TYPES:
        raise ConfigError(f"{where} {name}: '{name}' is {var.type}, not an integer size")
    if isinstance(value, list) or float(value) != int(value) or value < 0:
        raise ConfigError(
            f"{where} {name}: structural parameter '{name}' must be a whole number >= 0, "
            f"got {plain(value)}"
        )


def shape_problem(value: Any, shape: tuple[int, ...]) -> str:
    """Why ``value`` (a number, or a flat/nested list) cannot set a variable of ``shape``."""
    expected = f"[{', '.join(map(str, shape))}]"
    if not isinstance(value, list):
        return f"is an array {expected}; give a list of {math.prod(shape)} numbers" if shape else ""
    if not shape:
        return "is a scalar; give one number, not a list"
    if -1 in shape:
        return "its dimensions are not known"
    got = _nested_shape(value)
    if got == (math.prod(shape),) or got == shape:
        return ""
    given = "ragged" if got is None else f"[{', '.join(map(str, got))}]"
    return f"expected shape {expected} (or {math.prod(shape)} numbers row-major), got {given}"


def _nested_shape(value: Any) -> tuple[int, ...] | None:
    """Shape of a rectangular nested list of numbers, None if ragged."""
    if not isinstance(value, list):
        return ()
    inner = {_nested_shape(item) for item in value}
    if len(inner) > 1 or None in inner:
        return None
    return (len(value), *(inner.pop() if inner else ()))


def _start_value(slave: Slave, name: str, where: str) -> float:
    var = slave.variables.get(name)
    if var is None or var.start is None:
        raise ConfigError(f"{where}: parameter '{name}' not found in {slave.source}")
    return float(var.start)


def _actuator_models(
    cfg: RigConfig, spec: ActuatorSpec, slave: Slave, params: dict[str, float]
) -> tuple[dict[str, float], dict[str, float]]:
    """(nominal m0/k0/c0 for the design, parameters of the simulated actuator)."""
    where = f"{cfg.source}: [actuator]"
    names = spec.parameter_names
    nominal = {}
    for key, pname in names.items():
        nominal[key] = params.get(pname, _start_value(slave, pname, f"{where} {key}"))
    physical = dict(params)
    physical[names["k0"]] = nominal["k0"] * (1.0 + spec.stiffness_error)
    physical[names["c0"]] = nominal["c0"] * (1.0 + spec.damping_error)
    return nominal, physical


def _nominal_from_preset(cfg: RigConfig, spec: ActuatorSpec) -> dict[str, float]:
    """Nominal actuator of a monolithic rig: from the [actuator] preset, not simulated."""
    res = _resolve(cfg, spec)
    merged = {**res.defaults, **res.parameters}
    names = spec.parameter_names
    out = {}
    for key, pname in names.items():
        if pname not in merged:
            md_vars = {v.name: v for v in read_description(res.path).modelVariables}
            if pname not in md_vars or md_vars[pname].start is None:
                raise ConfigError(
                    f"{cfg.source}: [actuator] {key}: parameter '{pname}' "
                    f"not found in {res.path.name}"
                )
            merged[pname] = float(md_vars[pname].start)
        out[key] = merged[pname]
    return out


def _rig_actuator(cfg: RigConfig, rig: Slave, nominal: dict[str, float]) -> dict[str, float]:
    """The simulated actuator inside a rig FMU (``act.m0`` ...): nominal with ErK, ErC."""
    spec = cfg.actuator
    factors = {"m0": 1.0, "k0": 1.0 + spec.stiffness_error, "c0": 1.0 + spec.damping_error}
    names = spec.parameter_names
    out = {}
    for key, pname in names.items():
        full = f"{spec.rig_prefix}{pname}"
        if full in rig.variables:
            out[full] = nominal[key] * factors[key]
        elif factors[key] != 1.0:
            raise ConfigError(
                f"{cfg.source}: [actuator] rig_prefix: the rig FMU {rig.source} "
                f"has no parameter '{full}' to apply the actuator error to"
            )
    return out


def build_rig(cfg: RigConfig) -> Rig:
    """Open the FMUs of ``cfg``, check ports and parameters, and return the rig."""
    slaves: list[Slave] = []
    try:
        return _build(cfg, slaves)
    except BaseException:
        for slave in slaves:
            slave.close()
        raise


def _settings(cfg: RigConfig) -> dict[str, Any]:
    return dict(
        disturbance=cfg.disturbance,
        sensor_noise_std=cfg.sensor_noise_std,
        seed=cfg.seed,
        step=cfg.step,
        duration=cfg.duration,
        divergence_bound=cfg.divergence_bound,
        band=cfg.band,
        fast_path=cfg.fast_path,
        coupling=cfg.coupling,
        config=cfg,
    )


def _resolve_structure(cfg: RigConfig, section: str, slave: Slave, params: dict) -> None:
    """FMI 3.0: array shapes from the structural parameters set in the config."""
    resolve = getattr(slave, "resolve_structure", None)
    if resolve is None:
        return
    where = f"{cfg.source}: [{section}.parameters]"
    for name, value in params.items():
        var = slave.variables.get(name)
        if var is not None and var.causality == "structuralParameter":
            _check_structural(where, name, var, value)
    resolve(params)


def _build(cfg: RigConfig, slaves: list[Slave]) -> Rig:
    main_spec = cfg.rig if cfg.rig is not None else cfg.structure
    assert main_spec is not None
    main = _resolve(cfg, main_spec)
    if main.role not in ("structure", "rig"):
        raise ConfigError(
            f"{cfg.source}: [{main_spec.section}] preset: "
            f"'{main_spec.preset}' is a {main.role}, not a structure or rig"
        )
    s = _open_slave(cfg, main_spec, main.path, "structure" if main.role == "structure" else "rig")
    slaves.append(s)
    _resolve_structure(cfg, main_spec.section, s, main.parameters)
    s_ports = bind_ports(
        main.role,
        main.ports,
        s.variables,
        where=f"{cfg.source}: [{main_spec.section}.ports]",
        fmu_name=s.source,
    )
    _check_parameters(cfg, main_spec.section, s, main.parameters)
    if main.role == "rig":
        nominal = _nominal_from_preset(cfg, cfg.actuator)
        params = {**_rig_actuator(cfg, s, nominal), **main.parameters}
        return Rig(
            structure=s,
            structure_ports=s_ports,
            structure_parameters=params,
            actuator_nominal=nominal,
            **_settings(cfg),
        )
    act = _resolve(cfg, cfg.actuator)
    if act.role != "actuator":
        raise ConfigError(
            f"{cfg.source}: [actuator] preset: '{cfg.actuator.preset}' is a "
            f"{act.role}, not an actuator"
        )
    a = _open_slave(cfg, cfg.actuator, act.path, "actuator")
    slaves.append(a)
    _resolve_structure(cfg, "actuator", a, act.parameters)
    a_ports = bind_ports(
        "actuator",
        act.ports,
        a.variables,
        where=f"{cfg.source}: [actuator.ports]",
        fmu_name=a.source,
    )
    _check_parameters(cfg, "actuator", a, act.parameters)
    nominal, physical = _actuator_models(cfg, cfg.actuator, a, act.parameters)
    _check_parameters(cfg, "actuator", a, physical)
    return Rig(
        structure=s,
        structure_ports=s_ports,
        actuator=a,
        actuator_ports=a_ports,
        structure_parameters=main.parameters,
        actuator_parameters=physical,
        actuator_nominal=nominal,
        **_settings(cfg),
    )


__all__ = ["Rig", "build_rig", "FmuError"]
