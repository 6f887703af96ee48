"""The warnings of a fit: what the data cannot identify and where an interval fails.

Each function returns a list of messages (empty when all is well):

* :func:`information_warnings`: a singular or ill-conditioned information matrix
  (thresholds of :mod:`~tracopt.estimation.covariance`);
* :func:`wide_interval_warnings`: intervals whose half-width exceeds half the estimate
  or a quarter of the bound range (log-scaled parameters: a factor 2 either way);
* :func:`correlation_warnings`: |correlation| above
  :data:`~tracopt.estimation.covariance.STRONG_CORRELATION`;
* :func:`bound_warnings`: estimates at their bounds, where the linearised interval
  [1] does not hold;
* :func:`load_balance_warnings`: the NLP's load-balance sinkage is not the smallest root
  of Fz(h) = W (Eqs. 1-2 of [2]) that the model uses elsewhere;
* :func:`near_bound_warnings`: estimates within their interval of a bound;
* :func:`lack_of_fit_warnings`: the residuals against the scatter of repeated runs
  (:mod:`~tracopt.estimation.replicates`) or the stated noise;
* :func:`pull_warnings`, :func:`load_warnings`: the fitted model contradicts the data
  physically (it cannot pull where the data pull; at the measured sinkage it does not
  carry the measured load);
* :func:`sinkage_model_warnings`: the slip–sinkage model (Eq. 9) on braking rows;
  sinkage exponents outside the model's accuracy domain.

References
----------
.. [1] G. A. F. Seber, C. J. Wild, *Nonlinear Regression*, Wiley, 1989.
.. [2] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012.
"""

from __future__ import annotations

import math

import numpy as np

from .covariance import ILL_CONDITIONED, STRONG_CORRELATION, Covariance
from .parameters import EXPONENT_DOMAIN, SPECS, UNITS
from .replicates import LACK_OF_FIT_ALPHA, RMS_FACTOR, LackOfFit
from .setup import FitSetup

#: Relative distance in z below which an estimate is at its bound.
AT_BOUND = 1e-6
#: Relative difference between the NLP's and the smallest-root sinkage that is reported.
OTHER_ROOT = 1e-6


def information_warnings(parameters, cov: Covariance) -> list:
    """A singular or ill-conditioned information matrix, naming what is unidentifiable.

    Examples
    --------
    >>> import numpy as np
    >>> from tracopt.estimation.covariance import gauss_newton_covariance
    >>> a = np.arange(1.0, 6.0)
    >>> information_warnings(("n", "k_phi"), gauss_newton_covariance(np.c_[a, a], a))
    ... # doctest: +ELLIPSIS
    ['singular information matrix: the data cannot identify n, k_phi (no standard error; ...']
    """
    bad = [parameters[i] for i in cov.unidentifiable]
    if bad:
        return [f"singular information matrix: the data cannot identify "
                f"{', '.join(bad)} (no standard error; try other slips, loads, "
                f"sinkages or fewer parameters)"]
    if cov.condition_number > ILL_CONDITIONED:
        return [f"ill-conditioned information matrix (condition number "
                f"{cov.condition_number:.3g}): intervals are unreliable"]
    return []


def wide_interval_warnings(setup: FitSetup, z, values: dict, interval: dict,
                           cov: Covariance, confidence: float) -> list:
    """Intervals too wide to be of use (module docstring), with their bounds.

    Examples
    --------
    >>> import math, numpy as np, tracopt
    >>> from tracopt.estimation.covariance import gauss_newton_covariance
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = tracopt.estimation.rig_data([0.1, 0.5, 0.9], [1.0, 2.0, 3.0],
    ...                                    sinkage=[0.02] * 3)
    >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                   "shear_deformation_modulus")
    >>> cov = gauss_newton_covariance([[1.0], [1.0], [1.0]], [1.0, -1.0, 0.5])  # se_z = 0.61
    >>> z = np.array([math.log(0.025)])
    >>> wide_interval_warnings(setup, z, {"shear_deformation_modulus": 0.025},
    ...                        {"shear_deformation_modulus": (0.002, 0.3)}, cov, 0.95)
    ... # doctest: +ELLIPSIS
    ['shear_deformation_modulus: wide 95 % interval [0.002, 0.3] m: the data identify it poorly']
    """
    out = []
    for j, p in enumerate(setup.parameters):
        sp, s = SPECS[p], cov.standard_error[j]
        if not np.isfinite(s):
            continue
        if sp.log:
            wide = cov.t * s > math.log(2.0)
        else:
            lo, hi = setup.bounds[p]
            half = cov.t * s * sp.typical
            wide = half > 0.5 * abs(values[p]) or half > 0.25 * (hi - lo)
        if wide:
            out.append(f"{p}: wide {100 * confidence:g} % interval [{interval[p][0]:.4g}, "
                       f"{interval[p][1]:.4g}] {sp.unit}: the data identify it poorly")
    return out


def correlation_warnings(parameters, cov: Covariance) -> list:
    """Pairs of estimates correlated beyond :data:`STRONG_CORRELATION`.

    Examples
    --------
    >>> import numpy as np
    >>> from tracopt.estimation.covariance import gauss_newton_covariance
    >>> a = np.arange(1.0, 7.0)
    >>> J = np.c_[a, a + 1e-3 * np.cos(a)]
    >>> correlation_warnings(("n", "k_phi"), gauss_newton_covariance(J, np.cos(a)))
    ... # doctest: +ELLIPSIS
    ['n and k_phi are strongly correlated (-1.0000): the data constrain a combination of them']
    """
    out = []
    for i in range(len(parameters)):
        for j in range(i + 1, len(parameters)):
            c = cov.correlation[i, j]
            if np.isfinite(c) and abs(c) > STRONG_CORRELATION:
                out.append(f"{parameters[i]} and {parameters[j]} are strongly correlated "
                           f"({c:+.4f}): the data constrain a combination of them")
    return out


def at_bounds(setup: FitSetup, z) -> tuple:
    """The fitted parameters within :data:`AT_BOUND` (relative, in z) of a bound.

    Examples
    --------
    >>> import numpy as np, tracopt
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = tracopt.estimation.rig_data([0.1, 0.5], [1.0, 2.0], sinkage=[0.02] * 2)
    >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                   "friction_angle", bounds={"friction_angle": (20.0, 40.0)})
    >>> at_bounds(setup, np.array([4.0])), at_bounds(setup, np.array([3.0]))
    (('friction_angle',), ())
    """
    out = []
    for j, p in enumerate(setup.parameters):
        d = min(abs(z[j] - setup.z_lower[j]), abs(z[j] - setup.z_upper[j]))
        if d <= AT_BOUND * max(1.0, abs(z[j])):
            out.append(p)
    return tuple(out)


def bound_warnings(setup: FitSetup, z, values: dict) -> list:
    """Estimates within :data:`AT_BOUND` (relative, in z) of a bound.

    Examples
    --------
    >>> import numpy as np, tracopt
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = tracopt.estimation.rig_data([0.1, 0.5], [1.0, 2.0], sinkage=[0.02] * 2)
    >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                   "friction_angle", bounds={"friction_angle": (20.0, 40.0)})
    >>> bound_warnings(setup, np.array([4.0]), {"friction_angle": 40.0})  # doctest: +ELLIPSIS
    ['friction_angle = 40 deg is at its bound (20.0, 40.0): the bound, not the data, ...']
    """
    return [f"{p} = {values[p]:.6g} {SPECS[p].unit} is at its bound {setup.bounds[p]}: "
            f"the bound, not the data, sets it (no linearised interval; the fit is not "
            f"identified)" for p in at_bounds(setup, z)]


def near_bound_warnings(setup: FitSetup, z, values: dict, cov: Covariance,
                        confidence: float) -> list:
    """Estimates, not at a bound, whose linearised interval reaches a bound of the
    search box: the bound cuts the interval, which the data do not."""
    out = []
    at = set(at_bounds(setup, z))
    for j, p in enumerate(setup.parameters):
        s = cov.standard_error[j]
        if p in at or not np.isfinite(s):
            continue
        for bound, zb in zip(setup.bounds[p], (setup.z_lower[j], setup.z_upper[j])):
            if abs(z[j] - zb) < cov.t * s:
                out.append(f"{p} = {values[p]:.6g} {SPECS[p].unit} is near its bound "
                           f"{bound:g}: the bound lies inside its {100 * confidence:g} % "
                           f"linearised interval")
    return out


def lack_of_fit_warnings(lof: LackOfFit, noise_source: dict, stated: dict) -> list:
    """The model does not describe the data within their noise.

    Parameters
    ----------
    lof : LackOfFit
        The test against the repeated runs.
    noise_source : dict quantity -> str
        Where each noise level came from (:class:`~tracopt.estimation.weights.Noise`).
    stated : dict quantity -> (rms of the weighted residuals, p-value)
        Against the stated noise (given or per row) of each quantity that has one;
        (NaN, NaN) where there is none.
    """
    out = []
    if lof.available and lof.p_value < LACK_OF_FIT_ALPHA:
        out.append(f"lack of fit: the residuals exceed the scatter of the repeated runs "
                   f"(F = {lof.f:.3g} on {lof.dof_lof:g} and {lof.dof_pe:g} dof, p = "
                   f"{lof.p_value:.2g}): the model does not describe the data, and its "
                   f"intervals describe the misfit, not the soil")
    for q in lof.quantities:
        if np.isfinite(q.ratio) and q.ratio > RMS_FACTOR:
            scale, unit = (1e3, "mm") if q.quantity == "sinkage" else (1.0, UNITS[q.quantity])
            out.append(f"{q.quantity}: the residual rms {scale * q.rms:.3g} {unit} is "
                       f"{q.ratio:.3g} times the scatter of the repeated runs "
                       f"({scale * q.scatter:.3g} {unit}, {q.scatter_dof} dof)")
    for q, (ratio, p) in stated.items():
        if noise_source.get(q) not in ("given", "per-row") or not np.isfinite(ratio):
            continue
        if ratio > RMS_FACTOR or (np.isfinite(p) and p < LACK_OF_FIT_ALPHA):
            out.append(f"{q}: the residuals are {ratio:.3g} times the stated noise (rms of "
                       f"residual / sigma; chi-square p = {p:.2g}): the model or the "
                       f"stated noise is wrong")
    return out


def pull_warnings(slip, groups, measured, predicted, sigma) -> list:
    """The model has the opposite sign of DP where the data's DP is clearly not zero.

    Parameters
    ----------
    slip, groups : ndarray (M,)
        Slip and replicate group of the rows.
    measured, predicted : ndarray (M,) [N]
        Measured (NaN: not measured) and predicted DP.
    sigma : ndarray (M,) [N]
        Noise of each row's DP (for the mean of a group: sigma / sqrt(n)).

    Examples
    --------
    >>> s = np.array([0.3, 0.3, 0.6, 0.6])
    >>> pull_warnings(s, np.array([0, 0, 1, 1]), np.array([1.0, 1.2, 2.0, 2.2]),
    ...               np.array([-0.5, -0.5, -0.3, -0.3]), np.full(4, 0.1))
    ['the fitted model cannot pull where the data pull: DP <= 0 predicted at s = 0.3, 0.6, where the measured DP is +1.1, +2.1 N']
    """
    pulls, pushes = [], []
    for g in np.unique(groups):
        sel = (groups == g) & np.isfinite(measured)
        if not sel.any():
            continue
        mean = float(np.mean(measured[sel]))
        se = float(np.sqrt(np.mean(sigma[sel] ** 2) / sel.sum()))
        pred = float(np.mean(predicted[sel]))
        if mean > 3 * se and pred <= 0:
            pulls.append((float(np.mean(slip[sel])), mean))
        elif mean < -3 * se and pred >= 0:
            pushes.append((float(np.mean(slip[sel])), mean))
    out = []
    if pulls:
        out.append("the fitted model cannot pull where the data pull: DP <= 0 predicted at "
                   f"s = {', '.join(f'{x:.3g}' for x, _ in pulls)}, where the measured DP "
                   f"is {', '.join(f'{y:+.3g}' for _, y in pulls)} N")
    if pushes:
        out.append("the fitted model pulls where the data do not: DP >= 0 predicted at "
                   f"s = {', '.join(f'{x:.3g}' for x, _ in pushes)}, where the measured DP "
                   f"is {', '.join(f'{y:+.3g}' for _, y in pushes)} N")
    return out


#: Median relative deviation of Fz at the measured sinkage from the load beyond which
#: the fitted soil is reported as inconsistent with the measured sinkage and load.
LOAD_DEVIATION = 0.25


def load_warnings(load, fz_at_measured_sinkage) -> list:
    """At the measured sinkage the fitted soil carries a load far from the measured one.

    Examples
    --------
    >>> load_warnings(np.full(3, 20.0), np.array([35.0, 40.0, 31.0]))  # doctest: +ELLIPSIS
    ['at the measured sinkage the fitted soil carries Fz = 31 .. 40 N where the load is 20 N ...']
    """
    w = np.asarray(load, dtype=float)
    fz = np.asarray(fz_at_measured_sinkage, dtype=float)
    ok = np.isfinite(w) & np.isfinite(fz)
    if not ok.any():
        return []
    dev = float(np.median(np.abs(fz[ok] / w[ok] - 1.0)))
    if dev <= LOAD_DEVIATION:
        return []
    lo, hi = np.min(w[ok]), np.max(w[ok])
    loads = f"{lo:.4g} N" if hi - lo <= 1e-9 * hi else f"{lo:.4g} .. {hi:.4g} N"
    return [f"at the measured sinkage the fitted soil carries Fz = {np.min(fz[ok]):.3g} .. "
            f"{np.max(fz[ok]):.3g} N where the load is {loads} (median deviation "
            f"{100 * dev:.0f} %): the fitted soil is not consistent with the measured "
            f"sinkage and load"]


def sinkage_model_warnings(setup: FitSetup, values: dict) -> list:
    """Sinkage modes applied where they do not hold, and exponents outside the domain
    where the model's accuracy is established.

    Examples
    --------
    >>> import tracopt
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = tracopt.estimation.rig_data([-0.5, 0.1, 0.5], [-9.0, -1.0, 2.0],
    ...                                    sinkage=[0.03, 0.01, 0.02])
    >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                   "friction_angle", sinkage="slip-sinkage")
    >>> sinkage_model_warnings(setup, setup.start)  # doctest: +ELLIPSIS
    ["the slip-sinkage model (Eq. 9, h = h0 + c3 s with c3 >= 0) is fitted to 1 braking ..."]
    """
    out = []
    braking = int(np.sum(setup.slip < 0))
    if setup.model == "slip-sinkage" and braking:
        out.append(f"the slip-sinkage model (Eq. 9, h = h0 + c3 s with c3 >= 0) is fitted to "
                   f"{braking} braking row(s): it makes the sinkage shrink as the wheel "
                   f"skids, where real wheels sink deeper; use sinkage='load' or "
                   f"'measured' for braking rows, or fit driving rows only")
    n = values["n"]
    ends = (n + values["n_slip_braking"], n, n + values["n_slip_driving"])
    lo, hi = EXPONENT_DOMAIN
    if min(ends) < lo or max(ends) > hi:
        out.append(f"the sinkage exponent n(s) spans {min(ends):.3g} .. {max(ends):.3g} over "
                   f"the slips -1..1, outside [{lo:g}, {hi:g}] where the model's accuracy "
                   f"(1e-9) is established")
    return out


def load_balance_warnings(setup: FitSetup, y, sinkage) -> list:
    """The NLP's h = r y differs from the smallest root ``sinkage`` [m] of Fz = W.

    Examples
    --------
    >>> import numpy as np, tracopt
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = tracopt.estimation.rig_data([0.1, 0.5], [1.0, 2.0], load=[40.0, 40.0])
    >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                   "friction_angle", sinkage="load")
    >>> load_balance_warnings(setup, np.array([0.2, 0.2]), np.array([0.02, 0.01]))
    ... # doctest: +ELLIPSIS
    ["the NLP's load-balance sinkage differs from the smallest root of Fz = W by up to 1 ..."]
    """
    if setup.model != "load":
        return []
    if sinkage is None:
        return ["the numeric load balance (tracopt.sinkage_for_load) reports the load as "
                "not carried at some row although the fit found a sinkage with Fz = W "
                "there (Fz not monotonic in h); whether that is the smallest root was not "
                "checked"]
    dev = np.max(np.abs(np.asarray(y) * setup.radius - sinkage) / sinkage)
    if dev > OTHER_ROOT:
        return [f"the NLP's load-balance sinkage differs from the smallest root of "
                f"Fz = W by up to {dev:.2g} (relative): another root was found"]
    return []
