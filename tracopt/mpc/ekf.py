"""Extended Kalman filter on the augmented state (v, omega, h, theta): the simple baseline.

The model is that of the moving-horizon estimator
(:func:`tracopt.mpc.augmented.augmented_interval`): z_{k+1} = (F(x_k, u_k, F_k; theta_k),
theta_k) + w_k with w_k ~ N(0, diag(sigma_w^2, q_theta)), q_theta the parameters'
random walk over one interval, and y_k = x_k + v_k, v_k ~ N(0, diag(sigma_y,k^2)).
One step, with the interval's exact Jacobian A = dz_{k+1}/dz_k at the previous
estimate [1]:

    predict   z- = (F(x, u, F_ext; theta), theta),   P- = A P A' + Q
    update    S = P-_xx + R,   K = P-_{:,x} S^-1,   z = z- + K (y - x-),
              P = (I - K H) P- (I - K H)' + K R K'                     (Joseph form)

with H = [I 0]; theta is then clipped to its bounds (the estimate projected onto the
box) and the parameter block of P capped at the prior's
(:func:`~tracopt.mpc.augmented.cap_parameter_covariance`, no windup). The whole step is one ``casadi.Function`` (generated C
where a compiler exists): the interval, its Jacobian and the update.

A failed step — a non-finite prediction, Jacobian or update — is reported with
:attr:`~tracopt.mpc.augmented.Estimate.success` False (the caller counts it): the
estimate is then the prediction alone where it is finite (the measurement ignored
for that step), else the previous estimate with the covariance inflated by Q.

References
----------
.. [1] D. Simon, *Optimal State Estimation: Kalman, H-infinity, and Nonlinear
   Approaches*, Wiley, 2006, Sec. 13.2 (the discrete-time extended Kalman filter) and
   Sec. 5.1 (the Joseph form).
"""

from __future__ import annotations

import time
from functools import cache

import casadi as ca
import numpy as np

from ..common.errors import InputError
from ..model.soil import Soil
from .augmented import Estimate, EstimatorSettings, augmented_interval, cap_parameter_covariance
from .dynamics import STATES

NX = len(STATES)


@cache
def ekf_step_function(settings: EstimatorSettings) -> ca.Function:
    """``(z, P, u, f_ext, soil, y, r, q) -> (z_pred, P_pred, z_new, P_new)`` of one EKF step (SX).

    ``r`` and ``q`` are the diagonals of R and Q; P enters and leaves as a dense
    (nz x nz) matrix. Cached per settings.

    Examples
    --------
    >>> f = ekf_step_function(EstimatorSettings())
    >>> f.name_in(), f.size_out("P_new")
    (['z', 'P', 'u', 'f_ext', 'soil', 'y', 'r', 'q'], (5, 5))
    """
    nth = settings.n_parameters
    nz = NX + nth
    interval = augmented_interval(settings)
    z, P = ca.SX.sym("z", nz), ca.SX.sym("P", nz, nz)
    u, fe = ca.SX.sym("u"), ca.SX.sym("f_ext")
    soil = ca.SX.sym("soil", interval.size1_in(4))
    y, r, q = ca.SX.sym("y", NX), ca.SX.sym("r", NX), ca.SX.sym("q", nz)
    xf, ax, at = interval(z[:NX], z[NX:], u, fe, soil)
    A = ca.blockcat([[ax, at], [ca.DM.zeros(nth, NX), ca.DM.eye(nth)]])
    z_pred = ca.vertcat(xf, z[NX:])
    P_pred = ca.mtimes([A, P, A.T]) + ca.diag(q)
    P_pred = 0.5 * (P_pred + P_pred.T)
    H = ca.horzcat(ca.DM.eye(NX), ca.DM.zeros(NX, nth))
    S = P_pred[:NX, :NX] + ca.diag(r)
    K = ca.solve(S, P_pred[:NX, :]).T  # P- H' S^-1 (S symmetric)
    z_new = z_pred + ca.mtimes(K, y - xf)
    IKH = ca.DM.eye(nz) - ca.mtimes(K, H)
    P_new = ca.mtimes([IKH, P_pred, IKH.T]) + ca.mtimes([K, ca.diag(r), K.T])
    P_new = 0.5 * (P_new + P_new.T)
    import hashlib

    tag = hashlib.sha256(repr(settings).encode()).hexdigest()[:10]
    return ca.Function(f"tracopt_mpc_ekf_{tag}", [z, P, u, fe, soil, y, r, q],
                       [z_pred, P_pred, z_new, P_new],
                       ["z", "P", "u", "f_ext", "soil", "y", "r", "q"],
                       ["z_pred", "P_pred", "z_new", "P_new"])


@cache
def _compiled_step(settings: EstimatorSettings, use_compiled: bool) -> ca.Function:
    fn = ekf_step_function(settings)
    if not use_compiled:
        return fn
    from ..numeric.compile import compiled

    return compiled(fn)


class ExtendedKalmanFilter:
    """EKF of (v, omega, h) and soil parameters (module notes).

    Parameters
    ----------
    settings : EstimatorSettings
        Parameters, bounds, noise (the horizon and iterations are not used).
    soil : Soil
        Nominal soil: the prior mean of the estimated parameters and the rest.
    compiled : bool
        Generated, compiled C (default) or CasADi SX.

    Examples
    --------
    >>> import tracopt
    >>> ekf = ExtendedKalmanFilter(EstimatorSettings(), tracopt.soils.get("lunar"),
    ...                            compiled=False)
    >>> e = ekf.update([0.1, 1.43, 0.024])
    >>> e.success, e.values().round(4).tolist()
    (True, [35.0, 0.0178])
    """

    name = "ekf"

    def __init__(self, settings: EstimatorSettings, soil: Soil, *, compiled: bool = True):
        if not isinstance(settings, EstimatorSettings):
            raise InputError("settings must be a tracopt.mpc.augmented.EstimatorSettings, "  # noqa: TRY004
                             f"got {type(settings).__name__}")
        self.settings = settings
        self.soil = soil
        self._theta0 = settings.nominal_coordinates("ekf", soil)
        self._lo, self._hi = settings.coordinate_bounds
        self._step = _compiled_step(settings, compiled)
        nz = NX + settings.n_parameters
        q = np.concatenate([np.asarray(settings.process_noise) ** 2, settings.parameter_noise()])
        # the step's inputs and outputs as preallocated arrays, evaluated through
        # CasADi's function buffer (no conversion per call: ~15 us instead of ~250 us)
        self._in = [np.zeros(nz), np.zeros(nz * nz), np.zeros(1), np.zeros(1),
                    np.asarray(soil.parameter_vector(), float), np.zeros(NX), np.zeros(NX), q]
        self._out = [np.zeros(nz), np.zeros(nz * nz), np.zeros(nz), np.zeros(nz * nz)]
        self._buffer, self._eval = self._step.buffer()
        for i, a in enumerate(self._in):
            self._buffer.set_arg(i, memoryview(a))
        for i, a in enumerate(self._out):
            self._buffer.set_res(i, memoryview(a))
        self._q = q
        self.reset()

    def reset(self):
        """Forget the estimate (the next update starts from the prior)."""
        self._z = None
        self._P = None

    def update(self, y, torque=None, external_force=None) -> Estimate:
        """Predict over the last interval and update with the measurement y.

        Arguments as :meth:`tracopt.mpc.mhe.MovingHorizonEstimator.update`.
        """
        t0 = time.perf_counter()
        st = self.settings
        y = np.asarray(y, float).ravel()
        if y.size != NX or not np.all(np.isfinite(y)):
            raise InputError(f"a measurement must be {NX} finite numbers {STATES}, got {y!r}")
        r = st.measurement_std(y) ** 2
        if self._z is None:  # the first measurement: the prior, updated with y
            P = np.diag(np.concatenate([np.asarray(st.initial_state_std) ** 2,
                                        np.asarray(st.prior_std) ** 2]))
            K = P[:, :NX] / (P.diagonal()[:NX] + r)[None, :]
            z = np.concatenate([y, self._theta0])
            P = P - K @ P[:NX, :]
            ok, status = True, "solved"
        else:
            if torque is None or external_force is None:
                raise InputError("update needs the torque and the external force of the "
                                 "interval that ended at this measurement")
            arg = self._in
            arg[0][:], arg[1][:] = self._z, self._P.ravel()  # P symmetric: any order
            arg[2][0], arg[3][0] = float(torque), float(external_force)
            arg[5][:], arg[6][:] = y, r
            self._eval()
            nz = self._z.size
            z_pred, z = self._out[0].copy(), self._out[2].copy()
            P_pred = self._out[1].reshape(nz, nz).T.copy()
            P = self._out[3].reshape(nz, nz).T.copy()
            ok = bool(np.all(np.isfinite(z)) and np.all(np.isfinite(P)))
            status = "solved"
            if not ok:
                status = "not-finite"
                if np.all(np.isfinite(z_pred)) and np.all(np.isfinite(P_pred)):
                    z, P = z_pred, P_pred
                else:
                    z, P = self._z.copy(), self._P + np.diag(self._q)
        z[NX:] = np.clip(z[NX:], self._lo, self._hi)
        P = cap_parameter_covariance(P, st.prior_std)
        self._z, self._P = z, P
        return Estimate(z[:NX].copy(), z[NX:].copy(), P.copy(), st.parameters, ok, status,
                        time.perf_counter() - t0, 1)
