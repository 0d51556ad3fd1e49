"""Build manifest (``modelica/build.toml``) in, FMU manifest (``fmus/manifest.json``) out.

``source_sha256`` of an FMU hashes every Modelica file of the library, the FMU's entry of
the build manifest and the builder's C template (version tag and wrapper source), so that
``build-fmus --check`` notices any edit that could change the FMU.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vco_cosim.atomic import write_bytes
from vco_cosim.errors import BuildError

MANIFEST_NAME = "manifest.json"
ROLES = ("structure", "actuator", "rig")
FMI_TYPES = ["CoSimulation", "ModelExchange"]
_ENTRY_KEYS = {
    "name",
    "class",
    "role",
    "description",
    "max_step",
    "ports",
    "stop_time",
    "step_size",
    "stepping",
}
#: CS doStep integrators a build.toml entry may ask for (absent: exact where provable)
STEPPINGS = ("exact", "rk4")


@dataclass
class FmuEntry:
    """One ``[[fmu]]`` table of the build manifest."""

    name: str
    class_name: str
    role: str
    description: str = ""
    max_step: float = 1e-5
    ports: dict[str, str] = field(default_factory=dict)
    stop_time: float = 1.0
    step_size: float = 5e-5
    stepping: str | None = None  # None: exact where the model is provably LTI, else rk4
    raw: dict[str, Any] = field(default_factory=dict)


@dataclass
class BuildManifest:
    """The parsed ``build.toml``: FMU entries, presets and the Modelica files they use."""

    path: Path
    library: Path
    fmus: list[FmuEntry]
    presets: dict[str, Any]

    def modelica_files(self) -> list[Path]:
        """All ``*.mo`` files of the library, in a stable order."""
        return sorted(self.library.rglob("*.mo"))


def read_build_manifest(path: Path) -> BuildManifest:
    """Parse and check ``build.toml``; errors name the file and the key."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BuildError(f"{path}: build manifest not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise BuildError(f"{path}: not valid TOML ({exc})") from None
    unknown = set(data) - {"fmu", "presets", "library"}
    if unknown:
        raise BuildError(f"{path}: unknown top-level key(s): {', '.join(sorted(unknown))}")
    library = (path.parent / data.get("library", ".")).resolve()
    if not library.is_dir():
        raise BuildError(f"{path}: library folder {library} does not exist")
    entries: list[FmuEntry] = []
    seen: set[str] = set()
    for i, raw in enumerate(data.get("fmu", [])):
        where = f"{path}: fmu[{i}]"
        if not isinstance(raw, dict):
            raise BuildError(f"{where}: must be a table")
        bad = set(raw) - _ENTRY_KEYS
        if bad:
            raise BuildError(f"{where}: unknown key(s): {', '.join(sorted(bad))}")
        for key in ("name", "class", "role"):
            if not isinstance(raw.get(key), str) or not raw[key]:
                raise BuildError(f"{where}: '{key}' (a non-empty string) is required")
        name = raw["name"]
        where = f"{path}: fmu '{name}'"
        if name in seen:
            raise BuildError(f"{where}: duplicate name")
        seen.add(name)
        if raw["role"] not in ROLES:
            raise BuildError(f"{where}: role must be one of {', '.join(ROLES)}")
        floats = {}
        for key, default in (("max_step", 1e-5), ("stop_time", 1.0), ("step_size", 5e-5)):
            value = raw.get(key, default)
            if not isinstance(value, int | float) or isinstance(value, bool) or value <= 0:
                raise BuildError(f"{where}: '{key}' must be a positive number")
            floats[key] = float(value)
        stepping = raw.get("stepping")
        if stepping is not None and stepping not in STEPPINGS:
            raise BuildError(f"{where}: 'stepping' must be one of {', '.join(STEPPINGS)}")
        ports = raw.get("ports", {})
        if not isinstance(ports, dict) or not all(isinstance(v, str) for v in ports.values()):
            raise BuildError(f"{where}: 'ports' must map port roles to variable names")
        entries.append(
            FmuEntry(
                name=name,
                class_name=raw["class"],
                role=raw["role"],
                description=str(raw.get("description", "")),
                ports=dict(ports),
                stepping=stepping,
                raw=raw,
                **floats,
            )
        )
    if not entries:
        raise BuildError(f"{path}: no [[fmu]] entries")
    presets = data.get("presets", {})
    if not isinstance(presets, dict):
        raise BuildError(f"{path}: 'presets' must be a table")
    names = {e.name for e in entries}
    for pname, preset in presets.items():
        if not isinstance(preset, dict) or preset.get("fmu") not in names:
            raise BuildError(f"{path}: preset '{pname}': 'fmu' must name one of the FMUs")
    return BuildManifest(path=path, library=library, fmus=entries, presets=presets)


def source_hash(manifest: BuildManifest, entry: FmuEntry, template: str) -> str:
    """sha256 of the Modelica sources, the entry of the build manifest and the template."""
    h = hashlib.sha256()
    h.update(b"vco-cosim source hash 1\0")
    for f in manifest.modelica_files():
        h.update(f.relative_to(manifest.library).as_posix().encode())
        h.update(b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    h.update(json.dumps(entry.raw, sort_keys=True, default=str).encode())
    h.update(b"\0")
    h.update(template.encode())
    return h.hexdigest()


def file_hash(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_fmu_manifest(folder: Path) -> dict[str, Any] | None:
    """The FMU manifest of ``folder`` or None when there is none (or it is unreadable)."""
    path = Path(folder) / MANIFEST_NAME
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None
    return data if isinstance(data, dict) else None


def write_fmu_manifest(folder: Path, fmus: list[dict[str, Any]], presets: dict[str, Any]) -> Path:
    """Write ``manifest.json`` (FMU entries in build-manifest order, and the presets)."""
    data = {"fmus": fmus, "presets": presets}
    path = Path(folder) / MANIFEST_NAME
    write_bytes(path, (json.dumps(data, indent=2, sort_keys=False) + "\n").encode())
    return path


def preset_problems(manifest: BuildManifest, entries: list[dict[str, Any]]) -> list[str]:
    """Presets whose parameter overrides name no parameter of their FMU."""
    params = {e["name"]: e.get("parameters", {}) for e in entries}
    problems = []
    for name, preset in manifest.presets.items():
        known = params.get(preset.get("fmu"))
        if known is None:
            continue  # that FMU is not built (yet)
        overrides = preset.get("parameters", {})
        if not isinstance(overrides, dict):
            problems.append(f"{manifest.path}: preset '{name}': 'parameters' must be a table")
            continue
        for key in overrides:
            if key not in known:
                problems.append(
                    f"{manifest.path}: preset '{name}': '{key}' is not a parameter of FMU "
                    f"'{preset['fmu']}' (parameters: {', '.join(known) or '-'})"
                )
    return problems


def check(manifest: BuildManifest, folder: Path, template: str) -> list[str]:
    """Problems that make the FMUs of ``folder`` out of date (empty: all up to date)."""
    folder = Path(folder)
    recorded = read_fmu_manifest(folder)
    if recorded is None:
        return [f"{folder / MANIFEST_NAME}: missing or unreadable (all FMUs need a build)"]
    by_name = {e.get("name"): e for e in recorded.get("fmus", []) if isinstance(e, dict)}
    problems = []
    for entry in manifest.fmus:
        fmu = folder / f"{entry.name}.fmu"
        rec = by_name.get(entry.name)
        if not fmu.is_file():
            problems.append(f"{entry.name}: missing ({fmu} does not exist)")
        elif rec is None:
            problems.append(f"{entry.name}: missing from {folder / MANIFEST_NAME}")
        elif rec.get("source_sha256") != source_hash(manifest, entry, template):
            problems.append(
                f"{entry.name}: stale (Modelica sources, build.toml entry or builder changed "
                f"since the build)"
            )
        elif rec.get("fmu_sha256") not in (None, file_hash(fmu)):
            problems.append(f"{entry.name}: {fmu} differs from the file the manifest recorded")
    if recorded.get("presets", {}) != manifest.presets:
        problems.append(f"presets: {folder / MANIFEST_NAME} differs from {manifest.path}")
    problems += preset_problems(manifest, list(by_name.values()))
    return problems
