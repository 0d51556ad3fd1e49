"""FMU isolation: the supervised worker, the breadcrumb, and what they report."""

from __future__ import annotations

import ctypes
import os
import re
import signal
import tempfile
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from vco_cosim.cosim import breadcrumb, isolation
from vco_cosim.cosim.breadcrumb import CALL_ID, Breadcrumb
from vco_cosim.cosim.config import RigConfig
from vco_cosim.cosim.isolation import call_isolated, temp_root
from vco_cosim.errors import ConfigError, FmuCrashError, FmuTimeoutError

FASTLOOP = Path(isolation.__file__).with_name("c") / "fastloop.c"


@pytest.fixture(autouse=True)
def private_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh temporary folder for the run roots (checked empty by the tests)."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def _enter(label: str, call: str, t: float | None = None) -> int:
    crumb = breadcrumb.active()
    code = crumb.register(label) | CALL_ID[call]
    crumb.enter(code, t)
    return code


def _segfault() -> None:
    ctypes.string_at(0)


def test_result_returns_with_large_arrays_intact(private_tmp: Path) -> None:
    def work(n: int) -> tuple:
        return np.arange(n, dtype=float), {"pid": os.getpid()}

    values, meta = call_isolated(work, 3_000_000)
    assert meta["pid"] != os.getpid()
    np.testing.assert_array_equal(values, np.arange(3_000_000, dtype=float))
    values[0] = 1.0  # a writable array, like one made here
    assert list(private_tmp.iterdir()) == []


def test_a_vco_cosim_error_arrives_as_it_was_raised() -> None:
    def work() -> None:
        raise ConfigError("rig.toml: [simulation] step: must be > 0, got -1")

    with pytest.raises(ConfigError, match=r"^rig.toml: \[simulation\] step: must be > 0"):
        call_isolated(work)


def test_another_exception_keeps_the_worker_traceback() -> None:
    def work() -> None:
        raise ValueError("boom")

    with pytest.raises(ValueError, match="boom") as info:
        call_isolated(work)
    assert "raised in the isolated FMU worker" in info.value.__notes__[0]
    assert "in work" in info.value.__notes__[0]


def test_a_crash_names_the_fmu_the_call_and_the_time(private_tmp: Path) -> None:
    def work() -> None:
        _enter("crash.fmu (structure)", "fmi2DoStep", 0.01)
        _segfault()

    with pytest.raises(FmuCrashError) as info:
        call_isolated(work)
    assert (
        str(info.value) == "crash.fmu (structure) crashed (SIGSEGV) in fmi2DoStep at t = 0.0100 s"
    )
    assert list(private_tmp.iterdir()) == []


def test_a_crash_between_calls_says_which_call_returned_last() -> None:
    def work() -> None:
        crumb = breadcrumb.active()
        crumb.leave(_enter("sdof.fmu (structure)", "fmi2GetReal", 0.25))
        os.abort()

    with pytest.raises(FmuCrashError) as info:
        call_isolated(work)
    assert str(info.value) == (
        "the FMU worker process crashed (SIGABRT) after sdof.fmu (structure) returned from "
        "fmi2GetReal at t = 0.2500 s"
    )


def test_a_crash_before_any_fmu_call_says_so() -> None:
    with pytest.raises(FmuCrashError, match=r"crashed \(SIGSEGV\) before any FMU call"):
        call_isolated(_segfault)


def test_an_fmu_that_exits_the_process_is_named() -> None:
    def work() -> None:
        _enter("quitter.fmu (actuator)", "fmi2Instantiate")
        os._exit(3)

    with pytest.raises(FmuCrashError) as info:
        call_isolated(work)
    assert str(info.value) == (
        "quitter.fmu (actuator) ended the process (exit status 3) in fmi2Instantiate"
    )


def test_a_call_that_does_not_return_is_stopped_by_the_timeout(private_tmp: Path) -> None:
    def work() -> None:
        _enter("hang.fmu (structure)", "fmi2DoStep", 0.01)
        time.sleep(3600)

    with pytest.raises(FmuTimeoutError) as info:
        call_isolated(work, fmu_timeout=0.3)
    assert str(info.value) == (
        "hang.fmu (structure) did not return from fmi2DoStep within 0.3 s (t = 0.0100 s)"
    )
    assert list(private_tmp.iterdir()) == []


def test_the_timeout_counts_only_time_inside_a_call() -> None:
    def work() -> str:
        crumb = breadcrumb.active()
        crumb.leave(_enter("slow.fmu (structure)", "fmi2DoStep", 0.0))
        time.sleep(0.5)  # a long design or analysis between FMI calls
        for _ in range(40):  # many short calls: progress, however long they take together
            code = _enter("slow.fmu (structure)", "fmi2GetReal")
            time.sleep(0.01)
            crumb.leave(code)
        return "done"

    assert call_isolated(work, fmu_timeout=0.2) == "done"


def test_in_place_without_isolation_or_inside_a_worker() -> None:
    here = os.getpid()
    assert call_isolated(os.getpid, isolate=False) == here

    def nested() -> tuple[int, int]:
        return os.getpid(), call_isolated(os.getpid)

    outer, inner = call_isolated(nested)
    assert outer != here and inner == outer


def _wait_for(path: Path) -> None:
    """Until ``path`` exists (a hang, not a wait, bounds a failing test: 60 s)."""
    deadline = time.monotonic() + 60.0
    while not path.exists():
        assert time.monotonic() < deadline, f"{path.name} never came"
        time.sleep(0.005)


def test_meanwhile_runs_here_at_the_same_time_as_the_worker(tmp_path: Path) -> None:
    """A handshake: each side waits for the other's file, so they run at once."""
    seen: dict[str, object] = {}

    def meanwhile() -> None:
        seen["pid"] = os.getpid()
        _wait_for(tmp_path / "worker")
        (tmp_path / "meanwhile").touch()
        time.sleep(0.05)  # still running when the worker returns: the join waits
        seen["done"] = True

    def work() -> int:
        (tmp_path / "worker").touch()
        _wait_for(tmp_path / "meanwhile")
        return threading.active_count()  # forked before the thread started: only itself

    assert call_isolated(work, meanwhile=meanwhile) == 1
    assert seen == {"pid": os.getpid(), "done": True}
    assert "vco-cosim-meanwhile" not in {t.name for t in threading.enumerate()}


def test_meanwhile_errors_are_dropped_and_it_is_joined_on_a_worker_error() -> None:
    done = []

    def failing() -> None:
        raise RuntimeError("not the caller's business")

    def slow() -> None:
        time.sleep(0.05)
        done.append(1)

    def work() -> None:
        raise ConfigError("rig.toml: bad")

    assert call_isolated(os.getpid, meanwhile=failing) != os.getpid()
    with pytest.raises(ConfigError, match="rig.toml: bad"):
        call_isolated(work, meanwhile=slow)
    assert done == [1]


def test_meanwhile_is_not_called_without_a_worker() -> None:
    called = []
    assert (
        call_isolated(os.getpid, isolate=False, meanwhile=lambda: called.append(1)) == os.getpid()
    )
    assert called == []


def test_the_worker_has_a_temp_root_that_the_parent_removes(private_tmp: Path) -> None:
    def work() -> str:
        root = temp_root()
        assert root is not None
        Path(root, "vco-cosim-structure-x").mkdir()  # what an FMU extraction leaves
        return root

    root = call_isolated(work)
    assert Path(root).parent == private_tmp and not Path(root).exists()
    assert temp_root() is None


def test_worker_warnings_are_shown_by_the_parent() -> None:
    def work() -> int:
        warnings.warn("VCO violates (2.19)", UserWarning, stacklevel=1)
        return 1

    with pytest.warns(UserWarning, match=r"VCO violates \(2.19\)"):
        assert call_isolated(work) == 1


def test_ctrl_c_kills_the_worker_and_removes_its_folder(tmp_path: Path, private_tmp: Path) -> None:
    pid_file = tmp_path / "worker.pid"

    def work() -> None:
        pid_file.write_text(str(os.getpid()))
        _enter("hang.fmu (structure)", "fmi2DoStep", 0.01)
        time.sleep(3600)

    def interrupt_once_started() -> None:
        while not pid_file.exists():
            time.sleep(0.05)
        signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)

    threading.Thread(target=interrupt_once_started, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        call_isolated(work)
    with pytest.raises(ProcessLookupError):  # reaped, not left running
        os.kill(int(pid_file.read_text()), 0)
    assert list(private_tmp.iterdir()) == []


def test_compiled_loop_call_ids_are_the_breadcrumb_s() -> None:
    enum = re.search(r"enum \{ (CRUMB_GET_REAL[^}]*)\}", FASTLOOP.read_text()).group(1)
    ids = dict(re.findall(r"CRUMB_(\w+) = (\d+)", enum))
    names = {"GET_REAL": "fmi2GetReal", "SET_REAL": "fmi2SetReal",
             "SET_DER": "fmi2SetRealInputDerivatives", "DO_STEP": "fmi2DoStep"}  # fmt: skip
    assert {names[k]: int(v) for k, v in ids.items()} == {n: CALL_ID[n] for n in names.values()}


def test_breadcrumb_labels_are_reused_and_time_is_formatted() -> None:
    crumb = Breadcrumb()
    assert crumb.where() is None
    a = crumb.register("sdof.fmu (structure)")
    assert crumb.register("actuator.fmu (actuator)") != a
    assert crumb.register("sdof.fmu (structure)") == a
    crumb.enter(a | CALL_ID["fmi2DoStep"], 1.23456e-4)
    where = crumb.where()
    assert (where.label, where.call, where.in_call) == ("sdof.fmu (structure)", "fmi2DoStep", True)
    assert where.time_text() == "t = 0.000123456 s"
    crumb.enter(a | CALL_ID["fmi2Instantiate"], float("nan"))
    assert crumb.where().time_text() == ""


def test_slaves_mark_their_calls_on_both_loops(fmus: Path) -> None:
    from vco_cosim.cosim.master import simulate
    from vco_cosim.cosim.rig import build_rig

    cfg = RigConfig.from_dict({"simulation": {"duration": 0.01}, "structure": {"preset": "rco"}})
    crumb = breadcrumb.active()
    with build_rig(cfg) as rig:
        for fast in (True, False):
            before = crumb.progress()[0]
            simulate(rig, None, fast_path=fast)
            where = crumb.where()
            assert crumb.progress()[0] - before >= 200 * 4  # >= 4 marked calls per step
            assert not where.in_call and where.call == "fmi2DoStep"
            assert where.label == "sdof.fmu (structure)"
            assert where.t == pytest.approx(0.01 - 5e-5 * fast, abs=1e-12)


@pytest.mark.parametrize(
    ("simulation", "message"),
    [
        ({"fmu_timeout": 0}, r"\[simulation\] fmu_timeout: must be > 0, got 0"),
        ({"fmu_timeout": "5 s"}, r"\[simulation\] fmu_timeout: must be a number"),
        ({"isolate": "yes"}, r"\[simulation\] isolate: must be true or false, got 'yes'"),
    ],
)
def test_isolation_keys_are_checked(simulation: dict, message: str) -> None:
    doc = {"simulation": simulation, "structure": {"preset": "rco"}}
    with pytest.raises(ConfigError, match=message):
        RigConfig.from_dict(doc, source="rig.toml")


def test_isolation_keys_default_to_isolated_without_timeout() -> None:
    cfg = RigConfig.from_dict({"structure": {"preset": "rco"}})
    assert (cfg.fmu_timeout, cfg.isolate) == (None, True)
    cfg = RigConfig.from_dict(
        {"simulation": {"fmu_timeout": 5, "isolate": False}, "structure": {"preset": "rco"}}
    )
    assert isolation.isolation_options(cfg) == {"fmu_timeout": 5.0, "isolate": False}
