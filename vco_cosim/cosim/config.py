"""Rig configuration (TOML): load, check and hold every key of a co-simulation run.

Errors are :class:`ConfigError` naming the file, section and key, e.g.
``rig.toml: [simulation] step: must be > 0, got -1``. Checks that need the FMU (port
variables, their causality, parameter names) happen in :func:`vco_cosim.cosim.rig.build_rig`
and name the key the same way. See the README's configuration reference for every key.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vco_cosim.cosim.signals import DISTURBANCE_KINDS, DisturbanceSpec
from vco_cosim.errors import ConfigError, plain
from vco_cosim.tomlfile import file_problem, read_toml

DEFAULT_STEP = 5e-5
#: bound on |ErK|, |ErC| (fractions): at -1 the physical k0 or c0 vanishes; +1 (a doubled
#: k0 or c0) is physically possible but almost always a percentage typed as a fraction
MAX_ACTUATOR_ERROR = 1.0
DEFAULT_DIVERGENCE_BOUND = 1e6  # m/s^2 on |a|: far above any controlled response
INTERFACES = ("auto", "cs", "me")
SECTIONS = (
    "simulation",
    "structure",
    "actuator",
    "rig",
    "disturbance",
    "sensor",
    "controller",
    "vco",
    "band",
)


@dataclass
class SlaveSpec:
    """One FMU of the rig: a library preset or a file, its port map and parameter overrides."""

    role: str
    section: str
    preset: str | None = None
    fmu: Path | None = None
    ports: dict[str, str] = field(default_factory=dict)
    parameters: dict[str, float] = field(default_factory=dict)
    interface: str = "auto"
    rtol: float = 1e-9


@dataclass
class ActuatorSpec(SlaveSpec):
    """The actuator: the simulated one deviates by ErK/ErC, the controller keeps nominal."""

    stiffness_error: float = 0.0
    damping_error: float = 0.0
    mass_parameter: str = "m0"
    stiffness_parameter: str = "k0"
    damping_parameter: str = "c0"
    #: prefix of the actuator's parameters inside a monolithic rig FMU
    rig_prefix: str = "act."

    @property
    def parameter_names(self) -> dict[str, str]:
        """The FMU parameter behind each of the design's m0, k0, c0 (Table 2.1)."""
        return {"m0": self.mass_parameter, "k0": self.stiffness_parameter,
                "c0": self.damping_parameter}  # fmt: skip


@dataclass
class RigConfig:
    """A complete, checked rig configuration."""

    source: str
    base_dir: Path
    step: float = DEFAULT_STEP
    duration: float = 2.0
    seed: int = 1
    divergence_bound: float = DEFAULT_DIVERGENCE_BOUND
    fast_path: bool = True
    coupling: str = "predictor"
    #: seconds one FMI call may take before the run is stopped (None: no limit)
    fmu_timeout: float | None = None
    #: run the FMUs in a supervised worker process (vco_cosim.cosim.isolation)
    isolate: bool = True
    structure: SlaveSpec | None = None
    actuator: ActuatorSpec = field(
        default_factory=lambda: ActuatorSpec(
            role="actuator", section="actuator", preset="proof-mass"
        )
    )
    rig: SlaveSpec | None = None
    disturbance: DisturbanceSpec = field(default_factory=DisturbanceSpec)
    sensor_noise_std: float = 0.0
    controller: dict[str, Any] = field(default_factory=lambda: {"kind": "none"})
    vco: dict[str, float] = field(default_factory=dict)
    band: tuple[float, float] = (50.0, 1000.0)
    raw: dict[str, Any] = field(default_factory=dict)
    #: run option (`--force`), not a file key: design even if the VCO violates (2.19)/(2.20)
    force_vco: bool = False

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.step))

    @property
    def sample_rate(self) -> float:
        return 1.0 / self.step

    @classmethod
    def from_dict(
        cls, d: dict[str, Any], source: str = "<config>", base_dir: Path | None = None
    ) -> RigConfig:
        """Check a parsed TOML document; relative paths resolve against ``base_dir``."""
        return _Parser(source, Path.cwd() if base_dir is None else Path(base_dir)).parse(d)

    def to_dict(self) -> dict[str, Any]:
        """The configuration as given (for the summary's config echo)."""
        return copy.deepcopy(self.raw)


def load_config(path: str | Path) -> RigConfig:
    """Read and check a rig configuration: a TOML file, or an SSP rig (``.ssd``/``.ssp``).

    A TOML file may name its rig with a top-level ``ssp = "rig.ssd"`` instead of port maps;
    an SSP file alone gives the rig with every other section at its default.
    """
    from vco_cosim.cosim.ssp import config_from_ssp, expand_ssp

    path = Path(path)
    problem = file_problem(path, "configuration file")
    if problem:
        raise ConfigError(f"{path}: {problem}")
    base_dir = path.resolve().parent
    if path.suffix.lower() in (".ssd", ".ssp"):
        data = config_from_ssp(path, {})
    else:
        data = expand_ssp(read_toml(path), base_dir)
    return RigConfig.from_dict(data, source=path.name, base_dir=base_dir)


# --- checking helpers --------------------------------------------------------------------

_MASS_NAME = re.compile(r"(^|[._])m(ass)?(\d*|\[\d+\])(_nom)?$", re.IGNORECASE)


def looks_like_mass(name: str, unit: str | None = None) -> bool:
    """True for a parameter that is a mass: unit kg, or named m, m1, m[2], mass, frame.m."""
    if unit is not None:
        return unit == "kg"
    return bool(_MASS_NAME.search(name))


def actuator_error_problem(fraction: float, key: str, symbol: str) -> str:
    """Why ``fraction`` cannot be the actuator error ``key`` (ErK on k0, ErC on c0), or "".

    Errors are fractions (0.1 = +10 %) with |error| < :data:`MAX_ACTUATOR_ERROR`: -1 or
    below makes the physical ``symbol`` zero or negative; +1 or above is refused too, with
    the percentage reading as a hint (50 was meant as 0.5 far more often than as +5000 %).
    """
    if abs(fraction) < MAX_ACTUATOR_ERROR:
        return ""
    given = _plain(fraction)
    hint = f"{key} is a fraction: did you mean {fraction / 100:g} ({given} %)?"
    if fraction <= -MAX_ACTUATOR_ERROR:
        return f"{given} ({100 * fraction:g} %) makes the physical {symbol} <= 0; {hint}"
    return f"{given} is {100 * fraction:+g} %; {hint} (|{key}| must be < 1)"


def _plain(value: float) -> str:
    """A number as the user wrote it: 50 for 50.0, else the (Python) float's repr."""
    value = float(value)
    return str(int(value)) if value.is_integer() and abs(value) < 1e15 else repr(value)


class _Parser:
    def __init__(self, source: str, base_dir: Path) -> None:
        self.source = source
        self.base_dir = base_dir

    def err(self, section: str, key: str, problem: str) -> ConfigError:
        return ConfigError(f"{self.source}: [{section}] {key}: {problem}")

    def table(self, d: dict[str, Any], name: str) -> dict[str, Any]:
        value = d.get(name, {})
        if not isinstance(value, dict):
            raise ConfigError(f"{self.source}: [{name}] must be a table")
        return value

    def keys(self, section: str, table: dict[str, Any], allowed: tuple[str, ...]) -> None:
        for key in table:
            if key not in allowed:
                raise self.err(section, key, f"unknown key (allowed: {', '.join(allowed)})")

    def number(
        self,
        section: str,
        table: dict[str, Any],
        key: str,
        default: float | None,
        check: Callable[[float], bool] | None = None,
        rule: str = "",
    ) -> float | None:
        if key not in table:
            return default
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.err(section, key, f"must be a number, got {plain(value)}")
        if not math.isfinite(value):
            raise self.err(section, key, f"must be finite, got {plain(value)}")
        if check is not None and not check(float(value)):
            raise self.err(section, key, f"must be {rule}, got {plain(value)}")
        return float(value)

    def string(
        self, section: str, table: dict, key: str, default: str | None, choices=None
    ) -> str | None:
        if key not in table:
            return default
        value = table[key]
        if not isinstance(value, str):
            raise self.err(section, key, f"must be a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.err(section, key, f"must be one of {', '.join(choices)}; got {value!r}")
        return value

    def parse(self, d: dict[str, Any]) -> RigConfig:
        if not isinstance(d, dict):
            raise ConfigError(f"{self.source}: a configuration must be a table")
        for name in d:
            if name not in SECTIONS:
                raise ConfigError(
                    f"{self.source}: [{name}]: unknown section (allowed: {', '.join(SECTIONS)})"
                )
        cfg = RigConfig(source=self.source, base_dir=self.base_dir, raw=copy.deepcopy(d))
        self.simulation(self.table(d, "simulation"), cfg)
        self.band(self.table(d, "band"), cfg)
        self.slaves(d, cfg)
        cfg.disturbance = self.disturbance(self.table(d, "disturbance"), cfg)
        self.sensor(self.table(d, "sensor"), cfg)
        cfg.controller = self.controller(self.table(d, "controller"))
        self.adaptation(cfg)
        cfg.vco = self.vco(self.table(d, "vco"))
        return cfg

    def simulation(self, t: dict[str, Any], cfg: RigConfig) -> None:
        s = "simulation"
        self.keys(
            s,
            t,
            ("step", "duration", "seed", "divergence_bound", "fast_path", "coupling",
             "fmu_timeout", "isolate"),
        )  # fmt: skip
        cfg.coupling = self.string(s, t, "coupling", "predictor", ("predictor", "zoh"))
        pos = (lambda v: v > 0), "> 0"
        cfg.step = self.number(s, t, "step", DEFAULT_STEP, *pos)
        cfg.duration = self.number(s, t, "duration", 2.0, *pos)
        cfg.divergence_bound = self.number(s, t, "divergence_bound", DEFAULT_DIVERGENCE_BOUND, *pos)
        seed = t.get("seed", 1)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise self.err(s, "seed", f"must be a non-negative integer, got {plain(seed)}")
        cfg.seed = seed
        fast = t.get("fast_path", True)
        if not isinstance(fast, bool):
            raise self.err(s, "fast_path", f"must be true or false, got {fast!r}")
        cfg.fast_path = fast
        cfg.fmu_timeout = self.number(s, t, "fmu_timeout", None, *pos)
        isolate = t.get("isolate", True)
        if not isinstance(isolate, bool):
            raise self.err(s, "isolate", f"must be true or false, got {isolate!r}")
        cfg.isolate = isolate
        ratio = cfg.duration / cfg.step
        if ratio < 1:
            raise self.err(s, "duration", f"{cfg.duration} s is shorter than one step")
        if abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise self.err(
                s,
                "step",
                f"{cfg.step} s does not divide duration {cfg.duration} s into whole steps",
            )

    def band(self, t: dict[str, Any], cfg: RigConfig) -> None:
        self.keys("band", t, ("low", "high"))
        low = self.number("band", t, "low", 50.0, lambda v: v > 0, "> 0")
        high = self.number("band", t, "high", 1000.0, lambda v: v > low, f"> low ({low} Hz)")
        nyquist = 0.5 / cfg.step
        if high >= nyquist:
            raise ConfigError(
                f"{self.source}: [band] high: {high:g} Hz is not below the Nyquist frequency "
                f"fs/2 = {nyquist:g} Hz of [simulation] step = {cfg.step:g} s"
            )
        cfg.band = (low, high)

    def slave(self, section: str, t: dict[str, Any], role: str) -> SlaveSpec:
        common = ("preset", "fmu", "ports", "parameters", "interface", "rtol")
        extra = (
            "stiffness_error",
            "damping_error",
            "mass_parameter",
            "stiffness_parameter",
            "damping_parameter",
            "rig_prefix",
        )
        self.keys(section, t, common + (extra if role == "actuator" else ()))
        preset = self.string(section, t, "preset", None)
        fmu = self.string(section, t, "fmu", None)
        if preset and fmu:
            raise self.err(section, "fmu", "give either preset or fmu, not both")
        if not preset and not fmu:
            if role != "actuator":
                raise self.err(section, "preset", "missing (give preset or fmu)")
            preset = "proof-mass"
        spec_cls = ActuatorSpec if role == "actuator" else SlaveSpec
        spec = spec_cls(role=role, section=section, preset=preset)
        if fmu:
            spec.fmu = (self.base_dir / fmu).resolve()
            if file_problem(spec.fmu):
                raise self.err(section, "fmu", f"{file_problem(spec.fmu)}: {spec.fmu}")
        spec.ports = self.ports(section, self.table(t, "ports") if "ports" in t else {})
        spec.parameters = self.parameters(section, t.get("parameters", {}))
        spec.interface = self.string(section, t, "interface", "auto", INTERFACES)
        spec.rtol = self.number(section, t, "rtol", 1e-9, lambda v: 0 < v < 1, "in (0, 1)")
        if isinstance(spec, ActuatorSpec):
            self.actuator_extra(section, t, spec)
        return spec

    def ports(self, section: str, t: dict[str, Any]) -> dict[str, str]:
        for key, value in t.items():
            if not isinstance(value, str):
                raise self.err(f"{section}.ports", key, f"must be a variable name, got {value!r}")
        return dict(t)

    def parameters(self, section: str, t: Any) -> dict[str, Any]:
        where = f"{section}.parameters"
        if not isinstance(t, dict):
            raise ConfigError(f"{self.source}: [{where}] must be a table")
        out: dict[str, Any] = {}
        for key, value in t.items():
            if isinstance(value, list):
                out[key] = self.array_parameter(where, key, value)
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise self.err(where, key, f"must be a number, got {plain(value)}")
            if not math.isfinite(value):
                raise self.err(where, key, f"must be finite, got {plain(value)}")
            if looks_like_mass(key) and value <= 0:
                raise self.err(where, key, f"a mass must be > 0, got {plain(value)}")
            out[key] = float(value)
        return out

    def array_parameter(self, where: str, key: str, value: list) -> list:
        """An array parameter (flat row-major or nested lists) of finite numbers, as
        floats; the FMU's dimensions are checked when the rig is built."""
        if not value:
            raise self.err(where, key, "an array parameter must not be empty")
        out = []
        for item in value:
            if isinstance(item, list):
                out.append(self.array_parameter(where, key, item))
            elif isinstance(item, bool) or not isinstance(item, int | float):
                raise self.err(where, key, f"array entries must be numbers, got {plain(item)}")
            elif not math.isfinite(item):
                raise self.err(where, key, f"array entries must be finite, got {plain(item)}")
            else:
                out.append(float(item))
        return out

    def actuator_extra(self, section: str, t: dict[str, Any], spec: ActuatorSpec) -> None:
        for key, symbol in (("stiffness_error", "k0"), ("damping_error", "c0")):
            value = self.number(section, t, key, 0.0)
            problem = actuator_error_problem(value, key, symbol)
            if problem:
                raise self.err(section, key, problem)
            setattr(spec, key, value)
        for key in ("mass_parameter", "stiffness_parameter", "damping_parameter", "rig_prefix"):
            setattr(spec, key, self.string(section, t, key, getattr(spec, key)))

    def slaves(self, d: dict[str, Any], cfg: RigConfig) -> None:
        if "rig" in d and "structure" in d:
            raise ConfigError(
                f"{self.source}: [rig] and [structure] exclude each other (a rig FMU "
                "contains the structure and the actuator)"
            )
        if "rig" in d:
            cfg.rig = self.slave("rig", self.table(d, "rig"), "rig")
        elif "structure" in d:
            cfg.structure = self.slave("structure", self.table(d, "structure"), "structure")
        else:
            raise ConfigError(f"{self.source}: [structure] (or [rig]) is missing")
        cfg.actuator = self.slave("actuator", self.table(d, "actuator"), "actuator")

    def disturbance(self, t: dict[str, Any], cfg: RigConfig) -> DisturbanceSpec:
        s = "disturbance"
        self.keys(
            s,
            t,
            (
                "kind",
                "variance",
                "mean",
                "amplitude",
                "frequency",
                "phase",
                "f_start",
                "f_end",
                "path",
                "column",
                "time_column",
                "scale",
                "interpolation",
            ),
        )
        nyq = 0.5 / cfg.step
        below = (lambda v: 0 < v < nyq), f"in (0, fs/2 = {nyq:g} Hz)"
        kind = self.string(s, t, "kind", "white-noise", DISTURBANCE_KINDS)
        spec = DisturbanceSpec(
            kind=kind,
            variance=self.number(s, t, "variance", 1.0, lambda v: v >= 0, ">= 0"),
            mean=self.number(s, t, "mean", 0.0),
            amplitude=self.number(s, t, "amplitude", 1.0),
            frequency=self.number(s, t, "frequency", 140.0, *below),
            phase=self.number(s, t, "phase", 0.0),
            f_start=self.number(s, t, "f_start", None, *below),
            f_end=self.number(s, t, "f_end", None, *below),
            path=None,
            column=self.string(s, t, "column", None),
            time_column=self.string(s, t, "time_column", None),
            scale=self.number(s, t, "scale", 1.0),
            interpolation=self.string(s, t, "interpolation", "auto", ("auto", "hold", "linear")),
        )
        path = self.string(s, t, "path", None)
        if kind == "csv":
            if path is None:
                raise self.err(s, "path", 'missing (kind = "csv" needs a file)')
            spec = _replace(spec, path=(self.base_dir / path).resolve())
            if file_problem(spec.path):
                raise self.err(s, "path", f"{file_problem(spec.path)}: {spec.path}")
        return spec

    def sensor(self, t: dict[str, Any], cfg: RigConfig) -> None:
        self.keys("sensor", t, ("noise_std",))
        cfg.sensor_noise_std = self.number("sensor", t, "noise_std", 0.0, lambda v: v >= 0, ">= 0")

    def controller(self, t: dict[str, Any]) -> dict[str, Any]:
        kind = self.string("controller", t, "kind", "none")
        if kind == "none":
            self.keys("controller", t, ("kind",))
        self.number("controller", t, "gain_scale", 1.0, math.isfinite, "finite")
        return {"kind": kind, **{k: v for k, v in t.items() if k != "kind"}}

    def adaptation(self, cfg: RigConfig) -> None:
        """An online-tuned controller must complete one SPSA iteration within the run."""
        if cfg.controller.get("kind") != "adaptive-lqr":
            return
        from vco_cosim.control.adaptive_lqr import OnlineTuning, run_length_problem

        m = cfg.controller.get("m", OnlineTuning.m)
        if isinstance(m, bool) or not isinstance(m, int) or m < 1:
            return  # the design names a bad m itself
        run = f"[simulation] duration {cfg.duration:g} s at step {cfg.step:g} s"
        problem = run_length_problem(m, cfg.n_steps, run)
        if problem:
            raise ConfigError(f"{self.source}: [controller] {problem}")

    def vco(self, t: dict[str, Any]) -> dict[str, float]:
        self.keys("vco", t, ("mv", "kv", "cv"))
        pos = (lambda v: v > 0), "> 0"
        out = {}
        for key in ("mv", "kv"):
            value = self.number("vco", t, key, None, *pos)
            if value is not None:
                out[key] = value
        cv = self.number("vco", t, "cv", None, lambda v: v >= 0, ">= 0")
        if cv is not None:
            out["cv"] = cv
        return out


def _replace(spec: DisturbanceSpec, **changes: Any) -> DisturbanceSpec:
    from dataclasses import replace

    return replace(spec, **changes)
