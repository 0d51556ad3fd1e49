"""A rig given as an SSP system structure (``.ssd`` file or ``.ssp`` zip) instead of a port map.

:func:`load_ssp` reads the SSD and returns the ``[structure]`` and ``[actuator]`` tables of
a rig configuration (``fmu``, ``ports``, ``parameters``), or a ``[rig]`` table for a single
monolithic rig FMU. :func:`config_from_ssp` merges them into a configuration document and
:func:`expand_ssp` does that for a document holding a top-level ``ssp = "file"`` key.

Convention (the SSD's top-level ``<ssd:System>``):

* Components: two FMUs (structure and actuator) or one rig FMU, ``source`` relative to the
  ``.ssd`` file (in an ``.ssp``: a member of the zip such as ``resources/sdof.fmu``).
  Connectors of each component are declared with their ``kind`` (input/output); the names
  are the FMU variable names.
* The system's own connectors (kind input/output) stand for the master's signals:

  ============  ======  ==========================  ========================================
  signal        kind    connector name              connects to
  ============  ======  ==========================  ========================================
  disturbance   input   ``disturbance`` or          structure.disturbance_input (this
                        ``F_disturbance``           connection says which component is the
                                                    structure)
  command       input   ``u`` or ``command``        actuator.command_input (rig: command_input)
  acceleration  output  ``acceleration`` or ``a``   from structure.acceleration
  displacement  output  ``displacement`` or ``x``   from structure.displacement (optional;
                                                    required for a rig FMU)
  velocity      output  ``velocity`` or ``v``       from structure.velocity (idem)
  ============  ======  ==========================  ========================================

* Component-to-component connections: ``actuator.F -> structure.Fin`` gives force_output and
  force_input; the two ``structure.* -> actuator.*`` connections give displacement /
  host_displacement and velocity / host_velocity. Which is which comes from the connector
  unit (``<ssc:Real unit="m"/>`` or ``"m/s"``, or an ``<ssd:Units>`` entry with the base
  units m and m/s) on either end, else from the system's displacement/velocity outputs;
  when one of the two is known that way, the other takes the remaining role.
* Parameters: ``<ssd:ParameterBindings>`` with inline ``<ssv:ParameterSet>`` or a ``source``
  ``.ssv`` file, on a component (bare names) or on the system (names ``structure.m``;
  ``prefix`` is prepended as the standard says). Real values only. Parameter mappings and
  linear transformations on connections are rejected (the master does not apply them).

The SSD is first validated against the SSP 1.x schema shipped with fmpy (``validate=False``
skips that). Every problem is a :class:`ConfigError` naming the file, the element and its
line.
"""

from __future__ import annotations

import copy
import hashlib
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from lxml import etree

from vco_cosim.errors import ConfigError
from vco_cosim.paths import user_cache_dir
from vco_cosim.tomlfile import file_problem

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
SSD_IN_SSP = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"

#: master signal -> (connector kind on the system, accepted names)
SYSTEM_SIGNALS: dict[str, tuple[str, tuple[str, ...]]] = {
    "disturbance": ("input", ("disturbance", "F_disturbance")),
    "command": ("input", ("u", "command")),
    "acceleration": ("output", ("acceleration", "a")),
    "displacement": ("output", ("displacement", "x")),
    "velocity": ("output", ("velocity", "v")),
}
SSP_KEYS = ("fmu", "ports")  # what an SSP defines; a base config must not give them
#: components of a closed rig (`vco-cosim export --ssp`), by their connectors: the
#: controller takes the place of the system's acceleration output and command input, the
#: disturbance source that of the disturbance input
CLOSED_ROLES: dict[str, dict[str, tuple[str, str]]] = {
    "controller": {"acceleration": ("output", "acceleration"), "u": ("input", "u")},
    "disturbance": {"disturbance": ("input", "disturbance")},
}
CLOSED_SIGNATURES = {
    "controller": {("acceleration", "input"), ("u", "output")},
    "disturbance": {("disturbance", "output")},
}
#: the run settings annotation of a closed rig (DefaultExperiment)
RUN_ANNOTATION = "org.vco-cosim.run"
RUN_KEYS = {"step": float, "duration": float, "divergence_bound": float, "coupling": str}
DISTURBANCE_MEMBER = "resources/disturbance.csv"


@dataclass
class _Connector:
    element: str | None  # None: the system itself
    name: str
    kind: str
    unit: str | None
    line: int


@dataclass
class _Source:
    """Where the SSD came from: a plain file or a member of an .ssp zip."""

    path: Path
    zip: zipfile.ZipFile | None = None
    units: dict[str, str] = field(default_factory=dict)  # unit name -> "m" | "m/s" | ""

    @property
    def label(self) -> str:
        return f"{self.path.name}:{SSD_IN_SSP}" if self.zip else self.path.name

    def err(self, what: str, line: int | None = None) -> ConfigError:
        at = f" (line {line})" if line else ""
        return ConfigError(f"{self.label}{at}: {what}")

    def read(self, ref: str, what: str, line: int | None) -> bytes:
        """A file the SSD refers to (an .ssv), relative to the SSD."""
        if self.zip is None:
            target = self.path.parent / ref
            if not target.is_file():
                raise self.err(f"{what}: no such file {target}", line)
            return target.read_bytes()
        name = _member(ref, self.label)
        if name not in self.zip.namelist():
            raise self.err(f"{what}: {ref!r} is not in {self.path.name}", line)
        return self.zip.read(name)


# --- public API --------------------------------------------------------------------------


def load_ssp(path: str | Path, *, validate: bool = True) -> dict[str, Any]:
    """The ``[structure]``/``[actuator]`` tables (or a ``[rig]`` table) of an SSD or SSP."""
    path = Path(path)
    problem = file_problem(path, "SSP/SSD file")
    if problem:
        raise ConfigError(f"{path}: {problem}")
    if path.suffix.lower() == ".ssp" or zipfile.is_zipfile(path):
        try:
            with zipfile.ZipFile(path) as zf:
                if SSD_IN_SSP not in zf.namelist():
                    raise ConfigError(f"{path.name}: no {SSD_IN_SSP} in the SSP archive")
                src = _Source(path, zf)
                return _load(src, zf.read(SSD_IN_SSP), validate)
        except zipfile.BadZipFile as exc:
            raise ConfigError(f"{path.name}: not a valid SSP zip ({exc})") from None
    return _load(_Source(path), path.read_bytes(), validate)


def config_from_ssp(path: str | Path, base: dict[str, Any] | None = None) -> dict[str, Any]:
    """``base`` (a config document) with its slave tables taken from the SSP at ``path``.

    The SSP gives ``fmu``, ``ports`` and ``parameters``; other keys of ``base``'s
    ``[structure]``/``[actuator]``/``[rig]`` (interface, rtol, stiffness_error, ...) stay, and
    ``base``'s ``parameters`` override the SSP's. ``fmu``, ``preset`` or ``ports`` in those
    tables of ``base`` conflict with the SSP and are an error.
    """
    doc = copy.deepcopy(base or {})
    tables = load_ssp(path)
    name = Path(path).name
    if "rig" in tables and "structure" in doc:
        raise ConfigError(f"{name} is a rig FMU system; remove [structure] from the config")
    if "structure" in tables and "rig" in doc:
        raise ConfigError(f"{name} has a structure and an actuator; remove [rig] from the config")
    for section in ("controller", "disturbance", "simulation"):
        table = tables.pop(section, None)
        if table is not None:
            doc[section] = (
                {**table, **doc.get(section, {})}
                if section == "simulation"
                else (doc.get(section) or table)
            )
    for section, table in tables.items():
        given = doc.get(section, {})
        if not isinstance(given, dict):
            raise ConfigError(f"[{section}] must be a table")
        for key in (*SSP_KEYS, "preset"):
            if key in given:
                raise ConfigError(
                    f"[{section}] {key}: the SSP {name} defines this rig; "
                    f"remove {key!r} from [{section}]"
                )
        params = {**table.get("parameters", {}), **given.get("parameters", {})}
        doc[section] = {**given, **table, "parameters": params}
    return doc


def expand_ssp(doc: dict[str, Any], base_dir: Path | str) -> dict[str, Any]:
    """A config document with a top-level ``ssp = "rig.ssd"`` key resolved (else as given)."""
    if "ssp" not in doc:
        return doc
    ref = doc["ssp"]
    if not isinstance(ref, str):
        raise ConfigError(f"ssp: must be a file name (string), got {ref!r}")
    rest = {k: v for k, v in doc.items() if k != "ssp"}
    return config_from_ssp(Path(base_dir) / ref, rest)


# --- reading the SSD ---------------------------------------------------------------------


def _load(src: _Source, xml: bytes, validate: bool) -> dict[str, Any]:
    try:
        root = etree.fromstring(xml)
    except etree.XMLSyntaxError as exc:
        raise src.err(f"not well-formed XML ({exc})") from None
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise src.err(
            f"root element is <{etree.QName(root).localname}>, expected "
            "<ssd:SystemStructureDescription> (namespace " + NS["ssd"] + ")"
        )
    if validate:
        _validate(src, root)
    src.units = _units(root)
    system = root.find("ssd:System", NS)
    if system is None:
        raise src.err("no <ssd:System> element")
    rig = _Rig(src, system)
    tables = rig.tables()
    if rig.closed:
        tables.update(rig.closed_tables())
        tables["simulation"] = _run_settings(src, root)
    return tables


def _run_settings(src: _Source, root: Any) -> dict[str, Any]:
    """The ``[simulation]`` table a closed rig carries (its run annotation)."""
    for a in root.findall("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation", NS):
        if a.get("type") != RUN_ANNOTATION or len(a) == 0:
            continue
        out: dict[str, Any] = {}
        for key, kind in RUN_KEYS.items():
            value = a[0].get(key)
            if value is None:
                continue
            try:
                out[key] = kind(value)
            except ValueError:
                raise src.err(
                    f"run annotation: {key}={value!r} is not valid", a.sourceline
                ) from None
        return out
    return {}


def _validate(src: _Source, root: Any) -> None:
    from fmpy.ssp.ssd import validate_tree

    schema = (
        "SystemStructureDescription.xsd"
        if root.get("version") == "1.0"
        else "SystemStructureDescription11.xsd"
    )
    try:
        validate_tree(root, schema)
    except Exception as exc:  # fmpy raises a bare Exception listing the schema errors
        lines = str(exc).splitlines()[1:4]
        raise src.err("does not conform to the SSP schema: " + "; ".join(lines)) from None


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _units(root: Any) -> dict[str, str]:
    """Unit name -> "m" (length), "m/s" (speed) or "" (other), from ``<ssd:Units>``."""
    out = {}
    for unit in root.findall("ssd:Units/ssc:Unit", NS):
        base = unit.find("ssc:BaseUnit", NS)
        b = dict(base.attrib) if base is not None else {}
        dims = {k: int(b.get(k, 0)) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")}
        factor = float(b.get("factor", 1.0))
        kind = ""
        if factor == 1.0 and dims == {**dict.fromkeys(dims, 0), "m": 1}:
            kind = "m"
        elif factor == 1.0 and dims == {**dict.fromkeys(dims, 0), "m": 1, "s": -1}:
            kind = "m/s"
        out[unit.get("name")] = kind
    return out


def _member(ref: str, label: str) -> str:
    """A zip member name from an SSD reference, refusing paths that leave the archive."""
    p = PurePosixPath(ref.removeprefix("./"))
    if p.is_absolute() or ".." in p.parts:
        raise ConfigError(f"{label}: {ref!r}: an SSP reference must stay inside the archive")
    return str(p)


class _Rig:
    """The top-level system: its components, connectors and connections, read once."""

    def __init__(self, src: _Source, system: Any) -> None:
        self.src = src
        self.system = system
        self.components: dict[str, Any] = {}
        self.connectors: dict[tuple[str | None, str], _Connector] = {}
        #: controller / disturbance components of a closed rig: role -> element
        self.closed: dict[str, Any] = {}
        self._stand_ins: dict[str, _Connector] = {}
        self._read_components()
        self._read_connectors(None, system)
        self.links = [self._open_link(link) for link in self._read_connections()]

    # reading

    def _read_components(self) -> None:
        elements = self.system.find("ssd:Elements", NS)
        for el in [] if elements is None else elements:
            if not isinstance(el.tag, str):
                continue
            tag = etree.QName(el).localname
            if tag != "Component":
                raise self.src.err(
                    f"<ssd:{tag} name={el.get('name')!r}>: only FMU components "
                    "are supported (no nested systems or dictionaries)",
                    el.sourceline,
                )
            name = el.get("name")
            kind = el.get("type", FMU_TYPE)
            if kind != FMU_TYPE:
                raise self.src.err(
                    f"component {name!r}: type {kind!r} is not an FMU ({FMU_TYPE})", el.sourceline
                )
            if el.get("source") is None:
                raise self.src.err(f"component {name!r}: no source attribute", el.sourceline)
            self.components[name] = el
            self._read_connectors(name, el)
        self._take_closed()
        if len(self.components) not in (1, 2):
            raise self.src.err(
                f"system {self.system.get('name')!r}: {len(self.components)} "
                "components; expected 2 (structure and actuator) or 1 (a rig "
                "FMU)",
                self.system.sourceline,
            )

    def _take_closed(self) -> None:
        """Set the controller and disturbance components of a closed rig aside."""
        for name in list(self.components):
            mine = {(c.name, c.kind) for c in self.connectors.values() if c.element == name}
            for role, signature in CLOSED_SIGNATURES.items():
                if mine == signature and role not in self.closed:
                    self.closed[role] = self.components.pop(name)
                    break

    def _open_link(self, link: tuple[_Connector, _Connector]) -> tuple[_Connector, _Connector]:
        """A link to a closed-rig component as the link to the system signal it stands for."""
        names = {el.get("name"): role for role, el in self.closed.items()}
        return tuple(
            self._system_stand_in(end, names[end.element]) if end.element in names else end
            for end in link
        )  # type: ignore[return-value]

    def _system_stand_in(self, end: _Connector, role: str) -> _Connector:
        kind, name = CLOSED_ROLES[role][end.name]
        if name in self._stand_ins:
            return self._stand_ins[name]
        if (None, name) in self.connectors:
            raise self.src.err(
                f"system connector {name!r} and the {role} component both give the {name}",
                self.connectors[(None, name)].line,
            )
        stand_in = _Connector(None, name, kind, end.unit, end.line)
        self.connectors[(None, name)] = self._stand_ins[name] = stand_in
        return stand_in

    def closed_tables(self) -> dict[str, Any]:
        """``[controller]`` (the controller FMU) and ``[disturbance]`` (its record)."""
        out: dict[str, Any] = {}
        if "controller" in self.closed:
            out["controller"] = {"kind": "fmu", "fmu": str(self._fmu(self.closed["controller"]))}
        if "disturbance" in self.closed:
            fmu = self._fmu(self.closed["disturbance"])
            out["disturbance"] = {"kind": "csv", "path": str(_disturbance_record(self.src, fmu))}
        return out

    def _read_connectors(self, element: str | None, el: Any) -> None:
        for c in el.findall("ssd:Connectors/ssd:Connector", NS):
            real = c.find("ssc:Real", NS)
            unit = real.get("unit") if real is not None else None
            self.connectors[(element, c.get("name"))] = _Connector(
                element, c.get("name"), c.get("kind"), unit, c.sourceline
            )

    def _read_connections(self) -> list[tuple[_Connector, _Connector]]:
        links = []
        for c in self.system.findall("ssd:Connections/ssd:Connection", NS):
            ends = [self._end(c, "start"), self._end(c, "end")]
            what = f"connection {self._label(ends[0])} -> {self._label(ends[1])}"
            for t in (
                *c.findall("ssc:LinearTransformation", NS),
                *c.findall("ssd:LinearTransformation", NS),
            ):
                if float(t.get("factor", 1)) != 1 or float(t.get("offset", 0)) != 0:
                    raise self.src.err(
                        f"{what}: linear transformations are not supported", c.sourceline
                    )
            for kind in (
                "BooleanMappingTransformation",
                "IntegerMappingTransformation",
                "EnumerationMappingTransformation",
            ):
                if c.find(f"ssc:{kind}", NS) is not None:
                    raise self.src.err(f"{what}: {kind} is not supported", c.sourceline)
            links.append(self._orient(ends, what, c.sourceline))
        return links

    def _end(self, c: Any, side: str) -> _Connector:
        element, name = c.get(f"{side}Element"), c.get(f"{side}Connector")
        conn = self.connectors.get((element, name))
        if conn is None:
            where = f"component {element!r}" if element else "the system"
            raise self.src.err(
                f"connection: connector {name!r} is not declared on {where}", c.sourceline
            )
        return conn

    def _orient(self, ends: list[_Connector], what: str, line: int) -> tuple:
        """(source, sink) by connector kinds, whichever way the connection is written."""

        def is_source(x: _Connector) -> bool:
            return x.kind == ("input" if x.element is None else "output")

        def is_sink(x: _Connector) -> bool:
            return x.kind == ("output" if x.element is None else "input")

        a, b = ends
        if is_source(a) and is_sink(b):
            return a, b
        if is_source(b) and is_sink(a):
            return b, a
        raise self.src.err(
            f"{what}: connects {a.kind} to {b.kind}; a connection must run "
            "from an output (or a system input) to an input (or a system "
            "output)",
            line,
        )

    @staticmethod
    def _label(c: _Connector) -> str:
        return f"{c.element}.{c.name}" if c.element else c.name

    # the system's own signals

    def system_connector(self, signal: str, required: bool) -> _Connector | None:
        kind, names = SYSTEM_SIGNALS[signal]
        found = [self.connectors[(None, n)] for n in names if (None, n) in self.connectors]
        if len(found) > 1:
            raise self.src.err(
                f"system connectors {' and '.join(names)} both present; give "
                f"one {signal} connector",
                found[1].line,
            )
        if not found:
            if required:
                raise self.src.err(
                    f"system {self.system.get('name')!r}: no {kind} connector "
                    f"for the {signal} ({' or '.join(names)})",
                    self.system.sourceline,
                )
            return None
        if found[0].kind != kind:
            raise self.src.err(
                f"system connector {found[0].name!r} must be kind={kind!r}, got {found[0].kind!r}",
                found[0].line,
            )
        return found[0]

    def peer(self, conn: _Connector, required: bool = True) -> list[_Connector]:
        """The component connectors linked to a system connector."""
        out = [b if a is conn else a for a, b in self.links if conn in (a, b)]
        if required and not out:
            raise self.src.err(f"system connector {conn.name!r} is not connected", conn.line)
        return out

    # roles

    def tables(self) -> dict[str, Any]:
        if len(self.components) == 1:
            return {"rig": self._rig_table()}
        return self._coupled_tables()

    def _one_peer(self, signal: str, required: bool = True) -> _Connector | None:
        conn = self.system_connector(signal, required)
        if conn is None:
            return None
        peers = self.peer(conn)
        if len(peers) != 1:
            targets = ", ".join(self._label(p) for p in peers)
            raise self.src.err(
                f"system connector {conn.name!r} ({signal}) must connect to "
                f"exactly one component connector, got {targets}",
                conn.line,
            )
        return peers[0]

    def _rig_table(self) -> dict[str, Any]:
        (name,) = self.components
        ports = {}
        for signal, role in (
            ("command", "command_input"),
            ("disturbance", "disturbance_input"),
            ("acceleration", "acceleration"),
            ("displacement", "displacement"),
            ("velocity", "velocity"),
        ):
            ports[role] = self._one_peer(signal).name
        return self._table(name, ports)

    def _coupled_tables(self) -> dict[str, Any]:
        dist = self._one_peer("disturbance")
        structure = dist.element
        (actuator,) = [n for n in self.components if n != structure]
        s_ports = {"disturbance_input": dist.name}
        acc = self._one_peer("acceleration")
        command = self._one_peer("command")
        self._expect(acc, structure, "acceleration")
        self._expect(command, actuator, "command")
        s_ports["acceleration"] = acc.name
        a_ports = {"command_input": command.name}
        forward = [(a, b) for a, b in self.links if a.element == actuator and b.element]
        back = [(a, b) for a, b in self.links if a.element == structure and b.element]
        if len(forward) != 1:
            raise self.src.err(
                f"expected one connection {actuator}.<force> -> "
                f"{structure}.<force input>, found {len(forward)}"
            )
        a_ports["force_output"], s_ports["force_input"] = forward[0][0].name, forward[0][1].name
        for role, (src, dst) in self._motion_roles(back, structure, actuator).items():
            s_ports[role] = src.name
            a_ports[f"host_{role}"] = dst.name
        return {
            "structure": self._table(structure, s_ports),
            "actuator": self._table(actuator, a_ports),
        }

    def _expect(self, conn: _Connector, component: str, signal: str) -> None:
        if conn.element != component:
            raise self.src.err(
                f"the {signal} connects to component {conn.element!r}, expected {component!r}",
                conn.line,
            )

    def _motion_roles(self, back: list, structure: str, actuator: str) -> dict[str, tuple]:
        """displacement/velocity -> (structure connector, actuator connector)."""
        if len(back) != 2:
            raise self.src.err(
                f"expected two connections {structure}.<displacement, velocity>"
                f" -> {actuator}.<host inputs>, found {len(back)}"
            )
        found = [self._motion_role(link) for link in back]
        if found.count(None) == 1:  # the other one is known: this one is the remaining role
            (other,) = [r for r in found if r is not None]
            found = [
                r or ("velocity" if other == "displacement" else "displacement") for r in found
            ]
        roles: dict[str, tuple] = {}
        for link, role in zip(back, found, strict=True):
            if role is None:
                raise self.src.err(
                    f"connection {self._label(link[0])} -> {self._label(link[1])}: cannot tell "
                    "displacement from velocity; give the connectors a unit (<ssc:Real "
                    'unit="m"/> or "m/s") or connect the structure output to the system '
                    "output displacement/x or velocity/v",
                    link[0].line,
                )
            if role in roles:
                raise self.src.err(
                    f"two connections carry the {role} "
                    f"({self._label(roles[role][0])}, {self._label(link[0])})",
                    link[0].line,
                )
            roles[role] = link
        return roles

    def _motion_role(self, link: tuple) -> str | None:
        for end in link:
            kind = self.src.units.get(end.unit, end.unit) if end.unit else None
            if kind in ("m", "m/s"):
                return "displacement" if kind == "m" else "velocity"
        for signal in ("displacement", "velocity"):
            conn = self.system_connector(signal, required=False)
            if conn is not None and link[0] in self.peer(conn, required=False):
                return signal
        return None

    # FMU file and parameters

    def _table(self, name: str, ports: dict[str, str]) -> dict[str, Any]:
        el = self.components[name]
        params = self._bindings(el)
        params.update(self._system_parameters(name))
        return {"fmu": str(self._fmu(el)), "ports": ports, "parameters": params}

    def _fmu(self, el: Any) -> Path:
        ref = el.get("source")
        if self.src.zip is None:
            path = (self.src.path.parent / ref).resolve()
            if not path.is_file():
                raise self.src.err(
                    f"component {el.get('name')!r}: source {ref!r}: no such file {path}",
                    el.sourceline,
                )
            return path
        return _extract(self.src, ref, el)

    def _system_parameters(self, component: str) -> dict[str, float]:
        out = {}
        for full, value in self._bindings(self.system).items():
            head, _, tail = full.partition(".")
            if head not in self.components or not tail:
                raise self.src.err(
                    f"system parameter {full!r}: name it <component>.<parameter>"
                    f" (components: {', '.join(self.components)})"
                )
            if head == component:
                out[tail] = value
        return out

    def _bindings(self, el: Any) -> dict[str, float]:
        out: dict[str, float] = {}
        for b in el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            if b.find("ssd:ParameterMapping", NS) is not None:
                raise self.src.err("parameter mappings are not supported", b.sourceline)
            prefix = b.get("prefix", "")
            sets = b.findall("ssd:ParameterValues/ssv:ParameterSet", NS)
            if b.get("source") is not None:
                sets.append(self._ssv(b))
            for s in sets:
                for name, value in self._parameters(s).items():
                    out[prefix + name] = value
        return out

    def _ssv(self, b: Any) -> Any:
        data = self.src.read(b.get("source"), "parameter binding source", b.sourceline)
        try:
            return etree.fromstring(data)
        except etree.XMLSyntaxError as exc:
            raise self.src.err(f"{b.get('source')}: not well-formed XML ({exc})") from None

    def _parameters(self, pset: Any) -> dict[str, float]:
        out = {}
        for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
            real = p.find("ssv:Real", NS)
            if real is None:
                raise self.src.err(
                    f"parameter {p.get('name')!r}: only Real values are supported", p.sourceline
                )
            try:
                out[p.get("name")] = float(real.get("value"))
            except (TypeError, ValueError):
                raise self.src.err(
                    f"parameter {p.get('name')!r}: value {real.get('value')!r} is not a number",
                    p.sourceline,
                ) from None
        return out


# --- FMUs inside an .ssp -----------------------------------------------------------------


def ssp_cache_dir() -> Path:
    """Where FMUs of .ssp archives are extracted (``VCO_COSIM_SSP_CACHE`` overrides it).

    Per user (``~/.cache/vco-cosim/ssp``, or a private folder under the temporary
    directory): a folder shared by all users would let one user's files stand in for
    another's FMUs, or block their extraction.
    """
    env = os.environ.get("VCO_COSIM_SSP_CACHE")
    return Path(env) if env else user_cache_dir("ssp")


def _extract(src: _Source, ref: str, el: Any) -> Path:
    """The FMU member ``ref`` of the archive, extracted once per content hash.

    A cached file is used only if its content still has that hash (a truncated or
    replaced file is written again); each write goes to a temporary name first, so
    processes extracting the same FMU at once never see half a file.
    """
    assert src.zip is not None
    name = _member(ref, src.label)
    if name not in src.zip.namelist():
        raise src.err(
            f"component {el.get('name')!r}: source {ref!r} is not in {src.path.name}", el.sourceline
        )
    data = src.zip.read(name)
    digest = hashlib.sha256(data).hexdigest()
    target = ssp_cache_dir() / digest[:20] / PurePosixPath(name).name
    if _has_content(target, digest):
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".part")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def _has_content(path: Path, digest: str) -> bool:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest() == digest
    except OSError:
        return False


def _disturbance_record(src: _Source, fmu: Path) -> Path:
    """The disturbance source FMU's record (resources/disturbance.csv), extracted beside it."""
    try:
        with zipfile.ZipFile(fmu) as zf:
            data = zf.read(DISTURBANCE_MEMBER)
    except (OSError, KeyError, zipfile.BadZipFile) as exc:
        raise src.err(f"disturbance component: cannot read {DISTURBANCE_MEMBER} ({exc})") from None
    target = fmu.with_name(f"{fmu.stem}.{hashlib.sha256(data).hexdigest()[:16]}.csv")
    if not _has_content(target, hashlib.sha256(data).hexdigest()):
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".part")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, target)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return target
