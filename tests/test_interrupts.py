"""Interrupts and kills (issue 12, items 1 and 2): SIGINT and SIGTERM at random moments.

The commands run as processes started here and are signalled by their PID. Every run
must end with status 0 (it finished before the signal) and a complete new output, or
with 130 (SIGINT) / 143 (SIGTERM) and the previous output byte for byte as it was, and
no temporary file or folder left beside it. A few runs by default; the ``slow`` marker
runs many more (``TRACOPT_INTERRUPT_RUNS`` sets how many per case).

The mechanism itself (tracopt.common.interrupts) is tested in-process below: a signal
during an IPOPT solve, and one during CasADi's expression building, where CasADi's
SWIG layer used to swallow it.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from tracopt.common import interrupts

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
SLOW_RUNS = int(os.environ.get("TRACOPT_INTERRUPT_RUNS", "6"))
SURFACE = """kind = "limit-surface"
[soil]
name = "lunar"
[surface]
radius = { start = 0.05, stop = 0.6, num = 12 }
friction_angle = { start = 25.0, stop = 40.0, num = 12 }
[output]
formats = ["npz", "csv", "png"]
"""
#: A surface on two local worker processes (issue 16): 200,000 points, ~10 s on a quiet
#: 2-core machine (the signal comes 1.5-3 s in; the former 24,000 points took ~3 s in
#: all once surfaces got cheaper, and a run could end before its signal).
SURFACE_PARALLEL = """kind = "limit-surface"
[soil]
name = "dry-sand"
[surface]
radius = { start = 0.05, stop = 1.0, num = 100 }
friction_angle = { start = 20.0, stop = 45.0, num = 50 }
shear_deformation_modulus = { start = 0.005, stop = 0.05, num = 40 }
[limits]
max_points = 200000
[run]
workers = 2
[output]
formats = ["npz", "csv", "png"]
"""


def _restore_sigint():  # a runner that ignores SIGINT (a background job) passes it on
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _previous(out: Path, kind: str) -> dict:
    """A previous output of tracopt in ``out`` (written as tracopt writes it)."""
    out.mkdir(parents=True)
    if kind == "report":
        files = {"results.json": json.dumps({"figures": ["fig03_entry_angle.png"]}),
                 "index.html": "<p>the previous report</p>",
                 "fig03_entry_angle.png": "previous figure"}
    else:
        files = {"summary.json": json.dumps({"files": ["old.csv", "summary.json"]}),
                 "old.csv": "previous,results\n"}
    for name, text in files.items():
        (out / name).write_text(text)
    return _snapshot(out)


def _snapshot(out: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())}


def _complete(out: Path, kind: str) -> bool:
    """A whole new output: every file its manifest lists, and nothing else."""
    names = {p.name for p in out.iterdir()}
    if kind == "report":
        res = json.loads((out / "results.json").read_text())
        return names == {"results.json", "index.html", *res["figures"]} and len(names) > 3
    summary = json.loads((out / "summary.json").read_text())
    return names == set(summary["files"]) and "old.csv" not in names


def _command(case: str, out: Path, tmp: Path) -> list[str]:
    exe = [sys.executable, "-m", "tracopt"]
    if case == "report":
        return exe + ["report", "--out", str(out)]
    if case in ("run", "run-parallel"):
        path = tmp / "surface.toml"
        path.write_text(SURFACE if case == "run" else SURFACE_PARALLEL)
        return exe + ["run", str(path), "--out", str(out)]
    return exe + ["fit", str(PROBLEMS / "data" / "rig-synthetic.csv"), "--radius", "0.1",
                  "--width", "0.1", "--fit", "friction_angle,shear_deformation_modulus",
                  "--starts", "2", "--out", str(out)]


#: Upper end of the random moment [s] after start-up, per command (about its run time).
SPAN = {"report": 9.0, "run": 3.0, "fit": 4.0}


def _ready(proc, timeout: float = 120.0) -> None:
    """Wait until the command line has installed its handlers: the process catches
    SIGTERM (Linux: the SigCgt mask of /proc/PID/status). Before that, during Python's
    start-up and the imports, a signal has its default effect (and nothing is written)."""
    bit = 1 << (signal.SIGTERM - 1)
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout and proc.poll() is None:
        try:
            status = Path(f"/proc/{proc.pid}/status").read_text()
        except OSError:
            break
        caught = int(next(ln for ln in status.splitlines() if ln.startswith("SigCgt:"))
                     .split()[1], 16)
        if caught & bit:
            return
        time.sleep(0.01)


def _interrupt_once(tmp_path: Path, case: str, sig: int, delay: float) -> tuple:
    out = tmp_path / "out"
    kind = "report" if case == "report" else "run"
    before = _previous(out, kind)
    proc = subprocess.Popen(_command(case, out, tmp_path), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_restore_sigint)
    _ready(proc)
    time.sleep(delay)
    proc.send_signal(sig)  # by PID
    try:
        stdout, stderr = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired:  # pragma: no cover - a hang is a failure
        proc.kill()
        proc.communicate()
        pytest.fail(f"{case}: no exit within 300 s of {signal.Signals(sig).name}")
    code = proc.returncode
    assert "Traceback" not in stderr, stderr
    assert code in (0, 128 + sig), (code, stderr)  # never killed by the signal itself
    if code == 0:
        assert _complete(out, kind)
    else:
        assert stderr.strip().endswith(f"tracopt: stopped by {signal.Signals(sig).name}")
        now = _snapshot(out)
        # the previous output, or (a signal during the final renames) the whole new one
        assert now == before or _complete(out, kind), sorted(now)
    left = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert left == [], left  # no temporary sibling
    assert not [p for p in out.iterdir() if p.name.startswith(".") or p.suffix == ".tmp"]
    return code, stderr


pytestmark = pytest.mark.skipif(not Path("/proc/self/status").exists(),
                                reason="needs Linux /proc to see when the handlers are in place")


@pytest.mark.parametrize("case,sig,delay", [
    ("report", signal.SIGINT, (0.3, 1.3)),  # the probe of item 1: 1-2 s into the report
    ("run", signal.SIGTERM, (0.0, SPAN["run"])),
    ("fit", signal.SIGINT, (0.0, SPAN["fit"])),
])
def test_signal_at_a_random_moment(tmp_path, case, sig, delay):
    _interrupt_once(tmp_path, case, sig, random.uniform(*delay))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_during_a_parallel_sweep(tmp_path, sig):
    # the main process waits on its worker processes: the signal stops the sweep, the
    # workers with it (an AttributeError while discarding the pool hid it before)
    t0 = time.perf_counter()
    code, stderr = _interrupt_once(tmp_path, "run-parallel", sig, random.uniform(1.5, 3.0))
    assert code == 128 + sig, stderr
    assert time.perf_counter() - t0 < 60


@pytest.mark.slow
@pytest.mark.parametrize("case", ["report", "run", "fit"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signals_at_many_random_moments(tmp_path, case, sig):
    codes = []
    for k in range(SLOW_RUNS):
        folder = tmp_path / str(k)
        folder.mkdir()
        codes.append(_interrupt_once(folder, case, sig, random.uniform(0.0, SPAN[case]))[0])
    assert 128 + sig in codes  # at least one run was really interrupted


@pytest.mark.slow
def test_ctrl_c_during_report_never_swallowed(tmp_path):
    """The probe of item 1 repeated: before, 6 of 50 runs exited 0 (or aborted)."""
    for k in range(max(SLOW_RUNS, 10)):
        folder = tmp_path / str(k)
        folder.mkdir()
        code, _ = _interrupt_once(folder, "report", signal.SIGINT, random.uniform(0.3, 1.3))
        assert code == 130


def test_signal_during_start_up_writes_nothing(tmp_path):
    """Before the handlers are in place (imports), SIGTERM has its default effect."""
    out = tmp_path / "out"
    before = _previous(out, "run")
    proc = subprocess.Popen(_command("run", out, tmp_path), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_restore_sigint)
    time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=300)
    assert proc.returncode in (-signal.SIGTERM, 128 + signal.SIGTERM)
    assert _snapshot(out) == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


# ---------------------------------------------------------------------------------------
# the mechanism, in-process
# ---------------------------------------------------------------------------------------

@pytest.fixture(autouse=True)
def _python_sigint_handler():
    """Python's own SIGINT handler for the in-process tests (also where the test run
    was started with SIGINT ignored, as a background job is)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _signal_later(sig: int, after: float) -> threading.Thread:
    t = threading.Thread(target=lambda: (time.sleep(after), os.kill(os.getpid(), sig)),
                         daemon=True)
    t.start()
    return t


def _nlp():
    import casadi as ca

    from tracopt.optim import ipopt_options

    n = 300
    x = ca.SX.sym("x", n)
    f = ca.sumsqr(ca.sin(x) - 0.3) + ca.sum1(ca.exp(0.01 * x) * x ** 4)
    g = ca.vertcat(*[x[i] * x[i + 1] for i in range(n - 1)])
    return ca.nlpsol("interrupt_test", "ipopt", {"x": x, "f": f, "g": g},
                     ipopt_options(1e-14)), n


@pytest.mark.parametrize("handled", [True, False])
def test_sigint_during_ipopt_stops_instead_of_failing_the_solve(handled):
    """Before: CasADi caught the KeyboardInterrupt inside IPOPT and returned
    NonIpopt_Exception_Thrown; tracopt took it for a failed solve and went on."""
    import numpy as np

    from tracopt import optim

    solver, n = _nlp()
    statuses = []
    ctx = interrupts.handled() if handled else _nothing()
    with pytest.raises(KeyboardInterrupt):
        with ctx:
            _signal_later(signal.SIGINT, 0.3)
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < 20:
                sol = optim.solve(solver, x0=np.ones(n), lbg=-1, ubg=1)
                statuses.append(sol.status)
    assert statuses and set(statuses) == {"Solve_Succeeded"}  # no solve became a failure


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_sigint_while_casadi_builds_expressions_is_raised_outside_casadi():
    """Before: a KeyboardInterrupt raised in a helper of casadi.py that CasADi's SWIG
    layer calls (DM_from_array, shape) was swallowed and the run exited 0."""
    import casadi as ca

    x = ca.SX.sym("x")
    caught = []
    with interrupts.handled():
        _signal_later(signal.SIGINT, 0.2)
        t0 = time.perf_counter()
        try:
            e = x
            while time.perf_counter() - t0 < 10:
                for k in range(200):
                    e = ca.sin(e) * 1.5 + x * float(k)  # float * SX: SWIG conversions
                e = x
        except KeyboardInterrupt as exc:
            caught.append((exc, time.perf_counter() - t0))
    assert caught, "the interrupt was lost"
    exc, when = caught[0]
    assert isinstance(exc, interrupts.Interrupted) and exc.signum == signal.SIGINT
    assert when < 5.0
    casadi_dir = os.path.dirname(ca.__file__)
    frames = [f.filename for f in __import__("traceback").extract_tb(exc.__traceback__)]
    assert not any(f.startswith(casadi_dir) for f in frames)  # raised in our own code


def test_sigterm_under_handled_unwinds_with_status_143():
    script = textwrap.dedent("""
        import os, signal, sys, time
        from tracopt.common import interrupts
        cleaned = []
        try:
            with interrupts.handled():
                try:
                    os.kill(os.getpid(), signal.SIGTERM)
                    time.sleep(5)
                finally:
                    cleaned.append(True)
        except KeyboardInterrupt as exc:
            print(interrupts.exit_status(exc), cleaned)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)
    assert proc.stdout.strip() == "143 [True]"


def test_ignored_signal_stays_ignored():
    script = textwrap.dedent("""
        import os, signal, time
        signal.signal(signal.SIGHUP, signal.SIG_IGN)   # as under nohup
        from tracopt.common import interrupts
        with interrupts.handled():
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(0.2)
        print("still here")
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)
    assert proc.stdout.strip() == "still here"


def test_handlers_restored_after_handled():
    before = {s: signal.getsignal(s) for s in interrupts.SIGNALS}
    with interrupts.handled():
        assert signal.getsignal(signal.SIGTERM) is not before[signal.SIGTERM]
    assert {s: signal.getsignal(s) for s in interrupts.SIGNALS} == before
    assert interrupts.pending() is None


def test_cli_main_returns_128_plus_the_signal(monkeypatch, capsys):
    from tracopt.app import cli

    def stop(args):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
        return 0

    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setitem(cli._COMMANDS, "soils", stop)
    assert cli.main(["soils"]) == 143
    assert capsys.readouterr().err == "tracopt: stopped by SIGTERM\n"
    assert signal.getsignal(signal.SIGTERM) is before


def test_signal_during_an_import_is_raised_after_it(tmp_path, monkeypatch):
    """Before: a signal while a module was imported was raised inside the import (in an
    extension module's initialisation, e.g. matplotlib's pybind11 modules, it became
    ``ImportError: initialization failed``, a traceback). Now the import completes and
    the interrupt is raised at the next line of the code that imported."""
    (tmp_path / "tracopt_probe_module.py").write_text(textwrap.dedent("""
        import os, signal, time
        os.kill(os.getpid(), signal.SIGINT)
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 0.05:  # the signal arrives in this loop
            pass
        COMPLETE = True
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    caught = []
    with interrupts.handled():
        try:
            import tracopt_probe_module  # noqa: F401
            caught.append("no interrupt")
        except KeyboardInterrupt as exc:
            caught.append(exc)
    module = sys.modules.pop("tracopt_probe_module", None)
    exc = caught[0]
    assert isinstance(exc, interrupts.Interrupted), caught
    assert module is not None and module.COMPLETE  # the import was not cut short
    frames = [f.filename for f in __import__("traceback").extract_tb(exc.__traceback__)]
    assert not any("tracopt_probe_module" in f or f.startswith("<frozen") for f in frames)
    assert frames[0] == __file__, frames  # raised here, not in the imported module


def test_program_ignores_signals_once_the_command_has_returned():
    """Before: a SIGTERM in the last milliseconds of ``tracopt run`` (the handlers
    restored, the interpreter shutting down) killed the process: status -15."""
    script = textwrap.dedent("""
        import os, signal, sys
        from tracopt.app import cli
        cli._COMMANDS["soils"] = lambda args: 0
        status = cli.main(["soils"], exiting=True)
        os.kill(os.getpid(), signal.SIGTERM)  # after the command: changes nothing
        os.kill(os.getpid(), signal.SIGINT)
        print("exit", status, signal.getsignal(signal.SIGTERM) is signal.SIG_IGN)
        sys.exit(status)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)
    assert (proc.returncode, proc.stdout.strip()) == (0, "exit 0 True"), proc.stderr


def _spin(seconds: float) -> None:
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        pass


def _interrupt_in_finalizer(make, capsys) -> tuple:
    """Drop an object whose finalizer receives SIGTERM; return what was caught."""
    caught = []
    with interrupts.handled():
        try:
            obj = make()
            del obj  # the finalizer runs here and the signal arrives inside it
            _spin(1.0)
            caught.append("no interrupt")
        except KeyboardInterrupt as exc:
            caught.append(exc)
    return caught[0], capsys.readouterr().err


def test_signal_in_a_del_method_is_raised_after_it(capsys):
    """Before: a signal that arrived in a finalizer (CI: SIGTERM in the weakref callback
    of a ``WeakKeyDictionary`` ~6 s into ``tracopt report``) was raised there, and
    Python printed ``Exception ignored in ...`` with a traceback."""
    finalized = []

    class Dropped:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)
            _spin(0.05)  # the signal arrives in this loop, inside __del__
            finalized.append(True)

    exc, err = _interrupt_in_finalizer(Dropped, capsys)
    assert isinstance(exc, interrupts.Interrupted) and exc.signum == signal.SIGTERM, exc
    assert finalized == [True]  # the finalizer was not cut short
    assert "Exception ignored" not in err and "Traceback" not in err, err
    frames = [f.filename for f in __import__("traceback").extract_tb(exc.__traceback__)]
    assert frames[0] == __file__, frames  # raised here, in the code that dropped it


def test_signal_in_a_weakref_callback_is_raised_after_it(capsys):
    """A callback of ``weakref.ref`` from a file this module does not know: Python
    drops the exception as unraisable; the hook takes it back and it is raised again
    within milliseconds, without a word on stderr."""
    import weakref

    class Target:
        pass

    called = []

    def callback(ref):
        os.kill(os.getpid(), signal.SIGTERM)
        _spin(0.05)
        called.append(True)

    keep, hook = [], sys.unraisablehook

    def make():
        target = Target()
        keep.append(weakref.ref(target, callback))
        return target

    exc, err = _interrupt_in_finalizer(make, capsys)
    assert isinstance(exc, interrupts.Interrupted) and exc.signum == signal.SIGTERM, exc
    assert "Exception ignored" not in err and "Traceback" not in err, err
    assert called == [] and sys.unraisablehook is hook  # cut short there, hook put back
