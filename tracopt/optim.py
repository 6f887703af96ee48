"""IPOPT written once: options, the rule for "converged", a checked solve, multi-start.

Every NLP of tracopt (tractive limits, c3*, wheel design, soil estimation, NMPC) is a
``casadi.nlpsol`` with IPOPT. What they share lives here:

* :func:`ipopt_options`: quiet, no exception on failure (the status is read instead),
  and the tolerances each use asks for;
* :data:`CONVERGED`: which IPOPT return statuses count as converged, by rule:

  - ``"strict"``: ``Solve_Succeeded`` only;
  - ``"acceptable"``: also ``Solved_To_Acceptable_Level`` (IPOPT's acceptable
    tolerances were met for ``acceptable_iter`` iterations).

  The rule of each use, and why:

  - tractive limits and c3* (:mod:`tracopt.limits`): ``"acceptable"``. IPOPT only has
    to land in the right basin; its point is then polished by Newton's method and the
    result certified on the accurate model, so a status never stands for accuracy.
  - wheel design (:mod:`tracopt.design`): ``"acceptable"``; every optimum is
    post-checked against the numeric model (load balance, limits) before it is
    reported.
  - soil estimation (:mod:`tracopt.estimation`): ``"acceptable"``; the estimate is a
    least-squares minimum whose covariance is computed at the returned point.
  - NMPC (:mod:`tracopt.mpc`): ``"acceptable"``; a step that fails is counted and its
    input replaced by the fallback torque.

* :func:`solve`: one call of a built solver, its status read and checked, the
  result as a :class:`Solution`; an interrupt (Ctrl-C, or SIGTERM under the command
  line) stops the program instead of becoming a failed status: the call runs under
  :func:`tracopt.common.interrupts.deferred`, so that the signal is held while IPOPT
  runs (CasADi would catch it inside IPOPT and return ``NonIpopt_Exception_Thrown``)
  and raised as ``KeyboardInterrupt`` when the call returns;
* :func:`multistart`: the same NLP from several starts, the best converged one kept;
* :func:`grid_maxima`: the local maxima of values on a grid (ends included), the
  starts of the multi-starts over slip.

References
----------
.. [1] A. Wächter, L. T. Biegler, "On the implementation of an interior-point filter
   line-search algorithm for large-scale nonlinear programming", Math. Program. 106,
   2006 (IPOPT; its return statuses are listed in its ``IpReturnCodes_inc.h``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Iterable

import casadi as ca
import numpy as np

from .common import interrupts

#: IPOPT return statuses that count as converged, per rule (see the module notes).
CONVERGED = {
    "strict": frozenset({"Solve_Succeeded"}),
    "acceptable": frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"}),
}

#: Statuses IPOPT returns when a user interrupt reached it through CasADi.
INTERRUPTED = frozenset({"User_Requested_Stop", "NonIpopt_Exception_Thrown"})

#: Options for a warm start from a previous primal-dual point (style.md: CasADi habits).
WARM_START = {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
              "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-6}


def ipopt_options(tol: float, *, constr_viol_tol: float | None = None,
                  max_iter: int | None = None, warm_start: bool = False,
                  **extra) -> dict:
    """Options of a tracopt IPOPT solver.

    Parameters
    ----------
    tol : float
        IPOPT's ``tol`` (scaled NLP error).
    constr_viol_tol : float, optional
        IPOPT's ``constr_viol_tol`` (absolute constraint violation).
    max_iter : int, optional
        Iteration cap (IPOPT's default 3000 if None).
    warm_start : bool
        Add :data:`WARM_START`.
    **extra
        Further IPOPT options without the ``ipopt.`` prefix (``acceptable_tol=1e-6``),
        or CasADi options with a ``casadi_`` prefix (``casadi_expand=True``).

    Returns
    -------
    dict
        Quiet (no banner, no iteration output, no timing) and ``error_on_fail``
        False: the caller reads the status (:func:`solve`).

    Examples
    --------
    >>> opts = ipopt_options(1e-10, max_iter=50)
    >>> opts["ipopt.tol"], opts["ipopt.max_iter"], opts["error_on_fail"]
    (1e-10, 50, False)
    """
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "error_on_fail": False, "ipopt.tol": float(tol)}
    if constr_viol_tol is not None:
        opts["ipopt.constr_viol_tol"] = float(constr_viol_tol)
    if max_iter is not None:
        opts["ipopt.max_iter"] = int(max_iter)
    if warm_start:
        opts.update(WARM_START)
    for key, value in extra.items():
        if key.startswith("casadi_"):
            opts[key[len("casadi_"):]] = value
        else:
            opts[f"ipopt.{key}"] = value
    return opts


def converged(status: str, rule: str = "acceptable") -> bool:
    """Whether an IPOPT return status counts as converged under ``rule``.

    Examples
    --------
    >>> converged("Solved_To_Acceptable_Level"), converged("Solved_To_Acceptable_Level", "strict")
    (True, False)
    >>> converged("Maximum_Iterations_Exceeded")
    False
    """
    try:
        return status in CONVERGED[rule]
    except KeyError:
        raise ValueError(f"rule must be one of {sorted(CONVERGED)}, got {rule!r}") from None


@dataclass(frozen=True)
class Solution:
    """One IPOPT solve: the primal-dual point, its status and statistics.

    Attributes
    ----------
    x, g, lam_x, lam_g, lam_p : ndarray
        Primal point, constraint values and multipliers (1-d).
    f : float
        Objective value.
    status : str
        IPOPT's return status.
    converged : bool
        ``status`` under the rule the solve was checked with (:data:`CONVERGED`).
    iterations : int
    time : float [s]
        Wall time of the call.
    """

    x: np.ndarray
    f: float
    g: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    lam_p: np.ndarray
    status: str
    converged: bool
    iterations: int
    time: float = field(default=0.0, compare=False)


def solve(solver: ca.Function, rule: str = "acceptable", **arguments) -> Solution:
    """Call a built IPOPT solver once and read its status.

    Parameters
    ----------
    solver : casadi.Function
        From ``casadi.nlpsol(..., "ipopt", ...)``.
    rule : str
        Key of :data:`CONVERGED`.
    **arguments
        ``x0``, ``p``, ``lbx``, ... as for the solver.

    Returns
    -------
    Solution

    Raises
    ------
    KeyboardInterrupt
        If a Ctrl-C (or, under the command line, SIGTERM) arrived during the call:
        held while IPOPT runs, raised when it returns
        (:func:`tracopt.common.interrupts.deferred`; CasADi would otherwise catch it
        inside the solver and return a failed status).

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym("x")
    >>> solver = ca.nlpsol("demo", "ipopt", {"x": x, "f": (x - 2) ** 2}, ipopt_options(1e-10))
    >>> sol = solve(solver, x0=0.0)
    >>> round(float(sol.x[0]), 6), sol.status, sol.converged
    (2.0, 'Solve_Succeeded', True)
    """
    t0 = time.perf_counter()
    try:
        with interrupts.deferred():  # a signal is held while IPOPT runs, raised after
            sol = solver(**arguments)
    except RuntimeError as exc:  # error_on_fail is off: only CasADi's own errors land here
        if "KeyboardInterrupt" in str(exc):
            raise KeyboardInterrupt from exc
        raise
    dt = time.perf_counter() - t0
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    if status in INTERRUPTED and _interrupted(stats):
        raise KeyboardInterrupt
    interrupts.check()  # one a library swallowed before this call
    vec = {k: np.asarray(sol[k], float).ravel() if k in sol else np.zeros(0)
           for k in ("x", "g", "lam_x", "lam_g", "lam_p")}
    return Solution(vec["x"], float(np.asarray(sol["f"]).ravel()[0]), vec["g"], vec["lam_x"],
                    vec["lam_g"], vec["lam_p"], status, converged(status, rule),
                    int(stats.get("iter_count", 0)), dt)


def _interrupted(stats: dict) -> bool:
    """CasADi marks a solve that a Ctrl-C stopped (SIGINT while in IPOPT)."""
    return bool(stats.get("unified_return_status") == "SOLVER_RET_USER_INTERRUPT"
                or "interrupt" in str(stats.get("return_status", "")).lower()
                or stats.get("return_status") == "User_Requested_Stop")


@dataclass(frozen=True)
class MultiStart:
    """The runs of a multi-start and the best converged one (None if none converged)."""

    best: object
    runs: tuple

    @property
    def converged(self) -> int:
        """Number of runs that converged."""
        return sum(bool(getattr(r, "converged", False)) for r in self.runs)


def multistart(run: Callable[[object], object], starts: Iterable,
               key: Callable[[object], float] = lambda r: r.f) -> MultiStart:
    """Run an NLP from every start and keep the converged run of least ``key``.

    Parameters
    ----------
    run : callable
        ``run(start) -> result`` with a boolean ``.converged`` (a :class:`Solution`
        or any object with that attribute).
    starts : iterable
    key : callable
        What is minimised over the converged runs (default the objective ``.f``).

    Returns
    -------
    MultiStart

    Examples
    --------
    >>> from types import SimpleNamespace as R
    >>> ms = multistart(lambda x0: R(f=(x0 - 2) ** 2, converged=x0 != 2), [0, 1, 2, 3])
    >>> ms.best.f, len(ms.runs), ms.converged
    (1, 4, 3)
    """
    runs = tuple(run(s) for s in starts)
    good = [r for r in runs if getattr(r, "converged", False)]
    return MultiStart(min(good, key=key) if good else None, runs)


def grid_maxima(values: np.ndarray, *, threshold: float | None = None) -> np.ndarray:
    """Indices of the local maxima of ``values`` along its last axis, ends included.

    A point is a local maximum if it is >= both neighbours (a missing neighbour at an
    end counts as -inf); with ``threshold``, only maxima >= it are kept.

    Parameters
    ----------
    values : ndarray, shape (..., K)
    threshold : float, optional

    Returns
    -------
    ndarray of bool, shape (..., K)

    Examples
    --------
    >>> grid_maxima(np.array([3.0, 1.0, 2.0, 2.0, 0.0]))
    array([ True, False,  True,  True, False])
    >>> grid_maxima(np.array([3.0, 1.0, 2.0, 0.0]), threshold=2.5)
    array([ True, False, False, False])
    """
    v = np.asarray(values, float)
    pad = np.full(v.shape[:-1] + (1,), -np.inf)
    ext = np.concatenate([pad, v, pad], axis=-1)
    peaks = (ext[..., 1:-1] >= ext[..., :-2]) & (ext[..., 1:-1] >= ext[..., 2:])
    if threshold is not None:
        peaks &= v >= threshold
    return peaks
