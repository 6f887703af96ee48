"""Chunks that fail: which exceptions fail a chunk, how it is named, the sweep's error.

A chunk fails (and is reported by name, the other chunks kept) on a
:class:`tracopt.common.errors.TracoptError`, a ``MemoryError`` or an ``OSError`` of its
task, or when the worker process running it dies (also when run alone). Any other
exception is a bug and propagates with its traceback.
"""

from __future__ import annotations

from pathlib import Path

from ..common.errors import SolverError, TracoptError

#: Exceptions of a task that fail its chunk (others are bugs and propagate).
CHUNK_ERRORS = (TracoptError, MemoryError, OSError)


class SweepError(SolverError):
    """Chunks of a sweep failed for good; ``.failed`` maps their names to the errors.

    The finished chunks are kept (in the output folder, if one was given): running the
    same sweep into the same folder again computes only the missing chunks.
    """

    def __init__(self, message: str, failed: dict):
        super().__init__(message, "sweep-failed")
        self.failed = dict(failed)


def failure_text(exc: BaseException) -> str:
    """One line naming an exception: ``Type: message``."""
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0]}" if msg else type(exc).__name__


def failed_message(what: str, failed: dict, out) -> str:
    """The message of a :class:`SweepError`: how many chunks failed, their names, why."""
    names = list(failed)
    first = failed[names[0]]
    where = (f"; the finished chunks are in {Path(out)}, rerun into it to compute only "
             f"the missing ones" if out is not None else "")
    return (f"{what}: {len(names)} chunk(s) failed: {', '.join(names[:10])}"
            f"{', ...' if len(names) > 10 else ''} ({names[0]}: {first}){where}")
