"""Output safety: a command never destroys what it did not write.

Every command with an output path goes through this module:

- :func:`output_folder` (run, frf, demo, robustness, report --format csv, regress --report,
  reproduce, tune): the folder is built in a temporary sibling, marked with
  ``.vco-cosim-output.json`` and renamed into place whole; an error, Ctrl-C or SIGTERM
  removes the temporary and leaves an old folder untouched.
- :func:`output_file` (design, report xlsx|md|html, vco-check): the same for one file,
  whose marker is embedded in the file (JSON key, PNG tEXt chunk, XLSX keywords,
  HTML/Markdown comment).
- :func:`prepare_folder_in_place` (campaign, build-fmus): folders a command updates file
  by file (each file atomic), resumable by design.

An existing output is replaced only when it is a previous output of the same command (a
file: of vco-cosim), when it is empty, or with ``--overwrite`` / ``--force``. Never, not
even with those: the current folder, an ancestor of it, the home folder, ``/``, a folder
holding an input of the command, an input file itself, a file where a folder is expected
(or the reverse); nor a top-level folder (``/usr``, ``/data``), a mount point, a git
repository, a folder holding the installed package or the Python environment in use. The
location is proved writable (its temporary created) before the command computes anything.
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import json
import os
import shutil
import signal
import sys
import tempfile
import threading
import zipfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from vco_cosim.errors import VcoCosimError

#: The marker file of an output folder.
MARKER_NAME = ".vco-cosim-output.json"
#: Keyword of the marker embedded in files (PNG tEXt key, XLSX keywords, HTML comment).
MARK_KEY = "vco-cosim-output"
#: Part of the name of every temporary this module creates beside an output.
TMP_TAG = ".vco-cosim-tmp-"
#: Files (with their keys) that mark the folders of commands that wrote them before
#: markers existed: a campaign's manifest, the FMU manifest of build-fmus.
LEGACY_MARKS = {
    "campaign": ("campaign.json", ("base_hash", "sweep_file")),
    "build-fmus": ("manifest.json", ("fmus", "presets")),
}
#: errno values that mean the device is full.
FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
OVERWRITE_HINT = "choose a new one, or add --overwrite (or --force) to replace it"
IN_PLACE_HINT = "choose a new one, or add --overwrite (or --force) to write into it"


class OutputError(VcoCosimError):
    """An output path that cannot or must not be written (one line, exit 2)."""


# --- markers ---------------------------------------------------------------------------------


def _version() -> str:
    from vco_cosim import __version__

    return __version__


def marker_document(command: str, **extra: object) -> dict[str, object]:
    """Content of a folder marker: tool, command, version, creation time (UTC)."""
    now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    return {"tool": "vco-cosim", "command": command, "version": _version(), "created": now, **extra}


def json_marker(command: str) -> dict[str, str]:
    """The marker a JSON output carries (``controller.json``: ``design.written_by``)."""
    return {"tool": "vco-cosim", "command": command, "version": _version()}


def text_marker(command: str) -> str:
    """The marker comment of an HTML or Markdown output (first line, invisible)."""
    return f"<!-- {MARK_KEY}: {command} {_version()} -->"


def png_metadata(command: str) -> dict[str, str]:
    """``savefig(metadata=...)`` for a PNG output: a tEXt chunk naming the command."""
    return {MARK_KEY: f"{command} {_version()}"}


def xlsx_keywords(command: str) -> str:
    """The XLSX document property ``keywords`` of a report."""
    return f"{MARK_KEY}: {command} {_version()}"


def write_marker(folder: Path, command: str, **extra: object) -> Path:
    """Write the marker file into ``folder``."""
    path = folder / MARKER_NAME
    path.write_text(json.dumps(marker_document(command, **extra), indent=2) + "\n")
    return path


def folder_owner(folder: Path) -> str | None:
    """The command whose output ``folder`` is (by its marker), or None."""
    try:
        doc = json.loads((folder / MARKER_NAME).read_text())
    except (OSError, ValueError):
        doc = None
    if isinstance(doc, dict) and doc.get("tool") == "vco-cosim":
        return str(doc.get("command"))
    for command, (name, keys) in LEGACY_MARKS.items():
        with contextlib.suppress(OSError, ValueError):
            doc = json.loads((folder / name).read_text())
            if isinstance(doc, dict) and all(k in doc for k in keys):
                return command
    return None


def file_is_ours(path: Path) -> bool:
    """Whether the file at ``path`` carries a vco-cosim marker (any command)."""
    try:
        with open(path, "rb") as f:
            head = f.read(8)
            if head == b"\x89PNG\r\n\x1a\n":
                return _png_marked(f)
        if head.startswith(b"PK\x03\x04"):
            return _zip_marked(path)
        return _text_marked(path)
    except (OSError, ValueError, zipfile.BadZipFile):
        return False


def _png_marked(f) -> bool:
    """A tEXt/iTXt chunk keyed MARK_KEY before the image data."""
    key = MARK_KEY.encode()
    while True:
        header = f.read(8)
        if len(header) < 8:
            return False
        length, kind = int.from_bytes(header[:4], "big"), header[4:]
        if kind in (b"IDAT", b"IEND"):
            return False
        data = f.read(length)
        f.seek(4, os.SEEK_CUR)  # CRC
        if kind in (b"tEXt", b"iTXt") and data.split(b"\0", 1)[0] == key:
            return True


def _zip_marked(path: Path) -> bool:
    """An XLSX's keywords, or the archive comment (FMU, SSP) naming MARK_KEY."""
    with zipfile.ZipFile(path) as z:
        if z.comment.startswith(f"{MARK_KEY}:".encode()):
            return True
        names = set(z.namelist())
        return "docProps/core.xml" in names and MARK_KEY.encode() in z.read("docProps/core.xml")


def _text_marked(path: Path) -> bool:
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    if f"<!-- {MARK_KEY}:".encode() in head:
        return True
    if not head.lstrip().startswith(b"{") or path.stat().st_size > 1 << 28:
        return False
    doc = json.loads(path.read_text())
    design = doc.get("design") if isinstance(doc, dict) else None
    mark = design.get("written_by") if isinstance(design, dict) else None
    return isinstance(mark, dict) and mark.get("tool") == "vco-cosim"


# --- signals ---------------------------------------------------------------------------------


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM while the block runs (a rename, a clean-up); a signal that
    arrived is delivered afterwards, to the handler that was in place."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []
    kinds = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, lambda signum, _frame: received.append(signum)) for s in kinds}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if received:
            signal.raise_signal(received[0])


@contextlib.contextmanager
def children_ignore_ctrl_c() -> Iterator[None]:
    """Worker processes started inside the block ignore Ctrl-C (a terminal sends it to the
    whole process group): the parent alone handles it and stops them, so that no worker
    prints a traceback. SIGTERM keeps its default (a worker dies at once, silently)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


# --- paths and checks ------------------------------------------------------------------------


def resolve_target(out: str | Path, option: str = "--out") -> Path:
    """The absolute, resolved output path (``~`` expanded); OutputError if invalid."""
    raw = os.fspath(out)
    if not raw.strip():
        raise OutputError(f"{option}: empty path; name a new folder or file")
    if "\0" in raw:
        raise OutputError(f"{option} {raw!r}: invalid path (NUL character)")
    try:
        return Path(raw).expanduser().resolve()
    except (OSError, RuntimeError) as exc:
        raise OutputError(f"{option} {raw}: invalid path ({exc})") from None


def _resolved(paths: Iterable[str | Path | None]) -> list[Path]:
    out = []
    for p in paths:
        if p is not None:
            with contextlib.suppress(OSError, RuntimeError, ValueError):
                out.append(Path(p).expanduser().resolve())
    return out


def _installation() -> list[Path]:
    """The package's folder and the Python environment running it (not ``/`` or ``/usr``
    themselves: a prefix that short says nothing about the user's folders)."""
    paths = _resolved([Path(__file__).parent, sys.prefix, sys.base_prefix])
    return [p for p in paths if len(p.parts) > 2]


def _related(a: Path, b: Path) -> bool:
    """``a`` is ``b``, inside it, or holds it."""
    return a == b or a in b.parents or b in a.parents


def _cwd() -> Path | None:
    try:
        return Path.cwd().resolve()
    except OSError:  # the current folder was removed
        return None


def _home() -> Path | None:
    try:
        return Path.home().resolve()
    except (RuntimeError, KeyError, OSError):
        return None


def refuse_protected(target: Path, shown: str, inputs: Iterable[str | Path | None]) -> None:
    """Folders no command replaces, even with --force (OutputError naming the reason);
    ``shown`` is the option and path as given, for the message."""
    cwd = _cwd()
    home = _home()
    if target.parent == target:
        reason = "is the root folder"
    elif target == cwd:
        reason = "is the current folder"
    elif cwd is not None and target in cwd.parents:
        reason = "contains the current folder"
    elif home is not None and (target == home or target in home.parents):
        reason = "is the home folder" if target == home else "contains the home folder"
    elif target.parent.parent == target.parent or os.path.ismount(target):
        reason = "is a top-level folder or a mount point"
    elif os.path.lexists(target / ".git"):
        reason = "is a git repository"
    elif any(_related(target, p) for p in _installation()):
        reason = "is in or holds the vco-cosim installation or the Python environment in use"
    else:
        held = [p for p in _resolved(inputs) if p == target or target in p.parents]
        if not held:
            return
        what = "is" if held[0] == target else "holds"
        reason = f"{what} {held[0]}, an input of this command"
    raise OutputError(f"{shown}: {reason}; choose a new folder for the output")


def check_folder(
    target: Path,
    shown: str,
    command: str,
    inputs: Iterable[str | Path | None],
    overwrite: bool,
    hint: str = OVERWRITE_HINT,
) -> str:
    """Classify an output folder: ``"absent"``, ``"empty"``, ``"ours"`` (a previous output of
    ``command``) or ``"forced"``; OutputError when it must not be replaced."""
    refuse_protected(target, shown, inputs)
    if not os.path.lexists(target):
        return "absent"
    if not target.is_dir():
        raise OutputError(f"{shown}: is a file, not a folder; choose a new folder name")
    try:
        entries = sorted(os.listdir(target))
    except OSError as exc:
        raise OutputError(f"{shown}: cannot read the folder ({exc.strerror})") from None
    if not entries:
        return "empty"
    owner = folder_owner(target)
    if owner == command:
        return "ours"
    if overwrite:
        return "forced"
    if owner is None:
        what = f"exists and was not written by vco-cosim {command} (it holds {entries[0]!r}"
        what += f" and {len(entries) - 1} more)" if len(entries) > 1 else ")"
    else:
        what = f"is an output of vco-cosim {owner}, not of {command}"
    raise OutputError(f"{shown}: {what}; {hint}")


def _os_reason(exc: OSError) -> str:
    if exc.errno in FULL:
        return "no space left on the device"
    if exc.errno == errno.EROFS:
        return "read-only file system"
    return exc.strerror or str(exc)


def make_parents(target: Path, shown: str) -> list[Path]:
    """Create the missing folders above ``target``; the ones created, deepest first."""
    missing = []
    parent = target.parent
    while not os.path.lexists(parent):
        missing.append(parent)
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{shown}: {parent} is a file, not a folder")
    try:
        for folder in reversed(missing):
            folder.mkdir()
    except OSError as exc:
        remove_empty(missing)
        raise OutputError(f"{shown}: cannot create {folder} ({_os_reason(exc)})") from None
    return missing


def remove_empty(folders: Iterable[Path]) -> None:
    """Remove the folders (deepest first) that are still empty."""
    for folder in folders:
        with contextlib.suppress(OSError):
            folder.rmdir()


def _cannot_write(shown: str, where: Path, exc: OSError) -> OutputError:
    return OutputError(f"{shown}: cannot write in {where} ({_os_reason(exc)})")


def _translated(exc: BaseException, shown: str, where: Path) -> BaseException:
    """A full device (or a refused write into the temporary) as a one-line OutputError."""
    if not isinstance(exc, OSError) or isinstance(exc, OutputError):
        return exc
    inside = str(exc.filename or "").startswith(str(where))
    if exc.errno in FULL or (inside and exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS)):
        return OutputError(
            f"{shown}: {_os_reason(exc)} while writing in {where}; nothing was replaced"
        )
    return exc


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# --- folder outputs --------------------------------------------------------------------------


def _temp_folder(target: Path, shown: str) -> Path:
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}{TMP_TAG}", dir=target.parent))
        os.chmod(tmp, 0o777 & ~_umask())
    except OSError as exc:
        raise _cannot_write(shown, target.parent, exc) from None
    return tmp


def _rmtree(path: Path) -> None:
    """Remove a folder this module created, read-only entries included."""

    def retry(func: Callable, name: str, _exc: object) -> None:
        with contextlib.suppress(OSError):
            os.chmod(os.path.dirname(name), 0o700)
            func(name)

    if os.path.lexists(path):
        shutil.rmtree(path, onerror=retry)


def replace_folder(new: Path, target: Path) -> None:
    """Rename ``new`` to ``target``; an existing ``target`` is moved aside first (restored
    if the rename fails) and removed afterwards. Signals wait until it is done."""
    with deferred_signals():
        if not os.path.lexists(target):
            os.rename(new, target)
            return
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}{TMP_TAG}old-", dir=target.parent))
        os.rmdir(old)
        os.rename(target, old)
        try:
            os.rename(new, target)
        except BaseException:
            os.rename(old, target)
            raise
        _rmtree(old)


def partial_name(target: Path) -> Path:
    """A visible, new sibling name for the partial results of an interrupted command."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    path = target.with_name(f"{target.name}.partial-{stamp}")
    n = 1
    while os.path.lexists(path):
        n += 1
        path = target.with_name(f"{target.name}.partial-{stamp}-{n}")
    return path


@contextlib.contextmanager
def output_folder(
    out: str | Path,
    command: str,
    *,
    inputs: Iterable[str | Path | None] = (),
    overwrite: bool = False,
    reuse_previous: bool = False,
    keep_partial: Callable[[Path], bool] | None = None,
    option: str = "--out",
) -> Iterator[Path]:
    """Check ``out``, create its temporary sibling at once, and yield it; on success the
    temporary (marked) replaces ``out`` whole, on any error or signal it is removed.

    ``reuse_previous`` copies a previous output of ``command`` into the temporary first
    (caches). ``keep_partial(tmp)`` -> True keeps an interrupted or failed temporary under a
    visible name (:func:`partial_name`), named in the re-raised exception's message.
    ``option`` names the path in messages.
    """
    shown = f"{option} {os.fspath(out)}"
    target = resolve_target(out, option)
    state = check_folder(target, shown, command, inputs, overwrite)
    created = make_parents(target, shown)
    tmp = _temp_folder(target, shown)
    try:
        if reuse_previous and state == "ours":
            _copy_previous(target, tmp)
        yield tmp
        write_marker(tmp, command)
        replace_folder(tmp, target)
    except BaseException as exc:
        with deferred_signals():
            kept = _keep(tmp, target, command, keep_partial)
            if kept is None:
                _rmtree(tmp)
                remove_empty(created)
        if kept is not None:
            raise _with_partial(exc, kept) from exc.__cause__
        error = _translated(exc, shown, target.parent)
        if error is exc:
            raise
        raise error from None


def _copy_previous(target: Path, tmp: Path) -> None:
    for entry in target.iterdir():
        if entry.name == MARKER_NAME:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.copytree(entry, tmp / entry.name, symlinks=True)
        else:
            shutil.copy2(entry, tmp / entry.name, follow_symlinks=False)


def _keep(
    tmp: Path, target: Path, command: str, keep_partial: Callable[[Path], bool] | None
) -> Path | None:
    if keep_partial is None:
        return None
    try:
        if not keep_partial(tmp):
            return None
        write_marker(tmp, command, partial=True)
        kept = partial_name(target)
        os.rename(tmp, kept)
    except (OSError, VcoCosimError):
        return None
    return kept


def _with_partial(exc: BaseException, kept: Path) -> BaseException:
    """``exc`` again, its message ending with where the partial results are."""
    note = f"partial results in {kept}/"
    text = str(exc)
    try:
        return type(exc)(f"{text}; {note}" if text else note)
    except TypeError:
        return exc


# --- file outputs ----------------------------------------------------------------------------


def check_file(
    out: str | Path,
    inputs: Iterable[str | Path | None],
    overwrite: bool,
    example: str,
    suffixes: tuple[str, ...] = (),
    option: str = "--out",
) -> Path:
    """The resolved path of a file output; OutputError for a folder, a wrong suffix, an input
    of the command, or (without ``overwrite``) a file vco-cosim did not write."""
    raw = os.fspath(out)
    shown = f"{option} {raw}"
    target = resolve_target(out, option)
    if raw.endswith(("/", os.sep)) or target.is_dir():
        raise OutputError(f"{shown}: is a folder; give a file name, e.g. {Path(raw) / example}")
    if suffixes and target.suffix.lower() not in suffixes:
        stem = Path(raw).with_suffix(suffixes[0]).name
        raise OutputError(f"{shown}: the file name must end in {suffixes[0]} (e.g. {stem})")
    for p in _resolved(inputs):
        if p == target or (p.exists() and target.exists() and os.path.samefile(p, target)):
            raise OutputError(f"{shown}: is an input of this command; choose another name")
    if os.path.lexists(target):
        if not target.is_file():
            raise OutputError(f"{shown}: exists and is not a regular file; choose a new name")
        if not overwrite and not file_is_ours(target):
            raise OutputError(f"{shown}: exists and was not written by vco-cosim; {OVERWRITE_HINT}")
    return target


@contextlib.contextmanager
def output_file(
    out: str | Path,
    *,
    inputs: Iterable[str | Path | None] = (),
    overwrite: bool = False,
    example: str = "output",
    suffixes: tuple[str, ...] = (),
    option: str = "--out",
) -> Iterator[Path]:
    """Check ``out`` (:func:`check_file`), create its temporary sibling at once and yield it;
    on success it replaces ``out`` (mode 666 less the umask), on any error it is removed."""
    shown = f"{option} {os.fspath(out)}"
    target = check_file(out, inputs, overwrite, example, suffixes, option)
    created = make_parents(target, shown)
    try:
        fd, name = tempfile.mkstemp(
            prefix=f".{target.name}{TMP_TAG}", suffix=target.suffix, dir=target.parent
        )
        os.close(fd)
    except OSError as exc:
        remove_empty(created)
        raise _cannot_write(shown, target.parent, exc) from None
    tmp = Path(name)
    try:
        yield tmp
        with deferred_signals():
            os.chmod(tmp, 0o666 & ~_umask())
            os.replace(tmp, target)
    except BaseException as exc:
        with deferred_signals():
            tmp.unlink(missing_ok=True)
            remove_empty(created)
        error = _translated(exc, shown, target.parent)
        if error is exc:
            raise
        raise error from None


# --- folders updated in place ----------------------------------------------------------------


def prepare_folder_in_place(
    out: str | Path,
    command: str,
    *,
    inputs: Iterable[str | Path | None] = (),
    overwrite: bool = False,
) -> Path:
    """Check a folder that ``command`` updates file by file (campaign, build-fmus) and prove
    it writable; returns the resolved path. Nothing is created."""
    shown = f"--out {os.fspath(out)}"
    target = resolve_target(out)
    check_folder(target, shown, command, inputs, overwrite, IN_PLACE_HINT)
    where = target
    while not os.path.lexists(where):
        where = where.parent
    if not where.is_dir():
        raise OutputError(f"{shown}: {where} is a file, not a folder")
    try:
        fd, name = tempfile.mkstemp(prefix=TMP_TAG, dir=where)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise _cannot_write(shown, where, exc) from None
    return target


def mark_folder(folder: Path, command: str) -> None:
    """Give a folder updated in place its marker file (if it exists and has none yet)."""
    if folder.is_dir() and not (folder / MARKER_NAME).is_file():
        from vco_cosim.atomic import write_json

        with contextlib.suppress(OSError):
            write_json(folder / MARKER_NAME, marker_document(command))
