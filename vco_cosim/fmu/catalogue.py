"""The library FMUs under `fmus/`, as recorded by `vco-cosim build-fmus` in manifest.json."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vco_cosim.errors import FmuError
from vco_cosim.paths import fmus_dir

MANIFEST_NAME = "manifest.json"


@dataclass(frozen=True)
class CatalogueEntry:
    """One library FMU: its role, the variables bound to each port role, its parameters."""

    name: str
    path: Path
    role: str
    fmi_types: list[str]
    ports: dict[str, str]
    parameters: dict[str, float]
    description: str = ""
    model_class: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def as_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "path": str(self.path),
            "role": self.role,
            "class": self.model_class,
            "description": self.description,
            "fmi_types": self.fmi_types,
            "ports": self.ports,
            "parameters": self.parameters,
        }


def load_manifest(folder: Path | None = None) -> dict[str, Any]:
    """The raw FMU manifest (`fmus/manifest.json`)."""
    folder = fmus_dir() if folder is None else Path(folder)
    path = folder / MANIFEST_NAME
    if not path.is_file():
        raise FmuError(f"{path}: no FMU manifest; run `vco-cosim build-fmus` first")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise FmuError(f"{path}: not valid JSON ({exc})") from None


def catalogue(folder: Path | None = None) -> list[CatalogueEntry]:
    """Every FMU of the manifest, in manifest order."""
    folder = fmus_dir() if folder is None else Path(folder)
    entries = []
    for item in load_manifest(folder)["fmus"]:
        entries.append(
            CatalogueEntry(
                name=item["name"],
                path=(folder / item["file"]).resolve(),
                role=item["role"],
                fmi_types=list(item["fmi_types"]),
                ports=dict(item["ports"]),
                parameters={k: float(v) for k, v in item["parameters"].items()},
                description=item.get("description", ""),
                model_class=item.get("class", ""),
            )
        )
    return entries


def find(name: str, folder: Path | None = None) -> CatalogueEntry:
    """The library FMU called `name` (error lists the known names)."""
    entries = catalogue(folder)
    for entry in entries:
        if entry.name == name:
            return entry
    known = ", ".join(e.name for e in entries)
    raise FmuError(f"no library FMU named {name!r} (known: {known})")


def presets(folder: Path | None = None) -> dict[str, dict[str, Any]]:
    """Config presets: name -> {fmu, description, parameters}."""
    return dict(load_manifest(folder).get("presets", {}))
