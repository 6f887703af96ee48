"""Interrupts (Ctrl-C, SIGTERM, SIGHUP) that stop a run wherever they arrive.

What happens without this module (CasADi 3.8, IPOPT, measured with SIGINT sent 1–2 s
into ``tracopt report``), two ways in which a Ctrl-C is lost:

* CasADi's Python bindings let IPOPT poll for signals; a Ctrl-C during a solve raises
  ``KeyboardInterrupt`` inside IPOPT, where CasADi catches it, prints
  ``CasADi - WARNING("KeyboardInterruptException")`` and returns the status
  ``NonIpopt_Exception_Thrown`` (unified status ``SOLVER_RET_UNKNOWN``), as if the solve
  had merely failed: the run carries on with a failed result.
* While the model's expressions are built (SX arithmetic), CasADi's SWIG layer calls
  Python helpers of ``casadi.py`` to try argument conversions and treats any exception
  there as "this conversion does not apply": a ``KeyboardInterrupt`` raised in such a
  helper is swallowed without a word (1 run in 8 of the measurement).
* While a module is imported: an extension module's initialisation that calls Python
  (matplotlib's pybind11 modules) turns the exception into ``ImportError:
  initialization failed``, a traceback instead of an interrupt (seen once in 30 SIGTERMs
  sent about 1 s into ``tracopt run``).
* In a finalizer (a ``__del__`` method, a weakref callback such as the one of
  ``weakref.WeakKeyDictionary``, run whenever the last reference to an object goes):
  Python cannot raise there and prints ``Exception ignored in: ...`` with a traceback
  (seen once in CI, SIGTERM about 6 s into ``tracopt report``); the run stopped as it
  should, but with a traceback on stderr.

SIGTERM's default action kills the process at once, leaving temporary files behind.
(OSQP and ctypes calls keep the signal until they return, and Python raises it then;
CasADi ``Function`` calls outside IPOPT re-raise it.)

The remedy, used by :func:`tracopt.optim.solve`, the compiled evaluation
(:mod:`tracopt.numeric.engine`), the output folders (:mod:`tracopt.common.io`) and the
command line:

* a handler that *records* the signal and raises :class:`Interrupted` (a
  ``KeyboardInterrupt``) the first time, but never inside :func:`deferred` nor while a
  frame of ``casadi.py``, an import or a finalizer is on the stack: there it raises the
  signal at the next line of the code that called CasADi, imported or dropped the
  object (a trace function on that frame), with a 5 ms timer (``SIGALRM``) to try
  again as a fallback, so the exception is raised in tracopt's own code, where nothing
  swallows it; an :class:`Interrupted` that Python still reports as unraisable (a
  finalizer this module does not recognise) is taken back by the ``sys.unraisablehook``
  that :func:`handled` installs, without a word, and raised again 5 ms later;
* :func:`deferred`, around a call into C code that would swallow an exception: inside
  it the handler only records; when the call returns, a recorded signal is raised;
* :func:`check`, at the points where the run would commit something (before writing
  outputs): a recorded signal is raised again, also one that some library swallowed;
* :func:`handled`, for the command line: installs the handler for SIGINT, SIGTERM and
  SIGHUP for the duration of a command, so that a termination unwinds like an
  interrupt (``finally`` blocks remove temporary files) and the command exits with
  ``128 + signal number`` (:func:`exit_status`; 130 for Ctrl-C, 143 for SIGTERM).
  For the program itself (``handled(exiting=True)``) the signals are ignored once the
  command has returned, instead of getting their default action back: the output is
  whole by then and the exit status decided, and a SIGTERM in the last milliseconds
  (the interpreter's shutdown) used to kill the process with no status of its own.

Without :func:`handled` (the API in a user's program), :func:`deferred` installs the
recording handler for SIGINT for the duration of the call only, where Python's default
handler is in place and the call runs in the main thread; SIGTERM keeps its default.
"""

from __future__ import annotations

import _weakrefset
import os
import signal
import sys
import threading
import weakref
from contextlib import contextmanager

__all__ = ["Interrupted", "check", "deferred", "exit_status", "handled", "pending"]

#: The signals :func:`handled` turns into :class:`Interrupted` (where the platform has them).
SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                if hasattr(signal, name))

#: Seconds until a signal recorded inside CasADi is tried again (command line only).
RETRY = 0.005

_pending: int | None = None  # the first signal recorded
_raised = False              # whether the handler has raised it already
_depth = 0                   # nesting of deferred()
_installed = False           # handled() is active


class Interrupted(KeyboardInterrupt):
    """A signal that stops the run; ``.signum`` is the signal number.

    A ``KeyboardInterrupt``, so that everything that stops on Ctrl-C stops on it.
    """

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(_name(signum))


def _name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:  # pragma: no cover - a number without a name
        return f"signal {signum}"


def _handler(signum, frame):
    global _pending
    if _pending is None:
        _pending = signum
    _maybe_raise(frame)


def _retry(signum, frame):
    """SIGALRM after a signal recorded inside CasADi: raise it now if that is safe."""
    _maybe_raise(frame)


def _maybe_raise(frame) -> None:
    global _raised
    if _pending is None or _raised or _depth > 0:  # deferred() raises it on exit
        return
    if _unsafe(frame):
        if _installed:
            _raise_on_return(frame)
            if hasattr(signal, "setitimer"):
                signal.setitimer(signal.ITIMER_REAL, RETRY)
        return
    _raised = True
    raise Interrupted(_pending)


_previous_trace = None
_traced = None  # the frame whose next line raises the recorded signal


def _raise_on_return(frame) -> None:
    """Raise the recorded signal at the next line of the frame that called the
    outermost CasADi function or import on the stack.

    The frame gets a trace function (``frame.f_trace``; ``sys.settrace`` switches
    tracing on, returning None for every new frame); an exception raised by a trace
    function is raised in the traced frame, here the code that called CasADi.
    """
    global _previous_trace, _traced
    outer, walk = None, frame
    while walk is not None:
        if _unsafe(walk, walk=False):
            outer = walk.f_back
        walk = walk.f_back
    if outer is None or _traced is not None:
        return
    _previous_trace, _traced = sys.gettrace(), outer
    outer.f_trace = _trace
    outer.f_trace_lines = True
    sys.settrace(_no_trace)


def _no_trace(frame, event, arg):
    return None


def _trace(frame, event, arg):
    global _raised
    if frame is not _traced:
        return None
    _untrace()
    if _pending is not None and not _raised and _depth == 0:
        _raised = True
        raise Interrupted(_pending)
    return None


def _untrace() -> None:
    global _traced, _previous_trace
    if _traced is not None:
        _traced.f_trace = None
        _traced = None
        sys.settrace(_previous_trace)
        _previous_trace = None


#: Frames of Python's import machinery (an import is in progress).
_IMPORT = "<frozen importlib."

#: Files whose functions run as weakref callbacks (finalizers: nothing can be raised there).
_FINALIZERS = tuple(os.path.splitext(m.__file__)[0] for m in (weakref, _weakrefset)
                    if getattr(m, "__file__", None))


def _finalizer(code) -> bool:
    """Whether ``code`` runs where Python cannot raise (``__del__``, weakref callbacks)."""
    return code.co_name == "__del__" or (
        code.co_filename.startswith(_FINALIZERS)
        and os.path.splitext(code.co_filename)[0] in _FINALIZERS)


def _unsafe(frame, walk: bool = True) -> bool:
    """Whether a frame of the ``casadi`` package, of an import or of a finalizer is on
    the stack (only ``frame`` itself if not ``walk``): CasADi's SWIG layer may swallow
    an exception raised there, an extension module's initialisation turns it into an
    ImportError, and one raised in a finalizer is printed and dropped."""
    module = sys.modules.get("casadi")
    folder = os.path.dirname(getattr(module, "__file__", None) or "") if module else ""
    while frame is not None:
        name = frame.f_code.co_filename
        if (name.startswith(_IMPORT) or (folder and name.startswith(folder))
                or _finalizer(frame.f_code)):
            return True
        if not walk:
            return False
        frame = frame.f_back
    return False


def _unraisable(hook):
    """A ``sys.unraisablehook`` that takes back an :class:`Interrupted` Python dropped."""
    def unraisable(info):
        global _raised
        if isinstance(info.exc_value, Interrupted) and _pending is not None:
            _raised = False  # not delivered: raise it again, at a safe moment
            if hasattr(signal, "setitimer"):
                signal.setitimer(signal.ITIMER_REAL, RETRY)
            return
        hook(info)
    return unraisable


def _reset() -> None:
    global _pending, _raised
    _pending, _raised = None, False


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def pending() -> int | None:
    """The signal recorded since :func:`handled` began (None if none)."""
    return _pending


def check() -> None:
    """Raise :class:`Interrupted` if a signal was recorded (also one a library swallowed).

    Examples
    --------
    >>> check()  # nothing recorded: returns
    """
    global _raised
    if _pending is not None:
        _raised = True
        raise Interrupted(_pending)


@contextmanager
def deferred():
    """Hold signals during a call into C code; raise a recorded one when it returns.

    Inside, the handler records a signal without raising, so that the C library (IPOPT
    through CasADi, a compiled CasADi function) is never unwound by an exception it
    would catch; on a normal exit, a recorded signal is raised as :class:`Interrupted`.

    Examples
    --------
    >>> with deferred():
    ...     x = sum(range(10))
    >>> x
    45
    """
    global _depth
    temporary = None
    if (not _installed and _main_thread()
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
        temporary = signal.signal(signal.SIGINT, _handler)
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if temporary is not None:
            signal.signal(signal.SIGINT, temporary)
    if _depth == 0 and _pending is not None:
        signum = _pending
        if temporary is not None:  # the API without the command line: no state kept
            _reset()
        raise Interrupted(signum)


@contextmanager
def handled(signals=SIGNALS, exiting: bool = False):
    """Turn ``signals`` into :class:`Interrupted` for the duration (the command line).

    A signal that is ignored (``SIG_IGN``, e.g. SIGHUP under ``nohup``) stays ignored.
    The previous handlers are restored at the end, or, with ``exiting`` (the process
    exits right after), ``signals`` are ignored from then on: the work is done, and a
    signal during the interpreter's shutdown, where Python gives handlers back their
    default action, would kill the process. Outside the main thread this does nothing
    (Python delivers signals to the main thread only).
    """
    global _installed
    if not _main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in signals
                if signal.getsignal(s) is not signal.SIG_IGN}
    if hasattr(signal, "SIGALRM"):
        previous[signal.SIGALRM] = signal.signal(signal.SIGALRM, _retry)
    was, _installed = _installed, True
    hook = sys.unraisablehook
    sys.unraisablehook = _unraisable(hook)
    _reset()
    try:
        yield
    finally:
        sys.unraisablehook = hook
        if hasattr(signal, "setitimer"):
            signal.setitimer(signal.ITIMER_REAL, 0)
        _untrace()
        for s, h in previous.items():
            if exiting and s in signals:
                h = signal.SIG_IGN
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        _installed = was
        _reset()


def exit_status(exc: BaseException | None = None) -> int:
    """The exit status of a run stopped by ``exc``: 128 + its signal (130 for Ctrl-C).

    Examples
    --------
    >>> exit_status(Interrupted(signal.SIGTERM)), exit_status(KeyboardInterrupt())
    (143, 130)
    """
    signum = getattr(exc, "signum", None) or _pending or signal.SIGINT
    return 128 + int(signum)
