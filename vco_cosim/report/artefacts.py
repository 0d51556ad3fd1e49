"""The exported artefacts of a folder (`vco-cosim export` outputs) with their SHA-256.

Listed: ``*.fmu`` and ``*.ssp`` files at the top of the folder, and the files of every
``export --c`` folder (the folder itself or one level below it, by its marker).
"""

from __future__ import annotations

import hashlib
import zipfile
from pathlib import Path

import pandas as pd

from vco_cosim.outputs import MARKER_NAME, folder_owner

ARCHIVES = {".fmu": "FMU", ".ssp": "SSP archive"}


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _archive_kind(path: Path) -> str:
    kind = ARCHIVES[path.suffix.lower()]
    if kind != "FMU":
        return kind
    try:
        with zipfile.ZipFile(path) as zf:
            head = zf.read("modelDescription.xml")[:400].decode(errors="replace")
    except (OSError, KeyError, zipfile.BadZipFile):
        return "FMU (unreadable)"
    version = "3.0" if 'fmiVersion="3.0"' in head else "2.0" if 'fmiVersion="2.0"' in head else "?"
    return f"FMU (FMI {version})"


def exported_files(folder: Path) -> list[tuple[Path, str]]:
    """(file, kind) of the artefacts in ``folder``, sorted by path."""
    found = [
        (p, _archive_kind(p))
        for p in sorted(folder.iterdir())
        if p.is_file() and p.suffix.lower() in ARCHIVES
    ]
    c_folders = [d for d in [folder, *sorted(folder.iterdir())] if d.is_dir()]
    for d in c_folders:
        if folder_owner(d) == "export":
            found += [
                (p, "C source")
                for p in sorted(d.iterdir())
                if p.is_file() and p.name != MARKER_NAME
            ]
    return found


def artefact_frame(folder: Path) -> pd.DataFrame:
    """file (relative to ``folder``), kind, bytes and sha256 of each exported artefact."""
    rows = [
        (p.relative_to(folder).as_posix(), kind, p.stat().st_size, sha256(p))
        for p, kind in exported_files(folder)
    ]
    return pd.DataFrame(rows, columns=["file", "kind", "bytes", "sha256"])
