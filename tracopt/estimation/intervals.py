"""Estimates, standard errors and linearised (Wald) intervals in public units.

From the Gauss–Newton covariance of the fitting coordinates z
(:mod:`~tracopt.estimation.covariance`), with se_z the standard error of z and t the
Student quantile of the intervals [1, Sec. 5.1]:

* standard errors by the delta method, se = (d value / d z) se_z: value se_z for the
  log-scaled parameters, typical se_z for the linear ones;
* intervals computed in z, where the linearisation is better, and mapped back:
  exp(z -+ t se_z) for log-scaled parameters, (z -+ t se_z) typical for the others;
* the covariance in public units D Cov(z) D, D = diag(d value / d z);
* no interval for an estimate at a bound of its search box (the linearisation does
  not hold there; the profile likelihood of :mod:`~tracopt.estimation.profile` does);
* an interval never crosses a physical limit (:data:`~.parameters.PHYSICAL`: phi in
  (0, 90) deg, c >= 0, n(s) > 0, ...): it is cut there, and :attr:`WaldIntervals.notes`
  says so; exp() of a log-scale interval beyond the floating-point range is inf, not
  an error.

References
----------
.. [1] G. A. F. Seber, C. J. Wild, *Nonlinear Regression*, Wiley, 1989.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .covariance import Covariance
from .parameters import SPECS, dvalue_dz


@dataclass(frozen=True)
class WaldIntervals:
    """Linearised inference of the fitted parameters in public units.

    Attributes
    ----------
    estimate, standard_error : dict name -> float
        NaN standard error where the parameter is not identifiable.
    interval : dict name -> (lo, hi)
        (NaN, NaN) where the parameter is not identifiable or at a bound.
    covariance : ndarray (k, k)
        D Cov(z) D (module docstring).
    notes : dict name -> str
        Why an interval is missing or cut ("at-bound", "cut at the physical limit ...").
    """

    estimate: dict
    standard_error: dict
    interval: dict
    covariance: np.ndarray
    notes: dict = None


def _exp(x: float) -> float:
    """exp(x), inf beyond the floating-point range (math.exp raises OverflowError)."""
    return math.exp(x) if x < 709.0 else math.inf


def wald_intervals(parameters, z, values: dict, cov: Covariance, at_bound=(),
                   physical=None) -> WaldIntervals:
    """Estimates, delta-method standard errors and intervals at ``cov.t``.

    Parameters
    ----------
    parameters : tuple of str
    z : ndarray (k,)
        The estimate in fitting coordinates.
    values : dict
        Public values at z (:meth:`~tracopt.estimation.setup.FitSetup.values`).
    cov : Covariance
    at_bound : collection of str
        Parameters at a bound of their search box: no interval.
    physical : dict name -> (lo, hi), optional
        Physical limits (:func:`~tracopt.estimation.parameters.physical_bounds`) at
        which an interval is cut.

    Examples
    --------
    >>> import math, numpy as np
    >>> from tracopt.estimation.covariance import gauss_newton_covariance
    >>> J = np.array([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0], [0.0, 1.0]])  # d r_w / d z
    >>> cov = gauss_newton_covariance(J, [0.1, -0.1, 0.2, 0.0])
    >>> z = np.array([2.8, math.log(0.025)])
    >>> w = wald_intervals(("friction_angle", "shear_deformation_modulus"), z,
    ...                    {"friction_angle": 28.0, "shear_deformation_modulus": 0.025}, cov)
    >>> lo, hi = w.interval["shear_deformation_modulus"]
    >>> bool(np.isclose(math.sqrt(lo * hi), 0.025))  # symmetric in ln K
    True
    >>> bool(np.isclose(w.standard_error["friction_angle"], 10 * cov.standard_error[0]))
    True
    """
    est, se, ci, dv, notes = {}, {}, {}, [], {}
    physical = physical or {}
    for j, p in enumerate(parameters):
        sp = SPECS[p]
        x, s = values[p], cov.standard_error[j]
        d = dvalue_dz(p, x)
        dv.append(d)
        est[p], se[p] = x, float(d * s)
        if not np.isfinite(s):
            ci[p] = (math.nan, math.nan)
            notes[p] = "not identifiable"
            continue
        if p in at_bound:
            ci[p] = (math.nan, math.nan)
            notes[p] = "at a bound: no linearised interval"
            continue
        if sp.log:
            lo, hi = _exp(z[j] - cov.t * s), _exp(z[j] + cov.t * s)
        else:
            lo, hi = (z[j] - cov.t * s) * sp.typical, (z[j] + cov.t * s) * sp.typical
        plo, phi = physical.get(p, (-math.inf, math.inf))
        cut = [f"{side} {limit:g} {sp.unit}" for side, limit, hit in
               (("below at", plo, lo < plo), ("above at", phi, hi > phi)) if hit]
        if cut:
            notes[p] = f"cut at the physical limit ({', '.join(cut)})"
        ci[p] = (float(max(lo, plo)), float(min(hi, phi)))
    D = np.diag(dv)
    return WaldIntervals(est, se, ci, D @ cov.covariance @ D, notes)
