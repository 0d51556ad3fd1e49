"""Build FMUs from the Modelica library: pymoca -> explicit ODE -> CasADi C -> gcc -> zip.

Every FMU is assembled in a temporary folder, validated with fmpy, and moved into the output
folder with ``os.replace``: a failed build leaves nothing half-written there. The FMU
manifest is rewritten (atomically) after the builds, with the entries of the FMUs that
built and the earlier entries of the others.
"""

from __future__ import annotations

import functools
import hashlib
import io
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vco_cosim.atomic import write_bytes
from vco_cosim.errors import BuildError
from vco_cosim.fmu import codegen, codegen3
from vco_cosim.fmu import manifest as mf
from vco_cosim.fmu.modelica_ode import ExplicitOde, load_ode

PLATFORM = "linux64"
INPUT_PORTS = {
    "force_input",
    "disturbance_input",
    "command_input",
    "host_displacement",
    "host_velocity",
}
#: -O3 (vectorising, inlining the generated model into the RK4 loop) keeps IEEE double
#: arithmetic as written: no -ffast-math, no -march, and no FMA contraction even where the
#: compiler's default target has FMA (-ffp-contract=off, as ckernel.BASE_FLAGS)
CFLAGS = ["-std=c99", "-O3", "-ffp-contract=off", "-fPIC", "-shared", "-fvisibility=hidden"]
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


@dataclass
class BuildResult:
    """One built FMU."""

    name: str
    path: Path
    seconds: float
    entry: dict[str, Any]


@functools.cache
def tool_versions() -> dict[str, str]:
    """Versions of pymoca, CasADi and gcc (recorded in the manifest)."""
    import casadi
    import pymoca

    try:
        out = subprocess.run(["gcc", "-dumpfullversion"], capture_output=True, text=True)
        gcc = out.stdout.strip() or "unknown"
    except OSError:
        gcc = "not found"
    return {"pymoca": pymoca.__version__, "casadi": casadi.__version__, "gcc": gcc}


def template_tag(stepping: str | None = None, fmi: int = 2) -> str:
    """The builder's C template identity: version tag, hash of the wrapper sources and the
    stepping asked for (None: build.toml's own choice)."""
    gen = codegen3 if fmi == 3 else codegen
    sources = ":".join(mf.file_hash(codegen.C_DIR / f) for f in gen.OWN_C_FILES)
    return f"{gen.TEMPLATE_VERSION}:{sources}:stepping={stepping or 'toml'}"


def resolve_stepping(entry: mf.FmuEntry, ode: ExplicitOde, override: str | None) -> str:
    """The CS stepping of one FMU: the entry's (build.toml), else exact where the model is
    provably linear time-invariant, else rk4. ``override`` (``build-fmus --stepping``) wins:
    "rk4" everywhere, "exact" wherever possible. An explicit "exact" in build.toml on a
    model that is not LTI is an error naming the model."""
    lti = codegen.is_linear_time_invariant(ode)
    if entry.stepping == "exact" and not lti:
        raise BuildError(
            f'model {entry.name}: stepping = "exact" needs a linear time-invariant model, '
            f"and {entry.class_name} is not (der(x) depends on time or nonlinearly on x, u)"
        )
    if override == "rk4" or (override is None and entry.stepping == "rk4"):
        return "rk4"
    return "exact" if lti else "rk4"


def _check_ports(entry: mf.FmuEntry, ode: ExplicitOde, toml: Path) -> None:
    inputs = {v.name for v in ode.inputs}
    outputs = {v.name for v in ode.states + ode.algebraics if v.is_output}
    for role, var in entry.ports.items():
        want, kind = (inputs, "an input") if role in INPUT_PORTS else (outputs, "an output")
        if var not in want:
            raise BuildError(
                f"model {entry.name}: {toml}: port {role} = '{var}' is not {kind} of "
                f"{entry.class_name} (inputs: {', '.join(sorted(inputs)) or '-'}; "
                f"outputs: {', '.join(sorted(outputs)) or '-'})"
            )


def compile_binary(
    sources: Path, ident: str, out_dir: Path, model: str, files: tuple[str, ...] | None = None
) -> Path:
    """Compile the wrapper and the CasADi code (``files``, default FMI 2's) into ``<ident>.so``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    lib = out_dir / f"{ident}.so"
    cmd = ["gcc", *CFLAGS, f"-I{sources}", "-o", str(lib)]
    cmd += [str(sources / f) for f in files or codegen.SOURCE_FILES] + ["-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        raise BuildError(f"model {model}: cannot run gcc: {exc}") from None
    if proc.returncode != 0:
        first = next((ln for ln in proc.stderr.splitlines() if "error" in ln), proc.stderr)
        raise BuildError(f"model {model}: gcc failed: {first.strip()[:300]}")
    return lib


def _zip_folder(folder: Path) -> bytes:
    """Zip ``folder`` reproducibly (sorted names, fixed timestamps)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in folder.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(path.relative_to(folder).as_posix(), date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, path.read_bytes())
    return buf.getvalue()


def build_one(
    build: mf.BuildManifest,
    entry: mf.FmuEntry,
    out_dir: Path,
    files: list[Path],
    stepping: str | None = None,
    fmi: int = 2,
) -> BuildResult:
    """Build ``entry`` into ``out_dir/<name>.fmu`` (FMI ``fmi`` = 2 or 3); raise BuildError
    on any problem.

    ``stepping`` overrides the entry's CS stepping (for every model it is possible on:
    "rk4" always, "exact" only on LTI models)."""
    t0 = time.perf_counter()
    ode = load_ode(entry.name, entry.class_name, files)
    _check_ports(entry, ode, build.path)
    chosen = resolve_stepping(entry, ode, stepping)
    ident = codegen.model_identifier(entry.name)
    spec = codegen.FmuSpec(
        name=entry.name,
        model_identifier=ident,
        description=entry.description,
        max_step=entry.max_step,
        stop_time=entry.stop_time,
        step_size=entry.step_size,
        stepping=chosen,
    )
    tools = tool_versions()
    with tempfile.TemporaryDirectory(prefix=f"vco-build-{ident}-") as tmp:
        root = Path(tmp) / "fmu"
        sources = root / "sources"
        write = codegen3.write_sources3 if fmi == 3 else codegen.write_sources
        try:
            guid, md = write(ode, spec, sources, tools)
        except Exception as exc:
            raise BuildError(f"model {entry.name}: C code generation failed: {exc}") from exc
        (root / "modelDescription.xml").write_text(md, encoding="utf-8")
        platform, files = (
            (codegen3.PLATFORM, codegen3.SOURCE_FILES) if fmi == 3 else (PLATFORM, None)
        )
        compile_binary(sources, ident, root / "binaries" / platform, entry.name, files)
        data = _zip_folder(root)
        staged = Path(tmp) / f"{entry.name}.fmu"
        staged.write_bytes(data)
        from fmpy.validation import validate_fmu

        problems = validate_fmu(str(staged))
        if problems:
            raise BuildError(
                f"model {entry.name}: generated FMU fails validation: {'; '.join(problems)}"
            )
        target = out_dir / f"{entry.name}.fmu"
        write_bytes(target, data)
    record = {
        "name": entry.name,
        "file": target.name,
        "class": entry.class_name,
        "role": entry.role,
        "description": entry.description,
        "ports": entry.ports,
        "parameters": {v.name: v.start for v in ode.parameters},
        "fmi_types": list(mf.FMI_TYPES),
        "guid": guid,
        "max_step": entry.max_step,
        "stepping": chosen,
        "fmi_version": f"{fmi}.0",
        "source_sha256": mf.source_hash(build, entry, template_tag(stepping, fmi)),
        "fmu_sha256": mf.file_hash(target),
        "tools": dict(tools),
        "sizes": {
            "states": len(ode.states),
            "inputs": len(ode.inputs),
            "outputs": len(ode.outputs),
            "parameters": len(ode.parameters),
        },
    }
    return BuildResult(entry.name, target, time.perf_counter() - t0, record)


def build_all(
    toml: Path,
    out_dir: Path,
    only: list[str] | None = None,
    progress: Callable[[str], None] | None = None,
    stepping: str | None = None,
    fmi: int = 2,
) -> list[BuildResult]:
    """Build the FMUs of ``toml`` (or only those named) into ``out_dir``.

    ``stepping`` ("rk4" or "exact") overrides build.toml: "rk4" for every FMU, "exact" for
    the provably LTI ones (the others keep RK4).

    Continues past a failing model, then raises one BuildError naming every failure (the
    manifest still records the FMUs that built).
    """
    say = progress or (lambda msg: print(msg, file=sys.stderr))
    build = mf.read_build_manifest(toml)
    names = [e.name for e in build.fmus]
    if only:
        unknown = [n for n in only if n not in names]
        if unknown:
            raise BuildError(
                f"{toml}: no FMU named {', '.join(unknown)} (known: {', '.join(names)})"
            )
    todo = [e for e in build.fmus if not only or e.name in only]
    files = build.modelica_files()
    out_dir = Path(out_dir)
    results: list[BuildResult] = []
    errors: list[str] = []
    for k, entry in enumerate(todo, 1):
        say(f"[{k}/{len(todo)}] {entry.name} ({entry.class_name}) ...")
        try:
            res = build_one(build, entry, out_dir, files, stepping, fmi)
        except BuildError as exc:
            errors.append(str(exc))
            say(f"[{k}/{len(todo)}] {entry.name}: FAILED")
            continue
        results.append(res)
        sizes = res.entry["sizes"]
        say(
            f"[{k}/{len(todo)}] {entry.name}: built {res.path} in {res.seconds:.1f} s "
            f"({sizes['states']} states, {sizes['inputs']} inputs, {sizes['outputs']} outputs)"
        )
    if results:
        previous = mf.read_fmu_manifest(out_dir) or {}
        old = {e.get("name"): e for e in previous.get("fmus", []) if isinstance(e, dict)}
        new = {r.name: r.entry for r in results}
        entries = [e for e in (new.get(n) or old.get(n) for n in names) if e]
        mf.write_fmu_manifest(out_dir, entries, build.presets)
        errors += mf.preset_problems(build, entries)
    if errors:
        raise BuildError(" | ".join(errors))
    return results


def check_all(toml: Path, out_dir: Path) -> list[str]:
    """Stale or missing FMUs of ``out_dir`` against ``toml`` (empty: up to date)."""
    return mf.check(mf.read_build_manifest(toml), Path(out_dir), template_tag())


def library_variant_dir(stepping: str = "rk4") -> Path:
    """The library FMUs (modelica/build.toml) built with ``stepping`` for every FMU where
    possible, in a per-user cache folder keyed by the sources' hash; built on first use
    into a temporary folder renamed into place (a concurrent or failed build leaves no
    half-written folder). For baselines such as the bench's ``fast-rk4``."""
    from vco_cosim.paths import modelica_dir, user_cache_dir

    if stepping not in codegen.STEPPINGS:
        raise BuildError(f"stepping must be one of {', '.join(codegen.STEPPINGS)}: {stepping}")
    toml = modelica_dir() / "build.toml"
    build = mf.read_build_manifest(toml)
    key = hashlib.sha256()
    for entry in build.fmus:
        key.update(mf.source_hash(build, entry, template_tag(stepping)).encode())
    parent = user_cache_dir("fmu-variants")
    folder = parent / f"{stepping}-{key.hexdigest()[:16]}"
    if (folder / mf.MANIFEST_NAME).is_file():
        return folder
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}-", dir=parent))
    try:
        build_all(toml, staging, progress=lambda msg: None, stepping=stepping)
        os.rename(staging, folder)
    except OSError:
        if not (folder / mf.MANIFEST_NAME).is_file():
            raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return folder
