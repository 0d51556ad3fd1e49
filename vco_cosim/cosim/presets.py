"""Library presets: named FMUs with parameter overrides, from ``fmus/manifest.json``.

The manifest's ``presets`` table maps a preset name to ``{"fmu": <fmu name>,
"parameters": {...}, "description": ...}``; the FMU name refers to an entry of the
manifest's ``fmus`` list (file, role, ports, default parameters).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vco_cosim.errors import ConfigError, FmuError
from vco_cosim.fmu.catalogue import MANIFEST_NAME, load_manifest
from vco_cosim.paths import fmus_dir


@dataclass(frozen=True)
class Preset:
    """A preset resolved against the manifest: the FMU file, its role and ports."""

    name: str
    fmu_name: str
    path: Path
    role: str
    ports: dict[str, str]
    parameters: dict[str, float]
    defaults: dict[str, float] = field(default_factory=dict)
    description: str = ""
    fmi_types: tuple[str, ...] = ()


def _manifest(folder: Path | None) -> tuple[Path, dict[str, Any]]:
    folder = fmus_dir() if folder is None else Path(folder)
    return folder, load_manifest(folder)


def _preset_table(manifest: dict[str, Any]) -> dict[str, dict[str, Any]]:
    presets = manifest.get("presets", {})
    if isinstance(presets, list):
        return {p["name"]: p for p in presets}
    return dict(presets)


def _fmu_entry(manifest: dict[str, Any], name: str) -> dict[str, Any] | None:
    for item in manifest.get("fmus", []):
        if item.get("name") == name:
            return item
    return None


def _resolve(folder: Path, manifest: dict[str, Any], name: str, spec: dict) -> Preset:
    fmu_name = spec.get("fmu", name)
    entry = _fmu_entry(manifest, fmu_name)
    if entry is None:
        raise FmuError(f"{folder / MANIFEST_NAME}: preset '{name}' names unknown FMU '{fmu_name}'")
    return Preset(
        name=name,
        fmu_name=fmu_name,
        path=(folder / entry.get("file", f"{fmu_name}.fmu")).resolve(),
        role=entry.get("role", "structure"),
        ports=dict(entry.get("ports", {})),
        parameters={k: float(v) for k, v in spec.get("parameters", {}).items()},
        defaults={k: float(v) for k, v in entry.get("parameters", {}).items()},
        description=spec.get("description", entry.get("description", "")),
        fmi_types=tuple(entry.get("fmi_types", ())),
    )


def presets(folder: Path | None = None) -> dict[str, Preset]:
    """Every preset of the manifest, by name (each FMU is also a preset of its own name)."""
    folder, manifest = _manifest(folder)
    out: dict[str, Preset] = {}
    for item in manifest.get("fmus", []):
        out[item["name"]] = _resolve(folder, manifest, item["name"], {"fmu": item["name"]})
    for name, spec in _preset_table(manifest).items():
        out[name] = _resolve(folder, manifest, name, spec)
    return out


def list_presets(folder: Path | None = None) -> list[dict[str, Any]]:
    """The presets as plain rows (name, role, fmu, description, parameters), for the CLI."""
    rows = []
    for p in presets(folder).values():
        rows.append(
            {
                "name": p.name,
                "role": p.role,
                "fmu": p.fmu_name,
                "description": p.description,
                "parameters": p.parameters,
            }
        )
    return rows


def find_preset(name: str, where: str, folder: Path | None = None) -> Preset:
    """The preset ``name``; the error names the config key ``where`` and the known names."""
    table = presets(folder)
    if name not in table:
        known = ", ".join(sorted(table)) or "(none)"
        raise ConfigError(f"{where}: unknown preset '{name}' (known: {known})")
    return table[name]
