"""Work limits: how big a request is, checked before anything is computed.

A request that would run for hours or allocate more memory than a machine has (a limit
surface over three 1000-point axes is 10^9 tractive limits and about 200 GB) is refused
at once with a :class:`tracopt.common.errors.WorkLimitError` that gives its size and
how to raise the limit. Sizes are counted in *points*, whose meaning depends on the
request (:data:`DEFAULT_MAX_POINTS`, documented in docs/errors.md):

==========  ==================================================  =========  ==============
request     points                                              default    cost per point
==========  ==================================================  =========  ==============
forces      states (sinkage x slip) of :func:`wheel_forces`     10^7       ~5 us, 200 B
sinkage     load-balance states (load x slip)                   10^6       ~50 us, 400 B
surface     tractive limits of a limit surface                  10^5       ~1 ms, 200 B
crit-load   critical loads of a grid of wheels                  10^5       ~0.5-15 ms
mpc         controllers x steps x (horizon + plant substeps)    10^6       ~10 us
design      design NLP solves: starts x (1 + Pareto points)     10^4       ~50 ms
fit         fit starts x data rows                              10^6       ~50 us
==========  ==================================================  =========  ==============

The limit is raised with ``--max-points N`` on the command line, ``max_points = N`` in
a ``[limits]`` table of a problem file, or the ``max_points=`` keyword of the API
(:func:`tracopt.wheel_forces`, :func:`tracopt.limit_surface`, :func:`tracopt.critical_load`).
"""

from __future__ import annotations

import math

from .errors import InputError, WorkLimitError

__all__ = ["BYTES_PER_POINT", "DEFAULT_MAX_POINTS", "HOW", "check_work", "max_points_value"]

#: The default limit of each request, in its points (see the module notes).
DEFAULT_MAX_POINTS = {"forces": 10**7, "sinkage": 10**6, "surface": 10**5, "mpc": 10**6,
                      "design": 10**4, "fit": 10**6, "critical-load": 10**5}

#: Memory a point needs (bytes; arrays in and out and the solver's temporaries).
BYTES_PER_POINT = {"forces": 200, "sinkage": 400, "surface": 200}

#: How to raise the limit, by where the request comes from.
HOW = {"api": "raise it with the max_points= keyword",
       "cli": "raise it with --max-points N",
       "file": "raise it with max_points = N in a [limits] table of the problem file, "
               "or with --max-points N (tracopt run, tracopt fit)"}

#: The unit of a point, by request.
_UNITS = {"forces": "states", "sinkage": "load-balance states", "surface": "tractive limits",
          "mpc": "controller-step-intervals", "design": "NLP solves", "fit": "start-rows"}


def max_points_value(value, name: str = "max_points") -> int | None:
    """``value`` as a work limit: None (the default) or an integer >= 1.

    A float with an integer value (``1e7`` in a TOML file) is accepted.

    Examples
    --------
    >>> max_points_value(1e7), max_points_value(None)
    (10000000, None)
    >>> max_points_value(0)
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: max_points must be an integer >= 1, got 0
    """
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{name} must be an integer >= 1, got {value!r}")
    if isinstance(value, float):
        if not (math.isfinite(value) and value == int(value)):
            raise InputError(f"{name} must be an integer >= 1, got {value!r}")
        value = int(value)
    if value < 1:
        raise InputError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def check_work(kind: str, points: int, max_points: int | None = None, *, what: str,
               how: str = "api") -> int:
    """Refuse a request of more than ``max_points`` points (default: the kind's default).

    Parameters
    ----------
    kind : str
        A key of :data:`DEFAULT_MAX_POINTS`.
    points : int
        The size of the request.
    max_points : int, optional
        The limit; None for the default of ``kind``.
    what : str
        The request in words, e.g. ``"a limit surface of 1000 x 1000 x 1000"``.
    how : str
        A key of :data:`HOW` (how the caller raises the limit), or the words themselves.

    Returns
    -------
    int
        The limit that was applied.

    Raises
    ------
    tracopt.common.errors.WorkLimitError
        With the size of the request (points and memory) and how to raise the limit.

    Examples
    --------
    >>> check_work("surface", 900, what="a limit surface of 30 x 30")
    100000
    >>> check_work("surface", 10**9, what="a limit surface of 1000 x 1000 x 1000")
    Traceback (most recent call last):
    ...
    tracopt.common.errors.WorkLimitError: a limit surface of 1000 x 1000 x 1000 is \
1,000,000,000 tractive limits (about 200 GB of memory), more than the work limit of \
100,000: raise it with the max_points= keyword
    """
    limit = DEFAULT_MAX_POINTS[kind] if max_points is None else max_points_value(max_points)
    points = int(points)
    if points > limit:
        memory = ""
        if kind in BYTES_PER_POINT:
            memory = f" (about {_bytes(points * BYTES_PER_POINT[kind])} of memory)"
        raise WorkLimitError(f"{what} is {points:,} {_UNITS.get(kind, 'points')}{memory}, "
                             f"more than the work limit of {limit:,}: {HOW.get(how, how)}")
    return limit


def _bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000.0
    return f"{n:.3g} PB"  # pragma: no cover
