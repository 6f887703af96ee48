"""Profile-likelihood intervals of the fitted parameters.

The linearised (Wald) interval of :mod:`~tracopt.estimation.intervals` assumes the
objective is quadratic in the parameter over the whole interval. The profile interval
does not: for parameter j, the weighted residual sum of squares is minimised over all
the other parameters with z_j held fixed (the fit's own NLP with a fixed variable),

    S_j(z_j) = min_{z : z_j fixed} S(z),

and the interval is where the profile t statistic [1, Sec. 6.1] stays within the
Student quantile,

    tau(z_j) = sign(z_j - z_j^) sqrt((S_j(z_j) - S^) / s^2),   |tau| <= t_(dof, (1+c)/2),

s^2 = S^ / (m - k). Each end is bracketed by steps outward from the estimate
(starting at the Wald half-width, doubling), then found by the Illinois method to a
thousandth of the bracket. Where the profile stays below the quantile up to a bound of
the search box, the end is that bound and the data do not determine it: ``"bound"``
(or ``"physical"`` where the box bound is a physical limit, e.g. c = 0, which is then
a valid end). The profile is computed in the fitting coordinates; intervals of the
log-scaled parameters are mapped back by exp.

References
----------
.. [1] D. M. Bates, D. G. Watts, *Nonlinear Regression Analysis and Its Applications*,
   Wiley, 1988, Sec. 6.1 (profile t).
.. [2] A. Raue et al., "Structural and practical identifiability analysis of partially
   observed dynamical models by exploiting the profile likelihood", Bioinformatics
   25(15), 2009 (a profile that does not rise above the threshold: practically
   non-identifiable).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .nlp import LeastSquaresNLP, Run
from .parameters import N_MIN, from_z, physical_bounds
from .residuals import weighted_residuals

#: Most evaluations of the profile on one side of an estimate.
MAX_EVALUATIONS = 24
#: Relative width of the final bracket of an interval end (in z).
END_TOLERANCE = 1e-3
#: Statuses of an interval end.
END_STATUSES = ("ok", "bound", "physical", "failed")


@dataclass(frozen=True)
class ProfileInterval:
    """The profile-likelihood interval of one parameter (public units).

    Attributes
    ----------
    lower, upper : float
        The ends (NaN where the profile could not be computed).
    lower_status, upper_status : str
        "ok" (the profile crosses the quantile), "bound" (it does not within the search
        box: the data do not bound the parameter on that side), "physical" (the box
        ends at a physical limit, which ends the interval), "failed" (a constrained fit
        of the profile did not converge).
    evaluations : int
        Constrained fits solved.
    lower_objective : bool
        A constrained fit reached a lower objective than the estimate (the estimate
        is not the global minimum).
    """

    lower: float
    upper: float
    lower_status: str
    upper_status: str
    evaluations: int
    lower_objective: bool = False

    @property
    def open(self) -> bool:
        """Whether an end is set by the search box rather than by the data."""
        return "bound" in (self.lower_status, self.upper_status)


def profile_intervals(nlp: LeastSquaresNLP, best: Run, weights, objective: float,
                      dof: int, t: float, se_z) -> dict:
    """Profile-likelihood intervals of every fitted parameter (module docstring).

    Parameters
    ----------
    nlp : LeastSquaresNLP
        The fit's NLP (its :attr:`~LeastSquaresNLP.fixed` is restored afterwards).
    best : Run
        The estimate.
    weights : ndarray
        The NLP's weights at the estimate.
    objective : float
        S^, the weighted residual sum of squares at the estimate.
    dof : int
        m - k.
    t : float
        The Student quantile of the intervals.
    se_z : ndarray (k,)
        Wald standard errors in z (the first step; NaN: a tenth of the box).

    Returns
    -------
    dict name -> ProfileInterval
    """
    setup = nlp.setup
    s2 = objective / dof if dof > 0 else math.nan
    out = {}
    try:
        for j, p in enumerate(setup.parameters):
            ends, count, lower = [], 0, False
            for side in (-1, +1):
                end, status, n, low = _one_side(nlp, best, weights, objective, s2, t, j, side,
                                                float(se_z[j]))
                ends.append((end, status))
                count += n
                lower = lower or low
            (lo, lo_st), (hi, hi_st) = ends
            out[p] = ProfileInterval(_value(p, lo), _value(p, hi), lo_st, hi_st, count, lower)
    finally:
        nlp.fixed = {}
    return out


def _value(p: str, z: float) -> float:
    if not math.isfinite(z):
        return math.nan
    return from_z(p, z) if z < 709.0 else math.inf


def _one_side(nlp, best, weights, objective, s2, t, j, side, se_z):
    """(z end, status, evaluations, lower objective found) on one side of z_j^."""
    setup = nlp.setup
    z_hat = float(best.z[j])
    bound = float(setup.z_upper[j] if side > 0 else setup.z_lower[j])
    status_at_bound = _bound_status(setup, j, side)
    p = setup.parameters[j]
    if side < 0 and p.startswith("n_slip_") and "n" not in setup.parameters:
        floor = N_MIN - setup.start["n"]  # n(+-1) >= N_MIN, a constraint of the NLP
        if floor > bound:
            bound, status_at_bound = floor, "physical"
    room = abs(bound - z_hat)
    if not math.isfinite(s2) or s2 <= 0:
        return math.nan, "failed", 0, False
    target = t * t * s2
    if room <= 1e-12 * max(1.0, abs(z_hat)):
        return bound, status_at_bound, 0, False
    step = t * se_z if math.isfinite(se_z) and se_z > 0 else 0.1 * room
    step = min(step, room)
    evals, lower = 0, False
    warm = best
    prev_z, prev_d = z_hat, -target
    while evals < MAX_EVALUATIONS:
        z_try = z_hat + side * step
        if side * (z_try - bound) > 0:
            z_try = bound
        d, run = _excess(nlp, warm, best, weights, objective, target, j, z_try)
        evals += 1
        if run is None:
            return math.nan, "failed", evals, lower
        lower = lower or d < -target - 1e-6 * max(objective, 1e-300)
        warm = run
        if d > 0:
            break
        prev_z, prev_d = z_try, d
        if z_try == bound:
            return bound, status_at_bound, evals, lower
        step *= 2.0
    else:
        return math.nan, "failed", evals, lower
    # Illinois (regula falsi with halving) on d(z) = S_j(z) - S^ - t^2 s^2 in [prev, try]
    a, fa, b, fb = prev_z, prev_d, z_try, d
    width0 = abs(b - a)
    last = 0
    while evals < MAX_EVALUATIONS and abs(b - a) > END_TOLERANCE * width0:
        c = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not min(a, b) < c < max(a, b):
            c = 0.5 * (a + b)
        fc, run = _excess(nlp, warm, best, weights, objective, target, j, c)
        evals += 1
        if run is None:
            return math.nan, "failed", evals, lower
        warm = run
        if fc > 0:
            b, fb = c, fc
            if last == +1:
                fa *= 0.5
            last = +1
        else:
            a, fa = c, fc
            if last == -1:
                fb *= 0.5
            last = -1
        if abs(fc) <= 1e-3 * target:
            return c, "ok", evals, lower
    return b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b), "ok", evals, lower


def _excess(nlp, warm, best, weights, objective, target, j, zj):
    """S_j(zj) - S^ - t^2 s^2 and the constrained run (None if no start converged)."""
    setup = nlp.setup
    if len(setup.parameters) == 1 and setup.model != "load":  # nothing left to fit
        z = np.array([zj])
        try:
            res = weighted_residuals(setup, z, _Sigma(setup, weights)).residuals
        except (ValueError, ArithmeticError):
            return math.nan, None
        s_j = float(res @ res)
        if not math.isfinite(s_j):
            return math.nan, None
        return s_j - objective - target, Run(z, best.y, 0.5 * s_j, "Evaluated", True, 0)
    nlp.fixed = {j: zj}
    for start in (warm, best):
        z0 = np.array(start.z, dtype=float)
        z0[j] = zj
        run = nlp.solve(z0, weights, start.y if setup.model == "load" else None)
        if run.converged and np.isfinite(run.f):
            return 2.0 * run.f - objective - target, run
    return math.nan, None


class _Sigma:
    """The weights of the NLP as the per-value sigma :func:`weighted_residuals` takes."""

    def __init__(self, setup, weights):
        self._setup, self._w, pos = setup, np.asarray(weights, dtype=float), 0
        self._slices = {}
        for q in setup.quantities:
            n = setup.index[q].size
            self._slices[q] = slice(pos, pos + n)
            pos += n

    def row_sigma(self, setup, q):
        return 1.0 / self._w[self._slices[q]]


def _bound_status(setup, j, side) -> str:
    """"physical" if the search box of parameter j ends at a physical limit on this
    side, else "bound"."""
    p = setup.parameters[j]
    lo, hi = setup.bounds[p]
    plo, phi = physical_bounds(p, setup.start, float(np.min(setup.radius)))
    limit, box = (phi, hi) if side > 0 else (plo, lo)
    return "physical" if math.isfinite(limit) and abs(box - limit) <= 1e-12 * max(1.0, abs(limit)) \
        else "bound"
