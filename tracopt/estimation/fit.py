"""Soil parameters from single-wheel test data: weighted least squares with IPOPT.

Any subset of the soil parameters (n, k_c, k_phi, cohesion, friction angle, K, c1, c2)
and of the slip–sinkage coefficients h0, c3 (Eq. 9 of [1]) is fitted to the measured
DP, torque, sinkage and load of a :class:`~tracopt.estimation.rigdata.RigData`, over
the whole slip range -1..1. The model is the symbolic one of
:func:`tracopt.model.contact.force_function`, evaluated row by row in its "driving" branch
for s >= 0 and its "braking" branches for s < 0 (:mod:`~tracopt.estimation.layout`: the
slip of a row is data, so the branch is known; this also keeps the ``if_else`` of the
"general" mode out of the reverse-mode derivatives IPOPT needs). Three sinkage models:

* ``"measured"``: the measured sinkage of each row is an input; residuals in DP, T,
  and Fz - W where the load is measured;
* ``"load"``: load balance, the sinkage h_i of each row is an extra NLP variable with
  the equality constraint Fz(h_i, s_i) = W_i; residuals in DP, T and h where measured;
* ``"slip-sinkage"``: h = h0 + c3 s (Eq. 9); residuals in DP, T, h and Fz - W.

A fit is one :class:`SoilFit`, which owns the life cycle of its NLP, step by step:

1. the inputs checked and gathered (:func:`~tracopt.estimation.setup.fit_setup`);
2. the weights 1 / sigma_i (:mod:`~tracopt.estimation.weights`): per row, given, from
   the scatter of repeated runs, or first the RMS of the data;
3. the multi-start solve (:mod:`~tracopt.estimation.nlp`, through
   :func:`tracopt.optim.multistart`): the given soil first, then random points in a
   box around it; the best converged solve is kept, every IPOPT status is checked;
4. feasible weighted least squares when the noise is estimated from the residuals:
   sigma_q^2 = RSS_q / (m_q - k m_q / m) and refit, until the sigma_q change by less
   than 1 %;
5. the Gauss–Newton covariance at the estimate [2] (:mod:`~tracopt.estimation.covariance`);
6. the intervals: profile likelihood (:mod:`~tracopt.estimation.profile`, the default
   for up to three parameters) or linearised (:mod:`~tracopt.estimation.intervals`);
7. the result: the lack-of-fit test against repeated runs
   (:mod:`~tracopt.estimation.replicates`) and the warnings
   (:mod:`~tracopt.estimation.diagnostics`) in a :class:`FitResult`.

A step that cannot give a trustworthy number raises :class:`FitError` naming what
failed; bad arguments raise :class:`~tracopt.common.errors.InputError`.

Parameters enter the NLP scaled: k_c, k_phi and K by their logarithm, the others
divided by a typical magnitude (:mod:`~tracopt.estimation.parameters`).

References
----------
.. [1] K. Nagaoka, N. Mizukami, T. Kubota, "Prediction of Tractive Limitations of a
   Rigid Wheel on Loose Soil", 2012, Sec. 5, Eqs. (1)-(9).
.. [2] G. A. F. Seber, C. J. Wild, *Nonlinear Regression*, Wiley, 1989.
.. [3] A. Waechter, L. T. Biegler, "On the implementation of an interior-point filter
   line-search algorithm for large-scale nonlinear programming", Math. Program. 106,
   2006 (IPOPT).
"""

from __future__ import annotations

import numpy as np

from .. import optim
from ..common.errors import InputError, SolverError
from ..model.soil import Soil
from ..model.wheel import Wheel
from ..numeric.loadbalance import LoadNotCarriedError
from .covariance import ILL_CONDITIONED, gauss_newton_covariance
from .inference import infer
from .nlp import LeastSquaresNLP, Run
from .parameters import (
    ALLOWED_RESIDUALS,
    DEFAULT_RESIDUALS,
    FITTABLE,
    QUANTITIES,
    SINKAGE_MODELS,
    SPECS,
    UNITS,
    check_parameters,
)
from .residuals import weighted_residuals
from .result import FitResult, rows_in_data_order
from .rigdata import RigData
from .setup import FitSetup, fit_setup
from .weights import (
    MAX_REWEIGHTS,
    NOISE_FLOOR,
    REWEIGHT_TOLERANCE,
    noise_levels,
    reestimated_noise,
)

__all__ = ["ALLOWED_RESIDUALS", "DEFAULT_RESIDUALS", "FITTABLE", "INTERVAL_METHODS",
           "QUANTITIES", "SINKAGE_MODELS", "SPECS", "UNITS", "FitError", "FitResult",
           "SoilFit", "fit_soil"]

#: Relative difference of objectives within which a start agrees with the best.
AGREEMENT = 1e-6
#: Interval methods; "auto" is profile likelihood for up to PROFILE_MAX parameters.
INTERVAL_METHODS = ("auto", "profile", "wald")
PROFILE_MAX = 3


class FitError(SolverError):
    """A fit that gave no trustworthy result: no start converged, or a later step (the
    reweighting, the covariance, the model at the estimate) failed; the message says
    what, and ``.statuses`` holds IPOPT's return statuses (if any)."""

    def __init__(self, message: str, statuses: tuple):
        super().__init__(message, "fit-failed")
        self.statuses = statuses


def fit_soil(data: RigData, wheel: Wheel, soil: Soil, parameters, *,
             sinkage: str = "measured", base_sinkage: float | None = None,
             slip_coefficient: float | None = None, bounds: dict | None = None,
             noise=None, residuals=None, starts: int = 8, seed: int = 0,
             confidence: float = 0.95, intervals: str = "auto",
             slip_tolerance: float = 0.005) -> FitResult:
    """Fit soil (and slip–sinkage) parameters to single-wheel test data.

    Parameters
    ----------
    data : RigData
        Rows over any slips in [-1, 1] (raw or averaged); per-row ``radius``/``width``
        columns fit one soil to several wheels, ``*_std`` columns weight row by row.
    wheel : Wheel
        The test wheel (radius r, width b [m]), for the rows without their own.
    soil : Soil
        Starting point of the fitted parameters and values of the fixed ones.
    parameters : sequence of str or comma-separated str
        Names from :data:`FITTABLE` (``friction_angle`` in degrees).
    sinkage : {"measured", "load", "slip-sinkage"}
        The sinkage model (module docstring).
    base_sinkage, slip_coefficient : float [m], optional
        Start (or fixed) h0, c3 of the "slip-sinkage" model; default: a straight-line
        fit of the measured sinkage against slip.
    bounds : dict name -> (lo, hi), optional
        Public units; defaults in :data:`SPECS` (h0 <= 0.95 r, c3 <= r).
    noise : dict quantity -> float, "replicates" or None
        Standard deviation sigma_q of each measured quantity (N, N m, m, N);
        "replicates": the pooled scatter of the repeated runs; default: the per-row
        ``*_std`` columns where given, else estimated from the residuals
        (:mod:`~tracopt.estimation.weights`).
    residuals : sequence of str, optional
        Quantities compared with the data, from :data:`ALLOWED_RESIDUALS` of the
        sinkage model (default :data:`DEFAULT_RESIDUALS`, those measured).
    starts : int
        Number of starts, >= 1 (the given soil first, then random points in the box
        ln(value) -+ ln(10) for log parameters and value -+ 1/4 of the bound range for
        the others, clipped to the bounds; fixed ``seed``).
    confidence : float
        Coverage of the intervals.
    intervals : {"auto", "profile", "wald"}
        Profile likelihood, or linearised (fast); "auto": profile for up to three
        parameters.
    slip_tolerance : float
        Rows whose slips are this close (and that share wheel and load) are repeated
        runs, for the lack-of-fit test and ``noise="replicates"``.

    Returns
    -------
    FitResult

    Raises
    ------
    InputError
        Bad arguments, or data that cannot determine the parameters (m <= k).
    FitError
        No start converged (IPOPT statuses attached), or a later step failed.

    Examples
    --------
    Drawbar pulls of dry sand (phi = 28 deg) at a measured sinkage of 20 mm, rounded
    to 1 mN, and a start at 33 deg:

    >>> import tracopt
    >>> from tracopt.estimation import rig_data
    >>> data = rig_data([0.1, 0.3, 0.5, 0.7], [-9.170, -3.802, -0.136, 2.351],
    ...                 sinkage=[0.02] * 4)
    >>> start = tracopt.soils.get("dry-sand").replace(friction_angle=33.0)
    >>> fit = fit_soil(data, tracopt.Wheel(0.1, 0.1), start, "friction_angle", starts=1)
    >>> fit.converged, round(fit.estimate["friction_angle"], 2), fit.dof, fit.interval_method
    (True, 28.0, 3, 'profile')
    """
    parameters = _check_arguments(data, wheel, soil, parameters, sinkage, starts, confidence,
                                  intervals)
    setup = fit_setup(data, wheel, soil, parameters, sinkage=sinkage,
                      base_sinkage=base_sinkage, slip_coefficient=slip_coefficient,
                      bounds=bounds, residuals=residuals, slip_tolerance=slip_tolerance)
    fit = SoilFit(setup, confidence)
    fit.weigh(noise)
    step = "the multi-start solve"
    try:
        fit.solve_from_starts(starts, seed)
        step = "the reweighting (feasible weighted least squares)"
        fit.reweight()
        step = "the covariance at the estimate"
        fit.linearise()
        step = "the intervals"
        fit.infer("profile" if intervals == "auto" and len(parameters) <= PROFILE_MAX
                  else "wald" if intervals == "auto" else intervals)
        step = "the result at the estimate"
        return fit.result()
    except FitError:
        raise
    except LoadNotCarriedError as exc:  # the model at the estimate, not the caller's input
        raise FitError(f"{step} failed: the fitted soil does not carry the load: {exc}",
                       ()) from None
    except (ValueError, ArithmeticError) as exc:
        raise FitError(f"{step} failed: {exc}", ()) from None


def _check_arguments(data, wheel, soil, parameters, sinkage, starts, confidence,
                     intervals="auto") -> tuple:
    """The caller's types and options checked; the fitted parameters' names."""
    if not isinstance(data, RigData):
        raise InputError(f"data must be a RigData (see read_rig_data), got {type(data).__name__}")
    if not isinstance(wheel, Wheel) or not isinstance(soil, Soil):
        raise InputError("fit_soil needs a tracopt.Wheel and a tracopt.Soil")
    if sinkage not in SINKAGE_MODELS:
        raise InputError(f"sinkage must be one of {SINKAGE_MODELS}, got {sinkage!r}")
    parameters = check_parameters(parameters, sinkage)
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        raise InputError(f"starts must be an integer >= 1, got {starts!r}")
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float)) \
            or not 0.0 < confidence < 1.0:
        raise InputError(f"confidence must be in (0, 1), got {confidence!r}")
    if intervals not in INTERVAL_METHODS:
        raise InputError(f"intervals must be one of {INTERVAL_METHODS}, got {intervals!r}")
    return parameters


class SoilFit:
    """The life cycle of one fit's NLP: weights, multi-start, reweighting, covariance,
    intervals, result (module docstring). Call the steps in that order, as
    :func:`fit_soil` does.

    Parameters
    ----------
    setup : FitSetup
    confidence : float
        Coverage of the intervals, in (0, 1).

    Attributes
    ----------
    nlp : LeastSquaresNLP
        Built at the first solve, rebuilt as the rows' layouts change.
    noise : Noise
        The noise levels of the weights (after :meth:`weigh`).
    best : Run
        The estimate (after :meth:`solve_from_starts`, updated by :meth:`reweight`).
    starts, successes, agreeing : int
        Starts tried, converged, and agreeing with the best objective.
    notes : list of str
        Warnings of the solve and the reweighting, reported with the result.
    at_estimate : WeightedResiduals
        The model at the estimate (after :meth:`linearise`).
    cov : Covariance
        The Gauss–Newton covariance of z at the estimate (after :meth:`linearise`).
    inference : Inference
        Intervals, lack of fit and warnings (after :meth:`infer`).

    Examples
    --------
    The steps of :func:`fit_soil`, one by one:

    >>> import tracopt
    >>> from tracopt.estimation import rig_data
    >>> from tracopt.estimation.setup import fit_setup
    >>> data = rig_data([0.1, 0.3, 0.5, 0.7], [-9.170, -3.802, -0.136, 2.351],
    ...                 sinkage=[0.02] * 4)
    >>> start = tracopt.soils.get("dry-sand").replace(friction_angle=33.0)
    >>> fit = SoilFit(fit_setup(data, tracopt.Wheel(0.1, 0.1), start, "friction_angle"))
    >>> fit.weigh({"drawbar_pull": 0.01})
    >>> fit.solve_from_starts(2, seed=0)
    >>> fit.reweight()                      # nothing to do: the noise is given
    >>> fit.linearise()
    >>> fit.infer("wald")
    >>> res = fit.result()
    >>> res.successes, res.agreeing, round(res.estimate["friction_angle"], 2), res.noise
    (2, 2, 28.0, {'drawbar_pull': 0.01})
    """

    def __init__(self, setup: FitSetup, confidence: float = 0.95):
        self.setup, self.confidence = setup, confidence
        self.nlp = LeastSquaresNLP(setup)
        self.noise, self.floor = None, {}
        self.best, self.starts, self.successes, self.agreeing = None, 0, 0, 0
        self.notes = []
        self.at_estimate = self.cov = self.inference = None

    @property
    def sigma(self) -> dict:
        """sigma_q of each residual quantity (see :class:`~.weights.Noise`)."""
        return dict(self.noise.sigma)

    @property
    def noise_estimated(self) -> bool:
        return self.noise.estimated

    def weights(self) -> np.ndarray:
        """The NLP's weights 1 / sigma_i of every measured value."""
        return self.noise.weights(self.setup)

    def weigh(self, noise) -> None:
        """Step 2: the noise levels (:func:`~tracopt.estimation.weights.noise_levels`)."""
        self.noise = noise_levels(self.setup, noise)
        self.floor = {q: NOISE_FLOOR * self.noise.sigma[q] for q in self.noise.refitted()}

    def solve_from_starts(self, count: int, seed: int) -> None:
        """Step 3: solve from ``count`` starts and keep the best converged run.

        If none converged, the best failed run is kept when the information matrix
        there is singular or ill-conditioned (IPOPT wandered along a direction the
        data leave free; the result then says so); otherwise :class:`FitError`.
        """
        points = self.setup.start_points(count, seed)
        runs = optim.multistart(lambda z0: self.nlp.solve(z0, self.weights()), points)
        self.starts, self.successes = len(points), runs.converged
        if runs.best is None:
            self.best = self._degenerate(runs.runs)
            if self.best is None:
                statuses = tuple(r.status for r in runs.runs)
                raise FitError(f"no start of the fit converged (IPOPT: "
                               f"{', '.join(sorted(set(statuses)))})", statuses)
            self.notes.append(f"IPOPT did not converge ({self.best.status}) at any of "
                              f"{len(points)} starts: the objective is flat along a "
                              f"direction the data do not determine; the estimate is one "
                              f"point of it")
            return
        self.best = runs.best
        f = runs.best.f
        self.agreeing = sum(abs(r.f - f) <= AGREEMENT * max(abs(f), 1e-300)
                            for r in runs.runs if r.converged)

    def _degenerate(self, runs) -> Run | None:
        """The best failed run if the information matrix there is singular or
        ill-conditioned, else None."""
        finite = [r for r in runs if np.isfinite(r.f) and np.isfinite(r.z).all()]
        if not finite:
            return None
        best = min(finite, key=lambda r: r.f)
        try:
            at = weighted_residuals(self.setup, best.z, self.noise, self._y(best))
            cov = gauss_newton_covariance(at.jacobian, at.residuals, self.confidence)
        except (ValueError, ArithmeticError):
            return None
        if cov.unidentifiable or cov.condition_number > ILL_CONDITIONED:
            return best
        return None

    def _y(self, run: Run):
        """The load-balance h/r of a run (None for the other sinkage models)."""
        return run.y if self.setup.model == "load" and run.y.size else None

    def reweight(self) -> None:
        """Step 4: feasible weighted least squares (:mod:`~tracopt.estimation.weights`).

        Only for the quantities whose noise is estimated from the residuals, and only
        when the solve converged. With one quantity in all the weight does not move
        the estimate: its sigma_q is RSS / (m - k) at the estimate. Otherwise the
        sigma_q are re-estimated from the residuals and the fit repeated from the
        estimate until they change by less than 1 % (at most 10 refits).
        """
        quantities = self.setup.quantities
        refit = self.noise.refitted()
        if not (refit and self.best.converged):
            return
        ones = {q: 1.0 for q in quantities}
        if len(quantities) == 1:
            plain = weighted_residuals(self.setup, self.best.z, ones, self._y(self.best))
            new = reestimated_noise(self.setup, plain.residuals, self.noise.sigma, self.floor)
            self.noise = self.noise.with_sigma(new)
        else:
            for _ in range(MAX_REWEIGHTS):
                plain = weighted_residuals(self.setup, self.best.z, ones,
                                           self._y(self.best)).residuals
                new = reestimated_noise(self.setup, plain, self.noise.sigma, self.floor,
                                        only=refit)
                change = max(abs(new[q] / self.noise.sigma[q] - 1) for q in refit)
                self.noise = self.noise.with_sigma(new)
                again = self.nlp.solve(self.best.z, self.weights(), self.best.y)
                if not again.converged:
                    raise FitError(f"the reweighted fit did not converge (IPOPT: "
                                   f"{again.status})", (again.status,))
                self.best = again
                if change < REWEIGHT_TOLERANCE:
                    break
        self.notes += [f"the noise estimate of {q} reached its floor "
                       f"({self.noise.sigma[q]:.3g} {UNITS[q]}): the model fits it exactly; "
                       f"give noise= or leave it out of residuals=" for q in refit
                       if self.noise.sigma[q] <= self.floor[q] * (1 + 1e-12)]

    def linearise(self) -> None:
        """Step 5: the weighted residuals, their Jacobian and the Gauss–Newton
        covariance of z at the estimate (:attr:`at_estimate`, :attr:`cov`)."""
        self.at_estimate = weighted_residuals(self.setup, self.best.z, self.noise,
                                              self._y(self.best))
        if not np.isfinite(self.at_estimate.residuals).all():
            raise FitError("the model is not finite at the estimate (NaN residuals)",
                           (self.best.status,))
        self.cov = gauss_newton_covariance(self.at_estimate.jacobian,
                                           self.at_estimate.residuals, self.confidence)

    def infer(self, method: str = "wald") -> None:
        """Step 6: intervals ("profile" or "wald"), lack of fit and warnings
        (:func:`~tracopt.estimation.inference.infer`)."""
        self.inference = infer(self, method)

    def result(self) -> FitResult:
        """Step 7: the result, with the rows at the estimate."""
        st, best, at, cov, inf = (self.setup, self.best, self.at_estimate, self.cov,
                                  self.inference)
        if inf is None:
            self.infer("wald")
            inf = self.inference
        vals = st.values(best.z)
        rows = rows_in_data_order(st, at.predictions, at.sinkage)
        slip_model = st.model == "slip-sinkage"
        return FitResult(
            parameters=st.parameters, estimate=inf.wald.estimate,
            standard_error=inf.wald.standard_error, interval=inf.interval,
            covariance=inf.wald.covariance, correlation=cov.correlation,
            condition_number=cov.condition_number,
            identifiable=inf.identifiable and best.converged,
            warnings=tuple(inf.information_warnings + self.notes + inf.warnings),
            soil=st.soil_with(vals),
            base_sinkage=vals["base_sinkage"] if slip_model else None,
            slip_coefficient=vals["slip_coefficient"] if slip_model else None,
            sinkage_model=st.model, slip=rows.slip, sinkage=rows.sinkage,
            measured=rows.measured, predicted=rows.predicted, residuals=rows.residuals,
            noise=dict(self.noise.sigma), noise_estimated=self.noise.estimated,
            residual_variance=cov.residual_variance, dof=cov.dof,
            confidence=self.confidence, t=cov.t, status=best.status,
            converged=best.converged, starts=self.starts, successes=self.successes,
            agreeing=int(self.agreeing), rows_used=rows.rows_used, excluded=st.excluded,
            wheel=st.wheel, bounds=st.bounds, interval_method=inf.method,
            wald_interval=inf.wald.interval, interval_notes=inf.notes,
            lack_of_fit=inf.lack_of_fit, noise_source=dict(self.noise.source),
            radius=st.radius[np.argsort(st.rows)], width=st.width[np.argsort(st.rows)],
            groups=st.groups[np.argsort(st.rows)])

