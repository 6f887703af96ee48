"""The noise levels that weight a fit's residuals: given, per row, from the repeated
runs, or estimated from the residuals.

Each measured value i of a residual quantity q (DP, T, h, Fz - W) is weighted by
1 / sigma_i. Where sigma_i comes from (:class:`Noise`, ``source`` per quantity):

* ``"per-row"``: the data's ``*_std`` column (``drawbar_pull_std [N]`` ...), row by row;
* ``"given"``: the caller's sigma_q (``noise={"drawbar_pull": 0.34}``);
* ``"replicates"``: the pooled pure-error standard deviation of the repeated runs
  (``noise="replicates"``; :mod:`~tracopt.estimation.replicates`), estimated from the
  data before the fit and independent of the model: a model that does not describe
  the data cannot hide its misfit in a larger sigma;
* ``"residuals"``: feasible weighted least squares [1]: start from the RMS of the
  measured q, and after each solve set

      sigma_q^2 = RSS_q / (m_q - k m_q / m)

  (m_q values of q, m in all, k parameters: the k degrees of freedom spent on the fit
  shared out in proportion to m_q), never below :data:`NOISE_FLOOR` times the starting
  RMS, until the sigma_q change by less than :data:`REWEIGHT_TOLERANCE`. With one
  quantity only the weight does not change the estimate; sigma_q is then
  RSS / (m - k) once, after the fit.

Only the last two are *estimated*.

References
----------
.. [1] G. A. F. Seber, C. J. Wild, *Nonlinear Regression*, Wiley, 1989.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..common.errors import InputError
from .parameters import UNITS
from .replicates import pure_error
from .rigdata import STD_COLUMNS
from .setup import FitSetup

#: Floor of an estimated noise level, relative to the RMS of the quantity.
NOISE_FLOOR = 1e-6
#: Largest relative change of the sigma_q at which the reweighting stops.
REWEIGHT_TOLERANCE = 1e-2
#: Most refits of the reweighting.
MAX_REWEIGHTS = 10


def given_noise(noise: dict, quantities) -> dict:
    """The caller's sigma_q, checked: one > 0 for every residual quantity, no other.

    Examples
    --------
    >>> given_noise({"drawbar_pull": 0.5, "torque": 0.05}, ("drawbar_pull", "torque"))
    {'drawbar_pull': 0.5, 'torque': 0.05}
    >>> given_noise({"drawbar_pull": 0.5}, ("drawbar_pull", "torque"))
    Traceback (most recent call last):
    ...
    tracopt.common.errors.InputError: noise must give every residual quantity; missing: torque
    """
    quantities = list(quantities)
    for q, x in noise.items():
        if q not in quantities:
            raise InputError(f"noise given for {q!r}, which is not a residual of this "
                             f"fit; residuals: {', '.join(quantities)}")
        if isinstance(x, bool):
            raise InputError(f"noise of {q} must be > 0 {UNITS[q]}, got {x!r}")
        if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0):
            raise InputError(f"noise of {q} must be > 0 {UNITS[q]}, got {x!r}")
    missing = [q for q in quantities if q not in noise]
    if missing:
        raise InputError(f"noise must give every residual quantity; missing: "
                         f"{', '.join(missing)}")
    return {q: float(noise[q]) for q in quantities}


def data_rms(setup: FitSetup) -> dict:
    """The RMS of each measured residual quantity (1 where it is 0): the first sigma_q
    of feasible weighted least squares.

    Examples
    --------
    >>> import tracopt
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = tracopt.estimation.rig_data([0.1, 0.5], [3.0, -4.0], sinkage=[0.02, 0.02])
    >>> data_rms(fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                    "friction_angle"))
    {'drawbar_pull': 3.5355339059327378}
    """
    return {q: float(np.sqrt(np.mean(x[setup.index[q]] ** 2))) or 1.0
            for q, x in setup.measured.items()}


def reestimated_noise(setup: FitSetup, residuals, sigma: dict, floor: dict,
                      only=None) -> dict:
    """One update of feasible weighted least squares (module docstring).

    Parameters
    ----------
    setup : FitSetup
    residuals : ndarray (m,)
        Unweighted residuals at the current estimate, stacked in ``setup.quantities``
        order (:func:`~tracopt.estimation.residuals.weighted_residuals` with sigma 1).
    sigma : dict
        The current sigma_q (kept where m_q - k m_q / m <= 0).
    floor : dict
        Lower limit of each sigma_q.
    only : sequence of str, optional
        The quantities to re-estimate (default all); the others keep ``sigma``.

    Examples
    --------
    >>> import numpy as np, tracopt
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = tracopt.estimation.rig_data([0.1, 0.3, 0.5, 0.7], [1.0, 2.0, 3.0, 4.0],
    ...                                    torque=[0.1, 0.2, 0.3, 0.4],
    ...                                    sinkage=[0.02] * 4)
    >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                   "friction_angle")
    >>> r = np.array([1.0, -1.0, 1.0, -1.0, 0.1, -0.1, 0.1, -0.1])  # m_q = 4, k = 1, m = 8
    >>> new = reestimated_noise(setup, r, {"drawbar_pull": 1.0, "torque": 1.0},
    ...                         {"drawbar_pull": 0.0, "torque": 0.0})
    >>> round(new["drawbar_pull"] ** 2, 12), round(new["torque"] ** 2, 12)  # RSS / 3.5
    (1.142857142857, 0.011428571429)
    """
    k = len(setup.parameters)
    new, pos = {}, 0
    for q in setup.quantities:
        mq = setup.index[q].size
        rq = residuals[pos:pos + mq]
        pos += mq
        if only is not None and q not in only:
            new[q] = sigma[q]
            continue
        dof_q = mq - k * mq / setup.count
        new[q] = float(np.sqrt(rq @ rq / dof_q)) if dof_q > 0 else sigma[q]
        new[q] = max(new[q], floor[q])
    return new


#: Where a noise level comes from (module docstring).
SOURCES = ("per-row", "given", "replicates", "residuals")


@dataclass(frozen=True)
class Noise:
    """The noise levels of a fit's weights.

    Attributes
    ----------
    sigma : dict quantity -> float
        sigma_q [unit of q]; for a quantity weighted row by row, the root mean square
        of its per-row standard deviations (for reports only).
    per_row : dict quantity -> ndarray (M,)
        The per-row standard deviations of the quantities that have them.
    source : dict quantity -> str
        One of :data:`SOURCES`.
    """

    sigma: dict
    per_row: dict
    source: dict

    @property
    def estimated(self) -> bool:
        """Whether some sigma_q was estimated (from the replicates or the residuals)."""
        return any(v in ("replicates", "residuals") for v in self.source.values())

    def refitted(self) -> tuple:
        """The quantities whose sigma_q feasible weighted least squares re-estimates."""
        return tuple(q for q, v in self.source.items() if v == "residuals")

    def with_sigma(self, sigma: dict) -> Noise:
        """A copy with some sigma_q replaced."""
        return Noise({**self.sigma, **sigma}, self.per_row, self.source)

    def weights(self, setup: FitSetup) -> np.ndarray:
        """1 / sigma_i of every measured value, stacked in ``setup.quantities`` order (the
        NLP's parameter vector).

        Examples
        --------
        >>> import tracopt
        >>> from tracopt.estimation.setup import fit_setup
        >>> data = tracopt.estimation.rig_data([0.1, 0.5], [3.0, -4.0], sinkage=[0.02, 0.02],
        ...                                    drawbar_pull_std=[0.5, 0.25])
        >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
        ...                   "friction_angle")
        >>> noise = noise_levels(setup, None)
        >>> noise.source, noise.weights(setup).tolist()
        ({'drawbar_pull': 'per-row'}, [2.0, 4.0])
        """
        out = []
        for q in setup.quantities:
            i = setup.index[q]
            if q in self.per_row:
                out.append(1.0 / self.per_row[q][i])
            else:
                out.append(np.full(i.size, 1.0 / self.sigma[q]))
        return np.concatenate(out)

    def row_sigma(self, setup: FitSetup, q: str) -> np.ndarray:
        """sigma of each measured value of ``q`` (the order of ``setup.index[q]``)."""
        i = setup.index[q]
        return self.per_row[q][i] if q in self.per_row else np.full(i.size, self.sigma[q])


def noise_levels(setup: FitSetup, noise) -> Noise:
    """The :class:`Noise` of a fit from the ``noise`` argument of
    :func:`~tracopt.estimation.fit_soil`.

    Parameters
    ----------
    setup : FitSetup
    noise : None, dict or "replicates"
        None: per-row standard deviations where the data have them, the others
        estimated from the residuals; a dict: sigma_q of the quantities without
        per-row standard deviations; "replicates": those from the scatter of the
        repeated runs.

    Raises
    ------
    InputError
        A bad dict (see :func:`given_noise`), or "replicates" for a quantity without
        repeated runs.

    Examples
    --------
    >>> import tracopt
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = tracopt.estimation.rig_data([0.1, 0.1, 0.5, 0.5], [3.0, 3.2, -4.0, -4.4],
    ...                                    sinkage=[0.02] * 4)
    >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                   "friction_angle")
    >>> n = noise_levels(setup, "replicates")   # pooled: (0.1^2 + 0.2^2) * 2 / 2
    >>> n.source, round(n.sigma["drawbar_pull"], 12), n.estimated
    ({'drawbar_pull': 'replicates'}, 0.22360679775, True)
    """
    quantities = setup.quantities
    per_row = {q: sd for q, sd in (setup.std or {}).items() if q in quantities}
    source = {q: "per-row" for q in per_row}
    sigma = {q: float(np.sqrt(np.mean(sd[setup.index[q]] ** 2))) for q, sd in per_row.items()}
    rest = [q for q in quantities if q not in per_row]
    if isinstance(noise, str):
        if noise != "replicates":
            raise InputError(f"noise must be a dict of standard deviations, 'replicates' or "
                             f"None, got {noise!r}")
        sigma.update(replicate_noise(setup, rest))
        source.update({q: "replicates" for q in rest})
    elif noise is not None:
        if not isinstance(noise, dict):
            raise InputError(f"noise must be a dict of standard deviations, 'replicates' or "
                             f"None, got {noise!r}")
        for q in noise:
            if q in per_row:
                raise InputError(f"noise given for {q!r}, which has per-row standard "
                                 f"deviations ({STD_COLUMNS[q]}); give one or the other")
        sigma.update(given_noise(noise, rest))
        source.update({q: "given" for q in rest})
    else:
        rms = data_rms(setup)
        sigma.update({q: rms[q] for q in rest})
        source.update({q: "residuals" for q in rest})
    return Noise({q: sigma[q] for q in quantities}, per_row, {q: source[q] for q in quantities})


def replicate_noise(setup: FitSetup, quantities) -> dict:
    """Pooled pure-error standard deviation of each of ``quantities`` over the replicate
    groups of the setup (the scatter of repeated runs about their means).

    Raises
    ------
    InputError
        A quantity without repeated runs, or with zero scatter.
    """
    out = {}
    for q in quantities:
        i = setup.index[q]
        ss, dof, _ = pure_error(setup.measured[q][i], setup.groups[i])
        if setup.time_samples:
            raise InputError("noise='replicates' needs one row per run; these rows are time "
                             "samples of runs (a 'run' column): average them first "
                             "(average_runs) or give the noise")
        if dof == 0 or not ss > 0:
            raise InputError(f"noise='replicates': {q} has no repeated runs with scatter (rows "
                             f"at the same slip, wheel and load); give its noise instead")
        out[q] = math.sqrt(ss / dof)
    return out
