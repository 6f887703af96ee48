"""Soil-adaptive MPC: the NMPC on the soil an online estimator finds, with a bound that follows it.

Each step of :class:`AdaptiveMPC`:

1. the estimator (:class:`~tracopt.mpc.mhe.MovingHorizonEstimator` or
   :class:`~tracopt.mpc.ekf.ExtendedKalmanFilter`) takes the new measurement y_t and
   the torque and rail force of the interval that ended at it, and returns the
   estimate of (v, omega, h) and of the soil parameters with its covariance;
2. the prediction soil is the nominal soil with the estimated parameters;
3. the sinkage bound is that of the interpolated limit at the estimate
   (:meth:`tracopt.mpc.interpolated_limit.InterpolatedLimit.bound`): (1 - margin)
   times the smallest limit over the kappa-sigma points of the estimate, so that it
   moves with the estimate and tightens with its uncertainty;
4. the NMPC (:class:`~tracopt.mpc.nmpc.NMPC`, the same OCP and solver as the other
   controllers; the soil and the bound are its parameters, nothing is rebuilt) solves
   from the estimated state.

A failed estimator step (:attr:`~tracopt.mpc.augmented.Estimate.success` False) is
counted by the closed loop; the controller then runs on the estimator's fallback (the
previous estimate predicted through the model, its covariance grown by the process
noise: the bound tightens while the estimator does not update). A failed NMPC step is
the NMPC's own (counted, fallback torque, :func:`tracopt.mpc.step.fallback_torque`).

:class:`Oracle` is the reference: the NMPC told the plant's true soil and its true
limit at every step (:func:`tracopt.mpc.simulate.simulate` hands them to a controller
with ``knows_plant_soil``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..common.errors import InputError
from .augmented import Estimate
from .interpolated_limit import InterpolatedLimit, LimitBound
from .nmpc import NMPC
from .ocp import OCPSettings
from .step import StepResult


@dataclass(frozen=True)
class AdaptiveStepResult(StepResult):
    """A :class:`~tracopt.mpc.step.StepResult` with the estimate behind it.

    Attributes
    ----------
    estimate : Estimate
        The estimator's output of this step.
    limit : LimitBound
        The interpolated limit at the estimate, its kappa-sigma minimum and the bound
        passed to the OCP.
    estimator_time : float [s]
        Wall time of the estimator's update (``solve_time`` is the rest of the step:
        the bound and the NMPC).
    """

    estimate: Estimate | None = field(default=None, repr=False, compare=False)
    limit: LimitBound | None = field(default=None, compare=False)
    estimator_time: float = 0.0


class AdaptiveMPC:
    """NMPC on the estimated soil with the estimate's sinkage bound (module notes).

    Parameters
    ----------
    settings : OCPSettings
    estimator : MovingHorizonEstimator or ExtendedKalmanFilter
        Its ``soil`` is the nominal soil; its settings' ``uncertainty_factor`` is kappa.
    limit : InterpolatedLimit
        Built on the same wheel and nominal soil, its axes among the estimated
        parameters.
    controller : NMPC, optional
        The inner controller (default ``NMPC(settings)``).
    name : str, optional
        Default ``"adaptive-" + estimator.name``.
    """

    def __init__(self, settings: OCPSettings, estimator, limit: InterpolatedLimit, *,
                 controller=None, name: str | None = None):
        est = estimator.settings
        missing = [a for a in limit.axes if a not in est.parameters]
        if missing:
            raise InputError(f"the interpolated limit's axis {missing[0]} is not estimated "
                             f"(estimated: {', '.join(est.parameters)})")
        if limit.soil.parameter_vector() != estimator.soil.parameter_vector():
            raise InputError("the interpolated limit must be built on the estimator's "
                             f"nominal soil, got {limit.soil.name or 'another soil'!r} "
                             f"and {estimator.soil.name or 'another soil'!r}")
        if limit.wheel != settings.dynamics.wheel:
            raise InputError("the interpolated limit must be built for the MPC's wheel")
        self.settings = settings
        self.estimator = estimator
        self.limit = limit
        self.controller = controller if controller is not None else NMPC(settings)
        self.name = name or f"adaptive-{estimator.name}"
        self._axes = np.array([est.parameters.index(a) for a in limit.axes])
        self.reset()

    def reset(self):
        """Forget the estimate and the plan."""
        self.estimator.reset()
        self.controller.reset()
        self._f_prev = None

    def step(self, x, u_prev, v_ref, f_ext, soil=None, bound=None, **kw) -> AdaptiveStepResult:
        """Estimate, bound, solve (module notes).

        Parameters
        ----------
        x : array (nx,)
            The *measured* state (v, omega, h), noisy.
        u_prev : float [N m]
            Torque applied over the interval that ended at this measurement.
        v_ref, f_ext : float
            Speed reference [m/s] and rail force over the next interval [N].
        soil, bound
            The nominal soil and its bound (the closed loop's arguments): not used.

        Returns
        -------
        AdaptiveStepResult
        """
        est = (self.estimator.update(x) if self._f_prev is None
               else self.estimator.update(x, u_prev, self._f_prev))
        self._f_prev = float(f_ext)
        t0 = time.perf_counter()
        st = self.estimator.settings
        soil_hat = st.soil(self.estimator.soil, est.theta)
        idx = self._axes
        lb = self.limit.bound(est.theta[idx], est.parameter_covariance[np.ix_(idx, idx)],
                              self.settings.margin, st.uncertainty_factor)
        res = self.controller.step(est.state, u_prev, v_ref, f_ext, soil_hat, lb.bound, **kw)
        elapsed = time.perf_counter() - t0  # the bound and the NMPC
        return AdaptiveStepResult(res.torque, res.success, res.status, elapsed,
                                  res.iterations, res.plan, estimate=est, limit=lb,
                                  estimator_time=est.elapsed)


class Oracle(NMPC):
    """The NMPC told the plant's true soil and limit at every step: the reference.

    :func:`tracopt.mpc.simulate.simulate` passes a controller with
    ``knows_plant_soil`` the plant's soil (mismatch and soil changes included) and
    (1 - margin) times its tractive limit instead of the scenario's nominal ones.
    """

    name = "oracle"
    knows_plant_soil = True
