"""requirements/lock.txt: exact pins that cover pyproject.toml, used by the quick start and CI."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

REPO = Path(__file__).resolve().parents[2]
LOCK = REPO / "requirements" / "lock.txt"
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([0-9][^\s;#]*)$")


def lock_pins() -> dict[str, Version]:
    pins: dict[str, Version] = {}
    for number, line in enumerate(LOCK.read_text().splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        match = PIN.match(line)
        assert match, f"lock.txt line {number}: {line!r} is not an exact pin name==version"
        name = canonicalize_name(match[1])
        assert name not in pins, f"lock.txt line {number}: {name} pinned twice"
        pins[name] = Version(match[2])
    return pins


def project_requirements() -> list[Requirement]:
    doc = tomllib.loads((REPO / "pyproject.toml").read_text())
    specs = list(doc["project"]["dependencies"])
    for extra in doc["project"].get("optional-dependencies", {}).values():
        specs += extra
    specs += doc["build-system"]["requires"]
    return [Requirement(s) for s in specs]


def test_every_requirement_is_pinned_inside_its_range() -> None:
    pins = lock_pins()
    for req in project_requirements():
        name = canonicalize_name(req.name)
        assert name in pins, f"{req.name} is not in requirements/lock.txt: refresh the lock"
        assert req.specifier.contains(pins[name], prereleases=True), (
            f"lock pins {req.name}=={pins[name]}, outside pyproject's {req.specifier}"
        )


def test_lock_pins_the_installer_and_names_its_target() -> None:
    pins = lock_pins()
    assert {"pip", "setuptools"} <= set(pins)
    header = LOCK.read_text().split("\n", 3)[:3]
    assert any("CPython 3.11 on linux x86_64" in line for line in header)


def test_quick_start_and_ci_install_with_the_lock() -> None:
    readme = (REPO / "README.md").read_text()
    commands = [line for line in readme.splitlines() if line.startswith("python3 -m venv .venv")]
    assert len(commands) == 2
    assert all("pip install -c requirements/lock.txt -e " in c for c in commands)
    ci = (REPO / ".ci" / "run").read_text()
    assert 'pip install --quiet -c "$lock" -e' in ci and "requirements/lock.txt" in ci
