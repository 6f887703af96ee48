"""The result of a soil fit: :class:`FitResult`, and the rows it reports.

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, Sec. 5, Eqs. (1)-(9).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..common.errors import InputError
from ..model.soil import Soil
from ..model.wheel import Wheel
from ..numeric.forces import wheel_forces
from ..numeric.loadbalance import sinkage_for_load
from .parameters import QUANTITIES, SPECS
from .setup import FitSetup


@dataclass(frozen=True)
class FitResult:
    """Estimated parameters with their linearised uncertainty.

    Attributes
    ----------
    parameters : tuple of str
        The fitted parameters, in order.
    estimate, standard_error : dict name -> float
        Public units (friction angle in degrees). Standard errors of log-scaled
        parameters (k_c, k_phi, K) by the delta method; NaN if not identifiable.
    interval : dict name -> (lo, hi)
        ``confidence`` intervals of ``interval_method``. "profile": profile likelihood
        (:mod:`~tracopt.estimation.profile`); an end the data do not determine is the
        search bound, and ``interval_notes`` says so. "wald": estimate -+ t se for
        linear parameters, exp(ln(estimate) -+ t se_ln) for the log-scaled ones (in
        the fitting coordinate), cut at physical limits; (NaN, NaN) if not identifiable
        or at a bound.
    covariance, correlation : ndarray (k, k)
        Public units (delta method); correlation of the fitting coordinates.
    condition_number : float
        Of the unit-diagonal Gauss–Newton information matrix.
    identifiable : bool
        False if some parameter could not be identified (see ``warnings``): a singular
        or ill-conditioned information matrix, an estimate at a bound, or a profile
        interval that reaches a bound of the search box (the bounds, not the data,
        carry the information), or no converged solve.
    warnings : tuple of str
        Singular or ill-conditioned information, wide intervals, strong correlations,
        estimates at their bounds, load-balance inconsistencies.
    soil : Soil
        The starting soil with the fitted soil parameters.
    base_sinkage, slip_coefficient : float or None
        h0, c3 [m] of the slip–sinkage model (None for the other models).
    sinkage_model : str
    slip, sinkage : ndarray
        Slip and model sinkage [m] of the rows used (measured sinkage for "measured").
    measured, predicted, residuals : dict quantity -> ndarray
        Per row used; NaN where the quantity was not measured; residual = predicted -
        measured.
    noise : dict quantity -> float
        sigma_q of the weights [unit of q] (the rms of the per-row standard deviations
        for a quantity weighted row by row); ``noise_source`` where each came from
        ("per-row", "given", "replicates", "residuals"); ``noise_estimated`` whether
        some were estimated (from the replicates or the residuals).
    residual_variance : float
        s^2 = weighted RSS / dof (close to 1 when the noise is estimated).
    dof : int
    confidence : float
    t : float
        The t quantile (dof degrees of freedom) of the intervals.
    status : str
        IPOPT's return status of the final solve.
    converged : bool
        False if no start converged and the result is returned only because the data
        leave some direction undetermined (``identifiable`` is then False).
    starts, successes, agreeing : int
        Starts tried, starts that converged, and those that reached the best objective
        (relative 1e-6).
    rows_used : tuple of int
        Indices into the data.
    excluded : tuple of (int, str)
        Data rows not usable by the sinkage model, with the reason.
    wheel : Wheel
    bounds : dict name -> (lo, hi)
    interval_method : str
        "profile" or "wald".
    wald_interval : dict name -> (lo, hi)
        The linearised intervals (always computed).
    interval_notes : dict name -> str
        Why an interval is missing, cut or open.
    lack_of_fit : LackOfFit or None
        The test against the scatter of repeated runs
        (:mod:`~tracopt.estimation.replicates`).
    noise_source : dict quantity -> str
    radius, width : ndarray
        The wheel of each row used [m].
    groups : ndarray of int
        Replicate group of each row used.
    """

    parameters: tuple
    estimate: dict
    standard_error: dict
    interval: dict
    covariance: np.ndarray
    correlation: np.ndarray
    condition_number: float
    identifiable: bool
    warnings: tuple
    soil: Soil
    base_sinkage: float | None
    slip_coefficient: float | None
    sinkage_model: str
    slip: np.ndarray
    sinkage: np.ndarray
    measured: dict
    predicted: dict
    residuals: dict
    noise: dict
    noise_estimated: bool
    residual_variance: float
    dof: int
    confidence: float
    t: float
    status: str
    converged: bool
    starts: int
    successes: int
    agreeing: int
    rows_used: tuple
    excluded: tuple
    wheel: Wheel
    bounds: dict = field(default_factory=dict)
    interval_method: str = "wald"
    wald_interval: dict = field(default_factory=dict)
    interval_notes: dict = field(default_factory=dict)
    lack_of_fit: object = None
    noise_source: dict = field(default_factory=dict)
    radius: np.ndarray = None
    width: np.ndarray = None
    groups: np.ndarray = None

    @property
    def rms_residual(self) -> dict:
        """Root mean square of the residuals of each fitted quantity [its unit]."""
        return {q: float(np.sqrt(np.nanmean(r ** 2))) for q, r in self.residuals.items()}

    def predict(self, slip, *, load=None, sinkage=None) -> dict:
        """The fitted model's DP [N], Fz [N], T [N m] and sinkage h [m] at ``slip``.

        ``load`` [N] is needed for the "load" model, ``sinkage`` [m] for "measured".
        The sinkage is h0 + c3 s for "slip-sinkage" (Eq. 9), the smallest root of
        Fz(h) = W for "load"; the forces are those of Eqs. (1)-(2).

        Examples
        --------
        >>> import tracopt
        >>> from tracopt.estimation import fit_soil, rig_data
        >>> data = rig_data([0.1, 0.3, 0.5, 0.7], [-9.170, -3.802, -0.136, 2.351],
        ...                 sinkage=[0.02] * 4)
        >>> fit = fit_soil(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
        ...                "friction_angle", starts=1)
        >>> out = fit.predict([0.2, 0.6], sinkage=0.02)
        >>> sorted(out), out["drawbar_pull"].shape
        (['drawbar_pull', 'sinkage', 'torque', 'vertical_force'], (2,))
        """
        s = np.asarray(slip, dtype=float)
        if self.sinkage_model == "slip-sinkage":
            h = self.base_sinkage + self.slip_coefficient * s
        elif self.sinkage_model == "load":
            if load is None:
                raise InputError("predict with the 'load' sinkage model needs load [N]")
            h = sinkage_for_load(self.wheel, self.soil, load, s)
        else:
            if sinkage is None:
                raise InputError("predict with the 'measured' sinkage model needs sinkage [m]")
            h = np.broadcast_to(np.asarray(sinkage, dtype=float), np.broadcast(s, sinkage).shape)
        res = wheel_forces(self.wheel, self.soil, h, s)
        return {"drawbar_pull": res.drawbar_pull, "vertical_force": res.vertical_force,
                "torque": res.torque, "sinkage": np.asarray(h, dtype=float)}

    def as_dict(self) -> dict:
        """JSON-ready summary (no arrays of the rows).

        Examples
        --------
        >>> import tracopt
        >>> from tracopt.estimation import fit_soil, rig_data
        >>> data = rig_data([0.1, 0.3, 0.5, 0.7], [-9.170, -3.802, -0.136, 2.351],
        ...                 sinkage=[0.02] * 4)
        >>> d = fit_soil(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
        ...              "friction_angle", starts=1).as_dict()
        >>> d["parameters"], d["units"], d["dof"], d["rows_used"]
        (['friction_angle'], {'friction_angle': 'deg'}, 3, 4)
        """
        return {
            "parameters": list(self.parameters),
            "units": {p: SPECS[p].unit for p in self.parameters},
            "estimate": self.estimate, "standard_error": self.standard_error,
            "interval": {k: list(v) for k, v in self.interval.items()},
            "confidence": self.confidence, "t": self.t, "dof": self.dof,
            "correlation": self.correlation.tolist(),
            "condition_number": self.condition_number, "identifiable": self.identifiable,
            "warnings": list(self.warnings), "sinkage_model": self.sinkage_model,
            "noise": self.noise, "noise_estimated": self.noise_estimated,
            "noise_source": self.noise_source,
            "residual_variance": self.residual_variance,
            "rms_residual": self.rms_residual,
            "interval_method": self.interval_method,
            "wald_interval": {k: list(v) for k, v in self.wald_interval.items()},
            "interval_notes": self.interval_notes,
            "lack_of_fit": None if self.lack_of_fit is None else self.lack_of_fit.as_dict(),
            "status": self.status, "converged": self.converged, "starts": self.starts,
            "successes": self.successes,
            "agreeing": self.agreeing, "rows_used": len(self.rows_used),
            "excluded": [list(x) for x in self.excluded],
            "bounds": {k: list(v) for k, v in self.bounds.items()},
        }


class Rows(NamedTuple):
    """The rows of a fit in data order (the fields of :class:`FitResult` of that name)."""

    rows_used: tuple
    slip: np.ndarray
    sinkage: np.ndarray
    measured: dict
    predicted: dict
    residuals: dict


def rows_in_data_order(setup: FitSetup, predictions: dict, sinkage) -> Rows:
    """Measured and predicted values of every quantity of :data:`QUANTITIES` per row,
    residuals of the fitted ones, in the order of the data.

    Parameters
    ----------
    setup : FitSetup
    predictions : dict quantity -> (value, jacobian)
        At the estimate (:func:`~tracopt.estimation.residuals.evaluate_model`).
    sinkage : ndarray [m]
        Model sinkage of the rows.

    Examples
    --------
    >>> import numpy as np, tracopt
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = tracopt.estimation.rig_data([0.5, 0.1], [1.0, 2.0], sinkage=[0.02, 0.03])
    >>> setup = fit_setup(data, tracopt.Wheel(0.1, 0.1), tracopt.soils.get("dry-sand"),
    ...                   "friction_angle")
    >>> pred = {q: (np.array([5.0, 6.0]), None) for q in
    ...         ("drawbar_pull", "torque", "load", "sinkage")}
    >>> rows = rows_in_data_order(setup, pred, setup.sinkage)
    >>> rows.rows_used, rows.residuals["drawbar_pull"].tolist(), sorted(rows.residuals)
    ((0, 1), [4.0, 4.0], ['drawbar_pull'])
    """
    order = np.argsort(setup.rows)  # back to data order
    observed = setup.observed or {}
    meas = {q: (setup.measured[q] if q in setup.measured else
                observed.get(q, np.full(setup.slip.size, np.nan)))[order] for q in QUANTITIES}
    predicted = {q: predictions[q][0][order] for q in QUANTITIES}
    residuals = {q: np.where(np.isfinite(setup.measured[q][order]),
                             predicted[q] - meas[q], np.nan) for q in setup.measured}
    return Rows(tuple(int(i) for i in setup.rows[order]), setup.slip[order], sinkage[order],
                meas, predicted, residuals)
