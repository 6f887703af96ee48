"""The error classes a user can act on.

Every error that is the user's to fix (a bad value, a file that cannot be read, a
wheel that has no tractive limit, a fit that did not converge) derives from
:class:`TracoptError`; the command line prints such an error as one line
``tracopt: error: ...`` and exits with status 2. Any other exception is a bug in
tracopt and keeps its traceback.

* :class:`InputError` (also a ``ValueError``): a value outside what is allowed; the
  message names the value and what is allowed, e.g. ``friction_angle must be in
  (0, 90) degrees, got 95``.
  Subclasses here: :class:`OutputError` (an output folder or file that cannot be
  written) and :class:`WorkLimitError` (a request beyond the work limit).
* :class:`SolverError` (also a ``RuntimeError``): a computation that could not give a
  trustworthy number (a solver status, a failed certificate); it carries ``.status``.

An interrupt (Ctrl-C, SIGTERM) is not an error: it is a ``KeyboardInterrupt``
(:class:`tracopt.common.interrupts.Interrupted`); the command line exits with status
128 + the signal's number. docs/errors.md has the whole picture.
"""

from __future__ import annotations


class TracoptError(Exception):
    """Base of the errors that are the user's to act on (see the module notes)."""


class InputError(TracoptError, ValueError):
    """A value that is not allowed; the message names it and what is allowed."""


class OutputError(InputError):
    """An output folder or file that cannot be written; the message names it and why."""


class WorkLimitError(InputError):
    """A request larger than the work limit; the message gives its size and how to raise
    the limit (:mod:`tracopt.common.work`)."""


class SolverError(TracoptError, RuntimeError):
    """A computation that gave no trustworthy result; ``.status`` says why."""

    def __init__(self, message: str, status: str = "solver-failed"):
        super().__init__(message)
        self.status = status
