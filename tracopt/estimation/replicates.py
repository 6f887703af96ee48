"""Repeated runs: replicate groups, their pure error, and the lack-of-fit test.

Rows of a fit are *replicates* when they repeat one experiment: the same slip (within
a tolerance, as :func:`~tracopt.estimation.analysis.average_runs` groups them), the
same wheel (radius, width) and the same load. Their scatter about the group mean is
the *pure error*, a measure of the noise that no model of the experiment's inputs can
remove. The residual sum of squares of a fit splits into

    RSS = SS_pe + SS_lof,   SS_pe = sum_g sum_(i in g) (r_i - mean_g r)^2,

with dof_pe = sum_g (n_g - 1) and dof_lof = G - k (G groups, k parameters). If the
model describes the data, F = (SS_lof / dof_lof) / (SS_pe / dof_pe) follows the F
distribution with (dof_lof, dof_pe) degrees of freedom [1, Sec. 9.3], [2, Sec. 3.4];
a small p-value says the model does not describe the data within their scatter.

The decomposition is made on the residuals, not the data: where the model gives the
same prediction to every row of a group (load-balance and slip-sinkage sinkage) the
two are the same; with the measured sinkage as an input, the predictions of one group
differ with the measured h, and the residuals remove that part of the scatter.

Several quantities (DP, T, h, Fz - W) are combined with the weights of the fit
(1 / sigma_i), the same in the numerator and the denominator, so that the combined F is
a ratio of two independent weighted sums of squares whatever the sigma_i, exactly F
distributed when the sigma_i are right up to one common factor. The per-quantity
tests are unweighted (rows with per-row standard deviations weighted by them); the
degrees of freedom of the k shared parameters are shared out over the quantities in
proportion to their groups there (an approximation; the combined test is exact in that
respect).

References
----------
.. [1] G. A. F. Seber, C. J. Wild, *Nonlinear Regression*, Wiley, 1989, Sec. 9.3.
.. [2] N. R. Draper, H. Smith, *Applied Regression Analysis*, 3rd ed., Wiley, 1998,
   Sec. 2.1 (pure error and lack of fit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .stats import chi2_sf, f_sf

#: Significance level below which a lack of fit is reported.
LACK_OF_FIT_ALPHA = 0.01
#: Residual rms over the replicate scatter (or the stated noise) beyond which the
#: residuals are reported as too large for the data's noise.
RMS_FACTOR = 2.0


def replicate_groups(slip, keys=(), tolerance: float = 0.005) -> np.ndarray:
    """Replicate group label of each row: equal ``keys``, slips within ``tolerance``.

    Within rows of equal keys, the slips are sorted and a new group starts where the
    gap to the previous slip exceeds ``tolerance`` (as in
    :func:`~tracopt.estimation.analysis.average_runs`).

    Parameters
    ----------
    slip : array_like (M,)
    keys : sequence of array_like (M,)
        Other inputs that must be equal (radius, width, load); NaN equals NaN.
    tolerance : float

    Returns
    -------
    ndarray of int (M,)
        Labels 0, 1, ... in order of first appearance.

    Examples
    --------
    >>> replicate_groups([0.1, 0.102, 0.5, 0.1], [[40, 40, 40, 60]]).tolist()
    [0, 0, 1, 2]
    """
    s = np.asarray(slip, dtype=float)
    cols = [np.asarray(k, dtype=float) for k in keys]
    key = [tuple("nan" if math.isnan(c[i]) else float(c[i]) for c in cols)
           for i in range(s.size)]
    raw = np.full(s.size, -1)
    label = 0
    for k in dict.fromkeys(key):
        idx = np.array([i for i in range(s.size) if key[i] == k])
        order = idx[np.argsort(s[idx], kind="stable")]
        gaps = np.r_[True, np.diff(s[order]) > tolerance]
        for part in np.split(order, np.flatnonzero(gaps)[1:]):
            raw[part] = label
            label += 1
    first = {g: i for i, g in reversed(list(enumerate(raw)))}  # relabel by first row
    order = sorted(first, key=first.get)
    relabel = {g: j for j, g in enumerate(order)}
    return np.array([relabel[g] for g in raw], dtype=int)


@dataclass(frozen=True)
class QuantityFit:
    """How one quantity's residuals compare with its noise.

    Attributes
    ----------
    quantity : str
    rms : float
        Root mean square of the residuals [unit of the quantity].
    scatter : float
        Pure-error standard deviation of the repeated runs [unit] (NaN without
        replicates).
    scatter_dof : int
        Its degrees of freedom, sum over groups of (n_g - 1).
    groups : int
        Groups (distinct experiments) with a value of this quantity.
    ratio : float
        rms / scatter (NaN without replicates).
    f, dof_lof, p_value : float
        The lack-of-fit F ratio, its numerator degrees of freedom and P(F > f) (NaN
        where there are no replicates or no degrees of freedom left).
    """

    quantity: str
    rms: float
    scatter: float
    scatter_dof: int
    groups: int
    ratio: float
    f: float
    dof_lof: float
    p_value: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class LackOfFit:
    """The lack-of-fit test of a fit against the pure error of its repeated runs.

    Attributes
    ----------
    available : bool
        Whether some quantity has replicates and degrees of freedom are left.
    f, dof_lof, dof_pe, p_value : float
        The combined test (module docstring); NaN when not available.
    quantities : tuple of QuantityFit
    reason : str
        Why the test is not available (empty when it is).
    """

    available: bool
    f: float
    dof_lof: float
    dof_pe: float
    p_value: float
    quantities: tuple
    reason: str = ""

    def of(self, quantity: str) -> QuantityFit | None:
        """The :class:`QuantityFit` of ``quantity`` (None if it is not a residual)."""
        return next((q for q in self.quantities if q.quantity == quantity), None)

    def as_dict(self) -> dict:
        return {"available": self.available, "f": self.f, "dof_lof": self.dof_lof,
                "dof_pe": self.dof_pe, "p_value": self.p_value, "reason": self.reason,
                "quantities": {q.quantity: q.as_dict() for q in self.quantities}}


def pure_error(residuals, groups, weights=None) -> tuple[float, int, int]:
    """(SS_pe, dof_pe, G) of ``residuals`` in replicate ``groups`` (weighted by
    ``weights`` = 1 / standard deviation, if given).

    Examples
    --------
    >>> pure_error([1.0, 3.0, 5.0, 0.0], [0, 0, 0, 1])  # (1-3)^2 + 0 + (5-3)^2
    (8.0, 2, 2)
    """
    r = np.asarray(residuals, dtype=float)
    g = np.asarray(groups)
    w = np.ones_like(r) if weights is None else np.asarray(weights, dtype=float)
    ss, dof = 0.0, 0
    labels = np.unique(g)
    for lab in labels:
        sel = g == lab
        if sel.sum() < 2:
            continue
        ww = w[sel] ** 2
        mean = float((ww * r[sel]).sum() / ww.sum())
        ss += float((ww * (r[sel] - mean) ** 2).sum())
        dof += int(sel.sum()) - 1
    return ss, dof, int(labels.size)


def lack_of_fit(quantities, residuals: dict, groups: dict, k: int, weights: dict | None = None,
                reason: str = "", fit_weights: dict | None = None) -> LackOfFit:
    """The lack-of-fit test (module docstring).

    Parameters
    ----------
    quantities : sequence of str
        The residual quantities.
    residuals : dict quantity -> ndarray
        Residuals (model - data) of the measured values of each quantity.
    groups : dict quantity -> ndarray of int
        Replicate group of each of those values.
    k : int
        Number of fitted parameters.
    weights : dict quantity -> ndarray, optional
        1 / per-row standard deviation, for quantities weighted row by row.
    reason : str
        If given, the test is not available for this reason (e.g. time samples).
    fit_weights : dict quantity -> ndarray, optional
        The fit's weights 1 / sigma_i of the values, for the combined test (default:
        ``weights`` where given, else 1).

    Examples
    --------
    Three repeats at each of four slips, residuals that follow the groups' means far
    beyond their scatter:

    >>> rng = np.random.default_rng(0)
    >>> g = np.repeat(np.arange(4), 3)
    >>> r = np.array([2.0, -2.0, 1.0, -1.0])[g] + rng.normal(0, 0.1, 12)
    >>> lof = lack_of_fit(["drawbar_pull"], {"drawbar_pull": r}, {"drawbar_pull": g}, k=1)
    >>> lof.available, lof.p_value < 1e-6, round(lof.of("drawbar_pull").ratio) > 10
    (True, True, True)
    """
    weights = weights or {}
    fit_weights = fit_weights or weights
    per, total_groups = [], 0
    stats = {}
    for q in quantities:
        r, g = np.asarray(residuals[q], dtype=float), np.asarray(groups[q])
        w = weights.get(q)
        ss = float(((r if w is None else r * w) ** 2).sum())
        ss_pe, dof_pe, n_groups = pure_error(r, g, w)
        plain_pe, _, _ = pure_error(r, g)
        wf = fit_weights.get(q)
        ss_f = float(((r if wf is None else r * wf) ** 2).sum())
        stats[q] = (r, ss, ss_pe, dof_pe, n_groups, plain_pe, ss_f, pure_error(r, g, wf)[0])
        total_groups += n_groups
    ss_lof_all = ss_pe_all = 0.0
    dof_pe_all = groups_used = 0
    for q in quantities:
        r, ss, ss_pe, dof_pe, n_groups, plain_pe, ss_f, ss_pe_f = stats[q]
        rms = float(np.sqrt(np.mean(r ** 2))) if r.size else math.nan
        scatter = math.sqrt(plain_pe / dof_pe) if dof_pe > 0 else math.nan
        f = dof_lof = p = math.nan
        if dof_pe > 0 and ss_pe > 0:
            dof_lof = n_groups - k * n_groups / total_groups
            if dof_lof > 0:
                f = max(ss - ss_pe, 0.0) / dof_lof / (ss_pe / dof_pe)
                p = f_sf(f, dof_lof, dof_pe)
            ss_lof_all += max(ss_f - ss_pe_f, 0.0)
            ss_pe_all += ss_pe_f
            dof_pe_all += dof_pe
            groups_used += n_groups
        per.append(QuantityFit(q, rms, scatter, dof_pe, n_groups,
                               rms / scatter if scatter > 0 else math.nan, f, dof_lof, p))
    dof_lof_all = groups_used - k
    if reason:
        return LackOfFit(False, math.nan, math.nan, math.nan, math.nan, tuple(per), reason)
    if dof_pe_all == 0:
        return LackOfFit(False, math.nan, math.nan, math.nan, math.nan, tuple(per),
                         "no repeated runs (rows at the same slip, wheel and load)")
    if dof_lof_all <= 0:
        return LackOfFit(False, math.nan, math.nan, dof_pe_all, math.nan, tuple(per),
                         f"{groups_used} distinct experiments leave no degrees of freedom "
                         f"for a lack-of-fit test of {k} parameters")
    f_all = (ss_lof_all / dof_lof_all) / (ss_pe_all / dof_pe_all)
    return LackOfFit(True, f_all, float(dof_lof_all), float(dof_pe_all),
                     f_sf(f_all, dof_lof_all, dof_pe_all), tuple(per))


def stated_noise_test(weighted_rss: float, dof: int) -> float:
    """P(chi^2_dof > weighted RSS): the residuals against a stated noise (given or
    per-row standard deviations), where the weighted RSS is chi-square with m - k
    degrees of freedom if the model and the noise are right.

    Examples
    --------
    >>> round(stated_noise_test(2.0, 2), 6)  # exp(-1)
    0.367879
    """
    return chi2_sf(weighted_rss, dof) if dof > 0 else math.nan
