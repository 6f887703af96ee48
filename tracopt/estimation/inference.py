"""What a fit's estimate means: intervals, the lack-of-fit test and the warnings.

:func:`infer` gathers, at the estimate of a :class:`~tracopt.estimation.fit.SoilFit`:

* the linearised (Wald) intervals (:mod:`~tracopt.estimation.intervals`), and the
  profile-likelihood intervals (:mod:`~tracopt.estimation.profile`) when asked for;
* the lack-of-fit test against the scatter of repeated runs and the test against a
  stated noise (:mod:`~tracopt.estimation.replicates`);
* the warnings of :mod:`~tracopt.estimation.diagnostics`: identifiability, bounds,
  lack of fit, physical consistency with the data, sinkage modes out of place;
* whether the parameters are identified: not when the information matrix is singular
  or ill-conditioned, an estimate sits on a bound, or a profile interval runs into a
  bound of the search box (the information then comes from the bounds, not the data).

References
----------
.. [1] G. A. F. Seber, C. J. Wild, *Nonlinear Regression*, Wiley, 1989.
.. [2] D. M. Bates, D. G. Watts, *Nonlinear Regression Analysis and Its Applications*,
   Wiley, 1988.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..numeric.loadbalance import LoadNotCarriedError
from .covariance import ILL_CONDITIONED
from .diagnostics import (
    at_bounds,
    bound_warnings,
    correlation_warnings,
    information_warnings,
    lack_of_fit_warnings,
    load_balance_warnings,
    load_warnings,
    near_bound_warnings,
    pull_warnings,
    sinkage_model_warnings,
    wide_interval_warnings,
)
from .intervals import WaldIntervals, wald_intervals
from .parameters import SPECS, physical_bounds
from .profile import ProfileInterval, profile_intervals
from .replicates import LackOfFit, lack_of_fit, pure_error, stated_noise_test
from .residuals import evaluate_model, smallest_roots


@dataclass(frozen=True)
class Inference:
    """Intervals, tests and warnings at a fit's estimate (module docstring).

    Attributes
    ----------
    method : str
        "profile" or "wald": the method of :attr:`interval`.
    interval : dict name -> (lo, hi)
    wald : WaldIntervals
    profile : dict name -> ProfileInterval, or None
    notes : dict name -> str
        Why an interval is missing, cut or open.
    lack_of_fit : LackOfFit
    stated : dict quantity -> (float, float)
        rms of residual / stated sigma, and the chi-square p-value, per quantity.
    identifiable : bool
    information_warnings, warnings : list of str
        Those of the information matrix (reported first), and all others.
    """

    method: str
    interval: dict
    wald: WaldIntervals
    profile: dict | None
    notes: dict
    lack_of_fit: LackOfFit
    stated: dict
    identifiable: bool
    information_warnings: list
    warnings: list


def infer(fit, method: str = "wald") -> Inference:
    """The :class:`Inference` of a :class:`~tracopt.estimation.fit.SoilFit` after its
    :meth:`~tracopt.estimation.fit.SoilFit.linearise` step."""
    st, best, at, cov = fit.setup, fit.best, fit.at_estimate, fit.cov
    z = best.z
    vals = st.values(z)
    r_min = float(np.min(st.radius))
    physical = {p: physical_bounds(p, vals, r_min) for p in st.parameters}
    bound = at_bounds(st, z)
    wald = wald_intervals(st.parameters, z, vals, cov, bound, physical)
    interval, notes = dict(wald.interval), dict(wald.notes)
    profile, warnings, open_ends = None, [], False
    if method == "profile":
        objective = float(at.residuals @ at.residuals)
        profile = profile_intervals(fit.nlp, best, fit.weights(), objective, cov.dof, cov.t,
                                    cov.standard_error)
        for p, pr in profile.items():
            warnings += _profile_notes(st, p, pr, interval, notes, fit.confidence)
            open_ends = open_ends or pr.open
        if any(pr.lower_objective for pr in profile.values()):
            warnings.append("the profile likelihood found a lower objective than the "
                            "estimate: the fit is not at its global minimum; try more starts")
    lof, stated = _tests(st, at, fit.noise, len(st.parameters))
    info = information_warnings(st.parameters, cov)
    warnings = (wide_interval_warnings(st, z, vals, interval, cov, fit.confidence)
                + warnings + correlation_warnings(st.parameters, cov)
                + bound_warnings(st, z, vals)
                + near_bound_warnings(st, z, vals, cov, fit.confidence)
                + _load_balance(st, best, vals)
                + lack_of_fit_warnings(lof, fit.noise.source, stated)
                + _consistency(st, at, fit.noise, z)
                + sinkage_model_warnings(st, vals))
    identifiable = (not cov.unidentifiable and cov.condition_number <= ILL_CONDITIONED
                    and not bound and not open_ends)
    return Inference(method, interval, wald, profile, notes, lof, stated, identifiable,
                     info, warnings)


def _profile_notes(st, p, pr: ProfileInterval, interval, notes, confidence) -> list:
    """Take the profile interval of ``p`` where it was computed; the warnings about it."""
    unit = SPECS[p].unit
    out = []
    lo, hi = pr.lower, pr.upper
    failed = [side for side, status in (("lower", pr.lower_status), ("upper", pr.upper_status))
              if status == "failed"]
    if failed:
        wl, wh = interval[p]
        lo = wl if pr.lower_status == "failed" else lo
        hi = wh if pr.upper_status == "failed" else hi
        notes[p] = (f"profile {' and '.join(failed)} end not computed (a constrained fit "
                    f"did not converge): the Wald end is given")
        out.append(f"{p}: the profile likelihood could not be computed for its "
                   f"{' and '.join(failed)} end; that end is the linearised one")
    opened = [(side, b) for side, status, b in (("below", pr.lower_status, st.bounds[p][0]),
                                                ("above", pr.upper_status, st.bounds[p][1]))
              if status == "bound"]
    if opened:
        text = ", ".join(f"{side} (search bound {b:g} {unit})" for side, b in opened)
        notes[p] = f"open: the data do not bound it {text}"
        out.append(f"{p}: the {100 * confidence:g} % profile interval [{lo:.4g}, {hi:.4g}] "
                   f"{unit} reaches its search bound {text}: the data do not determine "
                   f"it there")
    elif "physical" in (pr.lower_status, pr.upper_status) and not failed:
        notes[p] = "ends at a physical limit"
    interval[p] = (lo, hi)
    return out


def _tests(st, at, noise, k) -> tuple:
    """The lack-of-fit test and the tests against stated noise levels."""
    residuals, groups, weights, fit_weights, stated = {}, {}, {}, {}, {}
    for q in st.quantities:
        i = st.index[q]
        r = at.predictions[q].value[i] - st.measured[q][i]
        residuals[q], groups[q] = r, st.groups[i]
        if q in noise.per_row:
            weights[q] = 1.0 / noise.per_row[q][i]
        sd = noise.row_sigma(st, q)
        fit_weights[q] = 1.0 / sd
        dof_q = i.size - k * i.size / st.count
        wr = r / sd
        stated[q] = (float(np.sqrt(np.mean(wr ** 2))),
                     stated_noise_test(float(wr @ wr), dof_q) if dof_q > 0 else math.nan)
    reason = ("the rows are time samples of runs (a 'run' column): the test needs one row "
              "per run; average the runs first" if st.time_samples else "")
    return lack_of_fit(st.quantities, residuals, groups, k, weights, reason,
                       fit_weights), stated


def _load_balance(st, best, vals) -> list:
    """The NLP's load-balance sinkage against the smallest root of Fz = W."""
    if st.model != "load":
        return []
    try:
        smallest = smallest_roots(st, st.soil_with(vals))
    except LoadNotCarriedError:
        smallest = None
    return load_balance_warnings(st, best.y, smallest)


def _consistency(st, at, noise, z) -> list:
    """The fitted model against the data, physically: DP's sign, Fz at measured h."""
    out = []
    dp = st.observed["drawbar_pull"]
    i = st.index["drawbar_pull"]
    sigma = np.full(st.slip.size, np.nan)
    sigma[i] = noise.row_sigma(st, "drawbar_pull")
    ss, dof, _ = pure_error(dp[i], st.groups[i])
    if dof > 0 and ss > 0 and "drawbar_pull" not in noise.per_row:
        # the scatter of the repeated runs, which a misfit does not inflate as it does
        # a noise estimated from the residuals
        sigma[i] = np.sqrt(ss / dof)
    ok = np.isfinite(sigma)
    out += pull_warnings(st.slip[ok], st.groups[ok], dp[ok],
                         at.predictions["drawbar_pull"].value[ok], sigma[ok])
    h, w = st.observed["sinkage"], st.observed["load"]
    both = np.isfinite(h) & np.isfinite(w)
    if both.any() and "load" not in st.measured:
        if st.model == "measured":
            fz = at.predictions["load"].value
        else:
            hh = np.where(both, h, 0.5 * st.radius)
            fz = evaluate_model(st, z, sinkage=hh).predictions["load"].value
        out += load_warnings(w[both], fz[both])
    return out
